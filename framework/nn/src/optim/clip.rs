//! Gradient-norm clipping as `torch.nn.utils.clip_grad_norm_`.

use super::ELEMENTWISE_CHUNK;
use crate::param::Param;
use crate::threads;

/// The global L2 norm of all gradients, summed in `f64` over fixed chunks (in parallel, then in
/// chunk order: the same result for every thread count).
pub fn grad_norm(params: &[&Param<f32>]) -> f32 {
    let mut sum = 0.0f64;
    for p in params {
        let grad = p.grad();
        let parts = threads::map(grad.chunks(ELEMENTWISE_CHUNK).collect(), |g| {
            g.iter().map(|g| (*g as f64) * (*g as f64)).sum::<f64>()
        });
        sum += parts.iter().sum::<f64>();
    }
    sum.sqrt() as f32
}

/// Scales all gradients so their global L2 norm is at most `max_norm`; returns the norm before
/// clipping.
pub fn clip_grad_norm(params: &[&Param<f32>], max_norm: f32) -> f32 {
    let norm = grad_norm(params);
    let coef = max_norm / (norm + 1e-6);
    if coef < 1.0 {
        for p in params {
            let mut grad = p.grad();
            threads::map(grad.chunks_mut(ELEMENTWISE_CHUNK).collect(), |g| {
                g.iter_mut().for_each(|g| *g *= coef)
            });
        }
    }
    norm
}
