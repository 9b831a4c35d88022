//! The state-abstraction trait: observations to latent vectors (and back).

use crate::obs::Obs;
use crate::space::Space;
use crate::Result;

/// A learned map `Z` from observations to latent vectors.
pub trait Abstraction: Send {
    /// The observations it accepts.
    fn input_space(&self) -> Space;
    /// Length of each latent vector.
    fn latent_dim(&self) -> usize;
    /// Encodes a batch of observations, one latent vector per observation.
    fn encode(&mut self, batch: &[Obs]) -> Result<Vec<Vec<f32>>>;
    /// Decodes latent vectors back to observations, for abstractions that can.
    fn decode(&mut self, _latents: &[Vec<f32>]) -> Result<Option<Vec<Obs>>> {
        Ok(None)
    }
}

impl<A: Abstraction + ?Sized> Abstraction for Box<A> {
    fn input_space(&self) -> Space {
        (**self).input_space()
    }
    fn latent_dim(&self) -> usize {
        (**self).latent_dim()
    }
    fn encode(&mut self, batch: &[Obs]) -> Result<Vec<Vec<f32>>> {
        (**self).encode(batch)
    }
    fn decode(&mut self, latents: &[Vec<f32>]) -> Result<Option<Vec<Obs>>> {
        (**self).decode(latents)
    }
}
