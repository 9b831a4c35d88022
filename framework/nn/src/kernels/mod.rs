//! Plain-buffer compute kernels: no dfdx, no autograd, only slices in PyTorch layout.
//!
//! - [`gemm`]: a checked wrapper around the `gemm` crate's matrix product.
//! - [`im2col`]: the patch unfolding (and its adjoint) that turns a convolution into a product.
//! - [`conv`]: batched 2-D convolution and transposed convolution, forward and backward.
//! - [`linear`]: the fully-connected layer, forward and backward.
//! - [`activation`]: fused element-wise activations and their derivatives.
//!
//! Activations are `N × C × H × W` (row-major), convolution weights `O × I × kH × kW`, transposed
//! convolution weights `I × O × kH × kW`, linear weights `out × in`, exactly as in PyTorch.

pub mod activation;
pub mod conv;
pub mod gemm;
pub mod im2col;
pub mod linear;
