//! The reward-shaping trait.

use crate::obs::{Action, Obs};
use crate::Result;

/// What a shaper sees of one step. Observations are the env's own (before the agent's view).
#[derive(Debug, Clone, Copy)]
pub struct ShapeInput<'a> {
    /// The state before the action.
    pub obs: &'a Obs,
    /// The action taken.
    pub action: &'a Action,
    /// The environment's reward.
    pub reward: f64,
    /// The state after the action.
    pub next_obs: &'a Obs,
    /// `next_obs` is terminal (its potential is 0).
    pub terminated: bool,
    /// The episode was cut short after this step (not terminal).
    pub truncated: bool,
}

impl<'a> ShapeInput<'a> {
    /// The transition from `obs` by `action` to the env's `step`.
    pub fn of(obs: &'a Obs, action: &'a Action, step: &'a crate::env::Step) -> ShapeInput<'a> {
        ShapeInput {
            obs,
            action,
            reward: step.reward,
            next_obs: &step.obs,
            terminated: step.terminated,
            truncated: step.truncated,
        }
    }
}

/// Computes a shaping reward `F(s, a, s')` that the runner adds to the environment reward.
pub trait Shaper: Send {
    /// Called with the first observation of every episode.
    fn begin_episode(&mut self, _obs: &Obs) -> Result<()> {
        Ok(())
    }
    /// The shaping reward for one step.
    fn shape(&mut self, step: &ShapeInput<'_>) -> Result<f64>;
    /// The potential `Φ(s)` of a potential-based shaper (`F = γΦ(s') − Φ(s)`).
    fn potential(&mut self, _obs: &Obs) -> Result<Option<f64>> {
        Ok(None)
    }
}

impl<S: Shaper + ?Sized> Shaper for Box<S> {
    fn begin_episode(&mut self, obs: &Obs) -> Result<()> {
        (**self).begin_episode(obs)
    }
    fn shape(&mut self, step: &ShapeInput<'_>) -> Result<f64> {
        (**self).shape(step)
    }
    fn potential(&mut self, obs: &Obs) -> Result<Option<f64>> {
        (**self).potential(obs)
    }
}
