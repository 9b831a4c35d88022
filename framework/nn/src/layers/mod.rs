//! Layers with parameters in PyTorch layout, usable as dfdx ops, and their composition.
//!
//! - [`Layer`]: the common core (an operation, a fused activation, `weight` and `bias`).
//! - [`Conv2d`], [`ConvTranspose2d`], [`Linear`]: the three layer types, each a dfdx op.
//! - [`flatten`] / [`unflatten`]: reshapes between `N × C × H × W` and `N × (C·H·W)`.
//! - [`Sequential`]: a chain of layers run as *one* dfdx op on plain buffers (no copies between
//!   layers), which is what the networks are built from.

mod autograd;
mod conv2d;
mod conv_transpose2d;
mod layer;
mod linear;
mod reshape;
mod sequential;

pub use conv2d::Conv2d;
pub use conv_transpose2d::ConvTranspose2d;
pub use layer::{Layer, Operation};
pub use linear::Linear;
pub use reshape::{flatten, unflatten};
pub use sequential::{Sequential, TapedBatch};
