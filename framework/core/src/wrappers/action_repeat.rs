use crate::env::{Env, Info, Step, FRAMES_INFO_KEY};
use crate::obs::{Action, Obs};
use crate::space::Space;
use crate::Result;

/// Repeats every action `repeat` times, summing the rewards; stops early when the episode ends.
/// Only the last frame is observed: the inner steps use [`Env::step_unobserved`].
pub struct ActionRepeat<E> {
    env: E,
    repeat: usize,
}

impl<E: Env> ActionRepeat<E> {
    /// Wraps `env`; `repeat` must be at least 1.
    pub fn new(env: E, repeat: usize) -> Result<Self> {
        anyhow::ensure!(
            repeat >= 1,
            "ActionRepeat: repeat must be at least 1, got {repeat}"
        );
        Ok(ActionRepeat { env, repeat })
    }
}

impl<E: Env> Env for ActionRepeat<E> {
    fn observation_space(&self) -> Space {
        self.env.observation_space()
    }
    fn action_space(&self) -> Space {
        self.env.action_space()
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<(Obs, Info)> {
        self.env.reset(seed)
    }
    fn step(&mut self, action: &Action) -> Result<Step> {
        // Inner steps are unobserved (an env may skip drawing them); the last one is observed.
        let mut total = 0.0;
        let mut frames = 0;
        for _ in 1..self.repeat {
            let mut step = self.env.step_unobserved(action)?;
            total += step.reward;
            frames += step.frames();
            if step.terminated || step.truncated {
                let obs = match self.env.current_observation()? {
                    Some(obs) => obs,
                    None => step.obs,
                };
                set_step_frames(&mut step.info, frames);
                return Ok(Step {
                    obs,
                    reward: total,
                    ..step
                });
            }
        }
        let mut step = self.env.step(action)?;
        frames += step.frames();
        set_step_frames(&mut step.info, frames);
        Ok(Step {
            reward: total + step.reward,
            ..step
        })
    }
    fn render(&mut self) -> Result<Option<Obs>> {
        self.env.render()
    }
}

fn set_step_frames(info: &mut Info, frames: u64) {
    info.insert(FRAMES_INFO_KEY.to_string(), frames.into());
}
