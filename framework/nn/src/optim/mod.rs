//! Optimisation: [`Adam`] (with state that can be saved for an exact resume), gradient-norm
//! clipping — both over plain buffers too, for models outside this crate (World Models' MDN-RNN)
//! — and the element-wise parameter updates shared by them (soft target updates).

mod adam;
mod clip;

pub use adam::{Adam, AdamConfig};
pub use clip::{buffers_norm, clip_buffers, clip_grad_norm, grad_norm};

use crate::param::Param;
use crate::threads::{self, ELEMENTWISE_CHUNK};

/// Runs `f(value, other…)` over matching chunks of equally long buffers, in parallel.
pub(crate) fn for_chunks<const K: usize>(
    target: &mut [f32],
    others: [&[f32]; K],
    f: impl Fn(&mut [f32], [&[f32]; K]) + Sync + Send,
) {
    for o in &others {
        assert_eq!(o.len(), target.len());
    }
    let items: Vec<(usize, &mut [f32])> =
        target.chunks_mut(ELEMENTWISE_CHUNK).enumerate().collect();
    threads::map(items, |(i, t)| {
        let lo = i * ELEMENTWISE_CHUNK;
        let parts = others.map(|o| &o[lo..lo + t.len()]);
        f(t, parts)
    });
}

/// `target ← (1 − τ)·target + τ·source` for every parameter (Polyak / soft target update).
pub fn soft_update(target: &mut [&mut Param<f32>], source: &[&Param<f32>], tau: f32) {
    assert_eq!(
        target.len(),
        source.len(),
        "soft_update: different parameter lists"
    );
    for (t, s) in target.iter_mut().zip(source) {
        assert_eq!(
            t.shape(),
            s.shape(),
            "soft_update: {} and {} differ in shape",
            t.name(),
            s.name()
        );
        for_chunks(t.value_mut(), [s.value()], |t, [s]| {
            t.iter_mut()
                .zip(s)
                .for_each(|(t, s)| *t = (1.0 - tau) * *t + tau * *s);
        });
    }
}
