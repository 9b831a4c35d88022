//! rlrt's neural networks on stable dfdx 0.13: own `Conv2d`, `ConvTranspose2d` and `Linear`
//! (patch rows + gemm 0.19 with AVX-512) as custom dfdx ops, the networks the LPSA paper needs,
//! an Adam whose state can be saved, and safetensors checkpoints with PyTorch names and layouts.
//!
//! Layers:
//! - [`kernels`]: plain-buffer compute (patch rows, gemm, convolution, linear), no autograd.
//! - [`layers`]: [`Conv2d`], [`ConvTranspose2d`], [`Linear`], [`Sequential`] as dfdx ops.
//! - [`nets`]: [`QNetwork`] (Nature CNN or MLP) and [`Vae`] (World Models).
//! - [`optim`]: [`Adam`], gradient-norm clipping; [`dqn`]: the DQN update
//!   ([`DqnLearner::update`]); [`checkpoint`].
//!
//! Parameters ([`Param`]) are plain buffers outside dfdx; a taped forward records a backward op
//! that adds into their gradients, so a loss built from dfdx ops on the network output trains them.
//! Everything is deterministic for a given thread count ([`threads`]).

pub mod bf16;
pub mod checkpoint;
pub mod dqn;
pub mod float;
pub mod kernels;
pub mod layers;
pub mod nets;
pub mod optim;
pub mod param;
pub mod threads;

pub use bf16::{Isa, Precision};
pub use checkpoint::Tensors;
pub use dfdx;
pub use dqn::{DqnBatch, DqnLearner, UpdateConfig, UpdateStats};
pub use float::Float;
pub use kernels::activation::Activation;
pub use layers::{Conv2d, ConvTranspose2d, Layer, Linear, Sequential};
pub use nets::{argmax, QNetSpec, QNetwork, Vae, VaeLoss};
pub use optim::{Adam, AdamConfig};
pub use param::Param;
