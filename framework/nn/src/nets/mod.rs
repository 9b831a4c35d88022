//! The networks of the LPSA reproduction.
//!
//! - [`QNetwork`]: Nature-CNN or MLP Q-network ([`QNetSpec`]), and [`argmax`] for its greedy action.
//! - [`Vae`]: the World Models convolutional VAE.

mod qnet;
mod vae;

pub use qnet::{argmax, QNetSpec, QNetwork};
pub use vae::{standard_normal, Vae, VaeLoss, VAE_IMAGE_CHANNELS, VAE_IMAGE_SIZE};
