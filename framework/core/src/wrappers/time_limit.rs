use crate::env::{Env, Info, Step};
use crate::obs::{Action, Obs};
use crate::space::Space;
use crate::Result;

/// Truncates episodes after `max_steps` steps (Gymnasium's `TimeLimit`).
pub struct TimeLimit<E> {
    env: E,
    max_steps: usize,
    elapsed: usize,
}

impl<E: Env> TimeLimit<E> {
    /// Wraps `env`.
    pub fn new(env: E, max_steps: usize) -> Self {
        TimeLimit {
            env,
            max_steps,
            elapsed: 0,
        }
    }
}

impl<E: Env> Env for TimeLimit<E> {
    fn observation_space(&self) -> Space {
        self.env.observation_space()
    }
    fn action_space(&self) -> Space {
        self.env.action_space()
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<(Obs, Info)> {
        self.elapsed = 0;
        self.env.reset(seed)
    }
    fn step(&mut self, action: &Action) -> Result<Step> {
        let mut step = self.env.step(action)?;
        self.elapsed += 1;
        if self.elapsed >= self.max_steps && !step.terminated {
            step.truncated = true;
        }
        Ok(step)
    }
    fn step_unobserved(&mut self, action: &Action) -> Result<Step> {
        let mut step = self.env.step_unobserved(action)?;
        self.elapsed += 1;
        if self.elapsed >= self.max_steps && !step.terminated {
            step.truncated = true;
        }
        Ok(step)
    }
    fn current_observation(&mut self) -> Result<Option<Obs>> {
        self.env.current_observation()
    }
    fn render(&mut self) -> Result<Option<Obs>> {
        self.env.render()
    }
}
