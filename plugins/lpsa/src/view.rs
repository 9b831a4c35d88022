//! The abstract agent's view of the env, rebuilt on the shaper's side: the env's own frame,
//! resized to the abstraction's input, encoded to a latent vector, and stacked with the previous
//! `k − 1` latents (as `[Resize(64, 64), Encode("vae"), FrameStack(4)]` in the abstract stage).

use rlrt_core::anyhow::{bail, ensure};
use rlrt_core::wrappers::{FrameStack, ObservationTransform, Resize};
use rlrt_core::{Abstraction, DType, Obs, Result, Space};

/// Env observations to stacked latents `[k, latent]`.
pub struct AbstractView {
    resize: Option<Resize>,
    abstraction: Box<dyn Abstraction>,
    stack: FrameStack,
    k: usize,
}

impl AbstractView {
    /// A view from `env_space` into `abstraction`, stacking `k` latents. Images whose size differs
    /// from the abstraction's input (`[96, 96, 3]` into `[64, 64, 3]`) are resized by area
    /// averaging; anything else that does not match is an error.
    pub fn new(abstraction: Box<dyn Abstraction>, env_space: &Space, k: usize) -> Result<Self> {
        let input = abstraction.input_space();
        let resize = if env_space.shape() == input.shape() {
            None
        } else {
            let (from, to) = (env_space.shape(), input.shape());
            let is_u8 = |s: &Space| {
                matches!(
                    s,
                    Space::Box {
                        dtype: DType::U8,
                        ..
                    }
                )
            };
            ensure!(
                is_u8(env_space) && is_u8(&input) && from.len() == to.len() && from.len() >= 2,
                "Lpsa: the env's observations {env_space:?} cannot be fed to the abstraction, which takes {input:?}"
            );
            if from.len() == 3 && from[2] != to[2] {
                bail!(
                    "Lpsa: the env's images have {} channels, the abstraction takes {}",
                    from[2],
                    to[2]
                );
            }
            Some(Resize::new(to[0], to[1])?)
        };
        Ok(AbstractView {
            resize,
            abstraction,
            stack: FrameStack::new(k)?,
            k,
        })
    }

    /// Latent vectors per stack.
    pub fn k(&self) -> usize {
        self.k
    }

    /// `Z(frame)` as a `[latent]` observation.
    fn encode(&mut self, obs: &Obs) -> Result<Obs> {
        let frame = match self.resize.as_mut() {
            Some(r) => r.step(obs.clone())?,
            None => obs.clone(),
        };
        let mut z = self.abstraction.encode(std::slice::from_ref(&frame))?;
        ensure!(
            z.len() == 1,
            "the abstraction returned {} latents for 1 frame",
            z.len()
        );
        let z = z.pop().unwrap_or_default();
        Ok(Obs::f32(&[z.len()], z))
    }

    /// The stack at the start of an episode: `obs`'s latent `k` times.
    pub fn reset(&mut self, obs: &Obs) -> Result<Obs> {
        let z = self.encode(obs)?;
        self.stack.reset(z)
    }

    /// The stack after the next frame.
    pub fn step(&mut self, obs: &Obs) -> Result<Obs> {
        let z = self.encode(obs)?;
        self.stack.step(z)
    }

    /// The stack of a lone state (`obs`'s latent `k` times), leaving the running stack alone.
    pub fn standalone(&mut self, obs: &Obs) -> Result<Obs> {
        let z = self.encode(obs)?;
        FrameStack::new(self.k)?.reset(z)
    }
}
