//! The networks of the LPSA reproduction, with a fast batch-1 path for acting.
//!
//! - [`QNetwork`]: Nature-CNN or MLP Q-network ([`QNetSpec`]).
//! - [`ActSnapshot`]: a frozen copy of a Q-network for greedy actions.
//! - [`Vae`]: the World Models convolutional VAE.

mod act;
mod qnet;
mod vae;

pub(crate) use act::argmax;
pub use act::ActSnapshot;
pub use qnet::{QNetSpec, QNetwork};
pub use vae::{standard_normal, Vae, VaeLoss, VAE_IMAGE_CHANNELS, VAE_IMAGE_SIZE};
