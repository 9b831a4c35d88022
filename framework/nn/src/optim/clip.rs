//! Gradient-norm clipping as `torch.nn.utils.clip_grad_norm_`, over plain buffers
//! ([`buffers_norm`], [`clip_buffers`]) or the gradients of [`Param`]s.

use super::{for_chunks, ELEMENTWISE_CHUNK};
use crate::param::Param;
use crate::threads;

/// The global L2 norm of all buffers, summed in `f64` over fixed chunks (in parallel, then in
/// chunk order: the same result for every thread count).
pub fn buffers_norm(grads: &[&[f32]]) -> f32 {
    let mut sum = 0.0f64;
    for g in grads {
        let parts = threads::map(g.chunks(ELEMENTWISE_CHUNK).collect(), sum_of_squares);
        sum += parts.iter().sum::<f64>();
    }
    sum.sqrt() as f32
}

/// Scales all buffers so their global L2 norm is at most `max_norm`; returns the norm before
/// clipping.
pub fn clip_buffers(grads: &mut [&mut [f32]], max_norm: f32) -> f32 {
    let norm = buffers_norm(&grads.iter().map(|g| &**g).collect::<Vec<_>>());
    let coef = max_norm / (norm + 1e-6);
    if coef < 1.0 {
        for g in grads.iter_mut() {
            for_chunks(g, [], |g, []| g.iter_mut().for_each(|g| *g *= coef));
        }
    }
    norm
}

/// The global L2 norm of all gradients ([`buffers_norm`] of them).
pub fn grad_norm(params: &[&Param<f32>]) -> f32 {
    let guards: Vec<_> = params.iter().map(|p| p.grad()).collect();
    buffers_norm(&guards.iter().map(|g| g.as_slice()).collect::<Vec<_>>())
}

/// `Σ g²` in `f64`, in [`LANES`] independent partial sums added at the end: one running sum is a
/// chain of dependent additions (4 cycles each).
fn sum_of_squares(g: &[f32]) -> f64 {
    let mut lanes = [0f64; LANES];
    let mut chunks = g.chunks_exact(LANES);
    for chunk in &mut chunks {
        for (lane, v) in lanes.iter_mut().zip(chunk) {
            *lane += (*v as f64) * (*v as f64);
        }
    }
    let rest: f64 = chunks
        .remainder()
        .iter()
        .map(|v| (*v as f64) * (*v as f64))
        .sum();
    lanes.iter().sum::<f64>() + rest
}

/// Partial sums in [`sum_of_squares`].
const LANES: usize = 8;

/// Scales all gradients so their global L2 norm is at most `max_norm` ([`clip_buffers`]);
/// returns the norm before clipping.
pub fn clip_grad_norm(params: &[&Param<f32>], max_norm: f32) -> f32 {
    let mut guards: Vec<_> = params.iter().map(|p| p.grad()).collect();
    clip_buffers(
        &mut guards
            .iter_mut()
            .map(|g| g.as_mut_slice())
            .collect::<Vec<_>>(),
        max_norm,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two parameters whose gradients are `g_i = sin(i)`: one longer than a parallel chunk, one
    /// shorter than the partial-sum lanes (so both the lanes and the remainder are summed).
    fn params() -> Vec<Param<f32>> {
        [ELEMENTWISE_CHUNK + 13, 5]
            .into_iter()
            .enumerate()
            .map(|(k, n)| {
                let p = Param::new(format!("p{k}"), &[n], vec![0.0; n]);
                let mut g = p.grad();
                g.iter_mut()
                    .enumerate()
                    .for_each(|(i, g)| *g = ((i + k) as f32).sin());
                drop(g);
                p
            })
            .collect()
    }

    fn direct_norm(params: &[Param<f32>]) -> f64 {
        params
            .iter()
            .flat_map(|p| p.grad().clone())
            .map(|g| (g as f64) * (g as f64))
            .sum::<f64>()
            .sqrt()
    }

    #[test]
    fn grad_norm_is_the_l2_norm_of_all_gradients() {
        let params = params();
        let refs: Vec<&Param<f32>> = params.iter().collect();
        let expected = direct_norm(&params);
        let norm = grad_norm(&refs) as f64;
        assert!(
            (norm - expected).abs() <= 1e-6 * expected,
            "{norm} vs {expected}"
        );
    }

    #[test]
    fn clipping_scales_the_norm_down_to_the_maximum_and_returns_the_old_norm() {
        let params = params();
        let refs: Vec<&Param<f32>> = params.iter().collect();
        let before = direct_norm(&params);
        let returned = clip_grad_norm(&refs, 2.0) as f64;
        assert!((returned - before).abs() <= 1e-6 * before);
        let after = direct_norm(&params);
        assert!((after - 2.0).abs() < 1e-4, "norm after clipping: {after}");
        // Below the maximum nothing changes.
        let again = clip_grad_norm(&refs, 1e6) as f64;
        assert!((again - after).abs() < 1e-4);
        assert!((direct_norm(&params) - after).abs() < 1e-9);
    }
}
