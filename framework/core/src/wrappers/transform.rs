use crate::env::{Env, Info, Step};
use crate::obs::{Action, Obs};
use crate::space::Space;
use crate::Result;

/// A stateful map applied to every observation of an episode (Gymnasium's `ObservationWrapper`).
///
/// Used inside [`TransformObservation`] to wrap an env, or on its own where several views of one
/// env are needed (the agent's and a shaper's).
pub trait ObservationTransform: Send {
    /// The space of transformed observations, given the input space.
    fn output_space(&self, input: &Space) -> Result<Space>;
    /// Transforms the first observation of an episode (and resets any history).
    fn reset(&mut self, obs: Obs) -> Result<Obs>;
    /// Transforms a later observation.
    fn step(&mut self, obs: Obs) -> Result<Obs>;
}

impl ObservationTransform for Box<dyn ObservationTransform> {
    fn output_space(&self, input: &Space) -> Result<Space> {
        (**self).output_space(input)
    }
    fn reset(&mut self, obs: Obs) -> Result<Obs> {
        (**self).reset(obs)
    }
    fn step(&mut self, obs: Obs) -> Result<Obs> {
        (**self).step(obs)
    }
}

/// An env whose observations pass through an [`ObservationTransform`].
pub struct TransformObservation<E, T> {
    env: E,
    transform: T,
    space: Space,
}

impl<E: Env, T: ObservationTransform> TransformObservation<E, T> {
    /// Wraps `env`; fails when the transform does not accept the env's observation space.
    pub fn new(env: E, transform: T) -> Result<Self> {
        let space = transform.output_space(&env.observation_space())?;
        Ok(TransformObservation {
            env,
            transform,
            space,
        })
    }
}

impl<E: Env, T: ObservationTransform> Env for TransformObservation<E, T> {
    fn observation_space(&self) -> Space {
        self.space.clone()
    }
    fn action_space(&self) -> Space {
        self.env.action_space()
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<(Obs, Info)> {
        let (obs, info) = self.env.reset(seed)?;
        Ok((self.transform.reset(obs)?, info))
    }
    fn step(&mut self, action: &Action) -> Result<Step> {
        let mut step = self.env.step(action)?;
        step.obs = self.transform.step(step.obs)?;
        Ok(step)
    }
    fn render(&mut self) -> Result<Option<Obs>> {
        self.env.render()
    }
}
