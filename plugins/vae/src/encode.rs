//! `Encode("stage")`: an observation transform that replaces each frame by the latent vector
//! (`[latent]` floats) of the abstraction fitted by an earlier `Fit` stage.
//!
//! This is a stop-gap registered by this plugin because the host has no built-in `Encode` yet;
//! the host's built-ins are registered first, so a built-in `Encode` takes precedence once it
//! exists, and this one can then be deleted.

use rlrt_core::wrappers::{ObservationTransform, TransformObservation};
use rlrt_core::{Abstraction, BuildContext, Env, Obs, Result, Space, Validate, WrapperConfig};
use serde::{Deserialize, Serialize};

/// `Encode("vae")`: the name of the `Fit` stage whose abstraction encodes the observations.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Encode(pub String);

impl Validate for Encode {
    fn validate(&self) -> std::result::Result<(), String> {
        if self.0.is_empty() {
            return Err("Encode needs the name of a Fit stage, e.g. Encode(\"vae\")".into());
        }
        Ok(())
    }
}

impl WrapperConfig for Encode {
    fn wrap(&self, env: Box<dyn Env>, ctx: &BuildContext<'_>) -> Result<Box<dyn Env>> {
        let t = EncodeTransform::new(ctx.artifacts.abstraction(&self.0)?);
        Ok(Box::new(TransformObservation::new(env, t)?))
    }

    fn transform(&self, ctx: &BuildContext<'_>) -> Result<Option<Box<dyn ObservationTransform>>> {
        Ok(Some(Box::new(EncodeTransform::new(
            ctx.artifacts.abstraction(&self.0)?,
        ))))
    }
}

/// Frames to latent vectors through an [`Abstraction`].
pub struct EncodeTransform {
    abstraction: Box<dyn Abstraction>,
}

impl EncodeTransform {
    /// Encodes through `abstraction`.
    pub fn new(abstraction: Box<dyn Abstraction>) -> EncodeTransform {
        EncodeTransform { abstraction }
    }
}

impl ObservationTransform for EncodeTransform {
    fn output_space(&self, input: &Space) -> Result<Space> {
        let want = self.abstraction.input_space();
        rlrt_core::anyhow::ensure!(
            input.shape() == want.shape(),
            "Encode: the abstraction takes {want:?}, the observations are {input:?}"
        );
        Ok(Space::vector(&[self.abstraction.latent_dim()]))
    }

    fn reset(&mut self, obs: Obs) -> Result<Obs> {
        self.step(obs)
    }

    fn step(&mut self, obs: Obs) -> Result<Obs> {
        let z = self.abstraction.encode(std::slice::from_ref(&obs))?;
        let z = z.into_iter().next().unwrap_or_default();
        Ok(Obs::f32(&[z.len()], z))
    }
}
