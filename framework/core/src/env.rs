//! The environment trait, with Gymnasium's semantics.

use crate::obs::{Action, Obs};
use crate::space::Space;
use crate::Result;

/// Free-form per-step information (Gymnasium's `info` dict), as JSON values.
pub type Info = serde_json::Map<String, serde_json::Value>;

/// What [`Env::step`] returns.
#[derive(Debug, Clone)]
pub struct Step {
    /// The observation after the action.
    pub obs: Obs,
    /// The reward for the transition.
    pub reward: f64,
    /// The episode reached a terminal state of the MDP (no bootstrapping past it).
    pub terminated: bool,
    /// The episode was cut short for a reason outside the MDP (time limit): bootstrap past it.
    pub truncated: bool,
    /// Diagnostic information.
    pub info: Info,
}

/// The key of [`Step::info`] under which a wrapper that steps several frames per action
/// ([`crate::wrappers::ActionRepeat`]) records how many env frames the step took.
pub const FRAMES_INFO_KEY: &str = "frames";

impl Step {
    /// The env frames this step took: `info["frames"]`, or 1 when the env steps one frame at a time.
    pub fn frames(&self) -> u64 {
        self.info
            .get(FRAMES_INFO_KEY)
            .and_then(serde_json::Value::as_u64)
            .unwrap_or(1)
    }
}

/// A reinforcement-learning environment (Gymnasium's `Env`).
///
/// Call [`Env::reset`] before the first [`Env::step`] and after an episode ends
/// (`terminated || truncated`). `reset(Some(seed))` must make the following episode a pure
/// function of `seed`; `reset(None)` continues the environment's own random stream.
/// Errors (including panics caught at the plugin boundary) end the run with a message.
pub trait Env: Send {
    /// The space observations belong to.
    fn observation_space(&self) -> Space;
    /// The space actions belong to.
    fn action_space(&self) -> Space;
    /// Starts a new episode.
    fn reset(&mut self, seed: Option<u64>) -> Result<(Obs, Info)>;
    /// Applies one action.
    fn step(&mut self, action: &Action) -> Result<Step>;
    /// Applies one action whose observation nobody will look at (the inner steps of
    /// `ActionRepeat`). An env that draws its observations may skip drawing: `obs` of the result
    /// is then unspecified, and [`Env::current_observation`] draws it on demand. Default: `step`.
    fn step_unobserved(&mut self, action: &Action) -> Result<Step> {
        self.step(action)
    }
    /// The observation of the current state, for envs whose [`Env::step_unobserved`] skips
    /// drawing; `None` (the default) means the last returned observation is current.
    fn current_observation(&mut self) -> Result<Option<Obs>> {
        Ok(None)
    }
    /// A human-sized RGB frame (`[H, W, 3]` u8) of the current state, if the env can draw one.
    fn render(&mut self) -> Result<Option<Obs>> {
        Ok(None)
    }
}

impl<E: Env + ?Sized> Env for Box<E> {
    fn observation_space(&self) -> Space {
        (**self).observation_space()
    }
    fn action_space(&self) -> Space {
        (**self).action_space()
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<(Obs, Info)> {
        (**self).reset(seed)
    }
    fn step(&mut self, action: &Action) -> Result<Step> {
        (**self).step(action)
    }
    fn step_unobserved(&mut self, action: &Action) -> Result<Step> {
        (**self).step_unobserved(action)
    }
    fn current_observation(&mut self) -> Result<Option<Obs>> {
        (**self).current_observation()
    }
    fn render(&mut self) -> Result<Option<Obs>> {
        (**self).render()
    }
}
