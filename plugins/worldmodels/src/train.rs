//! Training the MDN-RNN: Adam with gradient-norm clipping on flat `f32` buffers.
//!
//! The optimiser is written here (a dozen lines) rather than taken from `rlrt-nn`, whose
//! [`rlrt_nn::Adam`] works on its `Param` type; the update is the standard one (Kingma & Ba 2015,
//! bias-corrected, `ε = 1e-8`), as in PyTorch's `Adam`.

use crate::rnn::{MdnRnn, MdnRnnGrads, SeqBatch};

/// Adam state for an [`MdnRnn`].
#[derive(Debug, Clone)]
pub struct Adam {
    lr: f64,
    beta1: f64,
    beta2: f64,
    eps: f64,
    steps: u64,
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
}

impl Adam {
    /// Adam with learning rate `lr` and PyTorch's defaults (`β = (0.9, 0.999)`, `ε = 1e-8`) for
    /// `model`'s buffers.
    pub fn new(lr: f64, model: &mut MdnRnn<f32>) -> Adam {
        let sizes: Vec<usize> = model.params_mut().iter().map(|p| p.len()).collect();
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            steps: 0,
            m: sizes.iter().map(|&n| vec![0.0; n]).collect(),
            v: sizes.iter().map(|&n| vec![0.0; n]).collect(),
        }
    }

    /// Updates steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// One update of `model` with `grads`.
    pub fn step(&mut self, model: &mut MdnRnn<f32>, grads: &MdnRnnGrads<f32>) {
        self.steps += 1;
        let t = self.steps as i32;
        let c1 = 1.0 - self.beta1.powi(t);
        let c2 = 1.0 - self.beta2.powi(t);
        let (b1, b2) = (self.beta1 as f32, self.beta2 as f32);
        let step = (self.lr / c1) as f32;
        let c2s = c2.sqrt() as f32;
        let eps = self.eps as f32;
        for (k, (p, g)) in model
            .params_mut()
            .into_iter()
            .zip(grads.parts())
            .enumerate()
        {
            let (m, v) = (&mut self.m[k], &mut self.v[k]);
            for i in 0..p.len() {
                m[i] = b1 * m[i] + (1.0 - b1) * g[i];
                v[i] = b2 * v[i] + (1.0 - b2) * g[i] * g[i];
                p[i] -= step * m[i] / (v[i].sqrt() / c2s + eps);
            }
        }
    }
}

/// Scales `grads` so their global L2 norm is at most `max_norm`; returns the norm before.
pub fn clip_grad_norm(grads: &mut MdnRnnGrads<f32>, max_norm: f64) -> f64 {
    let norm = grads
        .parts()
        .iter()
        .flat_map(|g| g.iter())
        .map(|&v| (v as f64) * (v as f64))
        .sum::<f64>()
        .sqrt();
    if norm > max_norm && norm > 0.0 {
        let s = (max_norm / norm) as f32;
        for g in grads.parts_mut() {
            g.iter_mut().for_each(|v| *v *= s);
        }
    }
    norm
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
        clip_grad_norm(&mut grads, clip)
    } else {
        grads
            .parts()
            .iter()
            .flat_map(|g| g.iter())
            .map(|&v| (v as f64).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    adam.step(model, &grads);
    (loss, norm)
}
