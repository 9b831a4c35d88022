//! The mixture-density head: per latent dimension, a mixture of `K` one-dimensional Gaussians.
//!
//! A linear map `y = h W + b` (`W: H × 3DK`) gives, for every latent dimension `d`, `K` mixture
//! logits, `K` means and `K` log standard deviations, laid out `[logits (D·K) | μ (D·K) | log σ (D·K)]`
//! with dimension-major blocks of `K`. As in Ha & Schmidhuber's MDN-RNN, each dimension has its own
//! mixture weights and there are no correlations between dimensions.
//!
//! [`mixture_nll`] is the negative log-likelihood of a target under those parameters, with its
//! gradient with respect to `y` (derived in closed form: with responsibilities `γ_k`,
//! `∂/∂logit_k = π_k − γ_k`, `∂/∂μ_k = −γ_k u_k / σ_k`, `∂/∂log σ_k = γ_k (1 − u_k²)`,
//! `u_k = (x − μ_k)/σ_k`).

use rlrt_nn::kernels::gemm::{matmul as mm, Layout};
use rlrt_nn::Float;

const HALF_LN_TAU: f64 = 0.918_938_533_204_672_7; // ½ ln 2π

/// The head's weights.
#[derive(Debug, Clone, PartialEq)]
pub struct MdnHead<E> {
    /// Input width `H`.
    pub hidden: usize,
    /// Latent dimensions `D`.
    pub dims: usize,
    /// Gaussians per dimension `K`.
    pub gaussians: usize,
    /// Weights, `H × 3DK`, row-major.
    pub w: Vec<E>,
    /// Bias, `3DK`.
    pub b: Vec<E>,
}

/// Gradients of an [`MdnHead`].
#[derive(Debug, Clone, PartialEq)]
pub struct MdnGrads<E> {
    /// `∂L/∂W`.
    pub w: Vec<E>,
    /// `∂L/∂b`.
    pub b: Vec<E>,
}

impl<E: Float> MdnHead<E> {
    /// A head with weights drawn by `init`.
    pub fn new(hidden: usize, dims: usize, gaussians: usize, mut init: impl FnMut() -> E) -> Self {
        let out = 3 * dims * gaussians;
        MdnHead {
            hidden,
            dims,
            gaussians,
            w: (0..hidden * out).map(|_| init()).collect(),
            b: (0..out).map(|_| init()).collect(),
        }
    }

    /// Output width `3DK`.
    pub fn out(&self) -> usize {
        3 * self.dims * self.gaussians
    }

    /// Zero gradients.
    pub fn zero_grads(&self) -> MdnGrads<E> {
        MdnGrads {
            w: vec![E::ZERO; self.w.len()],
            b: vec![E::ZERO; self.b.len()],
        }
    }

    /// `y = h W + b` for `rows` rows of `h`.
    pub fn forward(&self, h: &[E], rows: usize) -> Vec<E> {
        let out = self.out();
        let mut y = Vec::with_capacity(rows * out);
        for _ in 0..rows {
            y.extend_from_slice(&self.b);
        }
        mm(
            (rows, out, self.hidden),
            &mut y,
            Layout::row_major(out),
            true,
            h,
            Layout::row_major(self.hidden),
            &self.w,
            Layout::row_major(out),
        );
        y
    }

    /// Adds the weight gradients for `dy` into `grads` and returns `∂L/∂h`.
    pub fn backward(&self, h: &[E], dy: &[E], rows: usize, grads: &mut MdnGrads<E>) -> Vec<E> {
        let out = self.out();
        mm(
            (self.hidden, out, rows),
            &mut grads.w,
            Layout::row_major(out),
            true,
            h,
            Layout::col_major(self.hidden),
            dy,
            Layout::row_major(out),
        );
        for row in dy.chunks_exact(out) {
            for (acc, v) in grads.b.iter_mut().zip(row) {
                *acc += *v;
            }
        }
        let mut dh = vec![E::ZERO; rows * self.hidden];
        mm(
            (rows, self.hidden, out),
            &mut dh,
            Layout::row_major(self.hidden),
            false,
            dy,
            Layout::row_major(out),
            &self.w,
            Layout::col_major(out),
        );
        dh
    }
}

/// `−Σ_d log Σ_k π_dk N(x_d; μ_dk, σ_dk)` for one row of head output `y` (`3DK`) and target `x`
/// (`D`). When `grad` is given, `scale · ∂/∂y` is written into it.
pub fn mixture_nll<E: Float>(
    y: &[E],
    x: &[E],
    gaussians: usize,
    grad: Option<(&mut [E], f64)>,
) -> f64 {
    let k = gaussians;
    let dims = x.len();
    let dk = dims * k;
    assert_eq!(y.len(), 3 * dk, "mixture_nll: head output size");
    let mut total = 0.0;
    let mut l = vec![0.0f64; k];
    let mut a = vec![0.0f64; k];
    let mut u = vec![0.0f64; k];
    let mut grad = grad;
    for (d, xd) in x.iter().enumerate() {
        let base = d * k;
        for j in 0..k {
            a[j] = y[base + j].as_f64();
        }
        let amax = a.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let lse_a = amax + a.iter().map(|v| (v - amax).exp()).sum::<f64>().ln();
        let xd = xd.as_f64();
        for j in 0..k {
            let mu = y[dk + base + j].as_f64();
            let log_sigma = y[2 * dk + base + j].as_f64();
            u[j] = (xd - mu) * (-log_sigma).exp();
            l[j] = a[j] - lse_a - log_sigma - HALF_LN_TAU - 0.5 * u[j] * u[j];
        }
        let lmax = l.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let lse = lmax + l.iter().map(|v| (v - lmax).exp()).sum::<f64>().ln();
        total -= lse;
        if let Some((g, scale)) = grad.as_mut() {
            for j in 0..k {
                let gamma = (l[j] - lse).exp();
                let pi = (a[j] - lse_a).exp();
                let inv_sigma = (-y[2 * dk + base + j].as_f64()).exp();
                g[base + j] = E::cast(*scale * (pi - gamma));
                g[dk + base + j] = E::cast(*scale * (-gamma * u[j] * inv_sigma));
                g[2 * dk + base + j] = E::cast(*scale * gamma * (1.0 - u[j] * u[j]));
            }
        }
    }
    total
}
