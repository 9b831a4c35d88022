//! Training the MDN-RNN: `rlrt-nn`'s Adam and gradient-norm clipping on its flat `f32` buffers.

use crate::rnn::{MdnRnn, MdnRnnGrads, SeqBatch};
use rlrt_nn::optim::{buffers_norm, clip_buffers};

pub use rlrt_nn::optim::{Adam, AdamConfig};

/// Adam with learning rate `lr` and PyTorch's defaults (`β = (0.9, 0.999)`, `ε = 1e-8`).
pub fn adam(lr: f64) -> Adam {
    Adam::new(AdamConfig {
        lr: lr as f32,
        ..AdamConfig::default()
    })
}

/// The loss and gradients of a batch given as parts (e.g. one per worker thread), each part on
/// its own thread; the parts are added in order, so the result does not depend on timing.
pub fn parts_loss_and_grads(
    model: &MdnRnn<f32>,
    parts: &[SeqBatch<f32>],
) -> (f64, MdnRnnGrads<f32>) {
    let count: f64 = parts
        .iter()
        .flat_map(|p| p.mask.iter())
        .map(|&m| m as f64)
        .sum();
    let scale = 1.0 / (count.max(1.0) * model.z_dim as f64);
    let results: Vec<(f64, MdnRnnGrads<f32>)> = std::thread::scope(|s| {
        let handles: Vec<_> = parts
            .iter()
            .map(|p| s.spawn(move || model.scaled_loss_and_grads(p, scale)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("an MDN-RNN worker panicked"))
            .collect()
    });
    let mut iter = results.into_iter();
    let (mut loss, mut grads) = iter.next().expect("at least one part");
    for (l, g) in iter {
        loss += l;
        for (acc, part) in grads.parts_mut().into_iter().zip(g.parts()) {
            acc.iter_mut().zip(part).for_each(|(a, v)| *a += *v);
        }
    }
    (loss, grads)
}

/// One training step on a batch given as parts: loss and gradients ([`parts_loss_and_grads`]),
/// clipping (when `clip > 0`), Adam. Returns the loss (before the update) and the gradient norm
/// (before clipping).
pub fn train_step(
    model: &mut MdnRnn<f32>,
    adam: &mut Adam,
    parts: &[SeqBatch<f32>],
    clip: f64,
) -> (f64, f64) {
    let (loss, mut grads) = parts_loss_and_grads(model, parts);
    let norm = if clip > 0.0 {
        clip_buffers(
            &mut grads.parts_mut().map(|g| g.as_mut_slice()),
            clip as f32,
        )
    } else {
        buffers_norm(&grads.parts().map(|g| g.as_slice()))
    };
    adam.step_buffers(
        &mut model.params_mut().map(|p| p.as_mut_slice()),
        &grads.parts().map(|g| g.as_slice()),
    );
    (loss, norm as f64)
}
