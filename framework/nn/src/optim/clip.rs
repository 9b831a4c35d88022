//! Gradient-norm clipping as `torch.nn.utils.clip_grad_norm_`.

use crate::param::Param;

/// The global L2 norm of all gradients (summed in `f64`, in parameter order).
pub fn grad_norm(params: &[&Param<f32>]) -> f32 {
    let mut sum = 0.0f64;
    for p in params {
        sum += p
            .grad()
            .iter()
            .map(|g| (*g as f64) * (*g as f64))
            .sum::<f64>();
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
            p.grad().iter_mut().for_each(|g| *g *= coef);
        }
    }
    norm
}
