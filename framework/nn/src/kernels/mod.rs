//! Plain-buffer compute kernels: no dfdx, no autograd, only slices in PyTorch layout.
//!
//! - [`gemm`]: a checked wrapper around the `gemm` crate's matrix product.
//! - [`layout`]: channels-first and channels-last images, and the transposition between them.
//! - [`im2row`]: patches as matrix rows (and the adjoint), what `Conv2d` multiplies.
//! - [`im2col`]: patches as matrix columns (and the adjoint), what `ConvTranspose2d` multiplies.
//! - [`conv`]: batched 2-D convolution, forward and backward.
//! - [`conv_transpose`]: batched 2-D transposed convolution, forward and backward.
//! - [`linear`]: the fully-connected layer, forward and backward.
//! - [`activation`]: fused element-wise activations and their derivatives.
//!
//! Activations are `N × C × H × W` (row-major; `Conv2d` also takes and gives `N × H × W × C`,
//! see [`layout`]), convolution weights `O × I × kH × kW`, transposed
//! convolution weights `I × O × kH × kW`, linear weights `out × in`, exactly as in PyTorch.

pub mod activation;
pub mod conv;
pub mod conv_transpose;
pub mod gemm;
pub mod im2col;
pub mod im2row;
pub mod layout;
pub mod linear;
