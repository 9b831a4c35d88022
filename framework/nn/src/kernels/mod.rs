//! Plain-buffer compute kernels: no dfdx, no autograd, only slices in PyTorch layout.
//!
//! - [`gemm`]: a checked wrapper around the `gemm` crate's matrix product.
//! - [`layout`]: channels-first and channels-last images, and the transposition between them.
//! - [`geometry`]: the shape of a convolution.
//! - [`im2row`]: patches as matrix rows, and the adjoint.
//! - [`space_to_depth`]: strided convolutions over channels-first images read as stride-1 ones
//!   over pixel blocks.
//! - [`conv`]: batched 2-D convolution, forward and backward.
//! - [`conv_transpose`]: batched 2-D transposed convolution, forward and backward (the adjoint
//!   convolution's passes, swapped).
//! - [`linear`]: the fully-connected layer, forward and backward.
//! - [`activation`]: fused element-wise activations and their derivatives.
//!
//! Activations are `N × C × H × W` (row-major; convolutions also take and give `N × H × W × C`,
//! see [`layout`]), convolution weights `O × I × kH × kW`, transposed
//! convolution weights `I × O × kH × kW`, linear weights `out × in`, exactly as in PyTorch.

pub mod activation;
pub mod conv;
pub mod conv_transpose;
pub mod gemm;
pub mod geometry;
pub mod im2row;
pub mod layout;
pub mod linear;
pub mod space_to_depth;
