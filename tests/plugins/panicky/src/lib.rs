//! Test plugin: `Panicky(panic_at: N)` counts steps across episodes and panics at step `N`;
//! every reset logs a tracing event, so tests can see plugin logs reach the host.

use rlrt_core::prelude::*;

/// Configuration of `Panicky(...)`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PanickyConfig {
    /// Total step count (over all episodes) at which `step` panics.
    pub panic_at: u64,
    /// Episode length.
    pub episode_length: u64,
}

impl Default for PanickyConfig {
    fn default() -> Self {
        PanickyConfig {
            panic_at: 25,
            episode_length: 10,
        }
    }
}

impl Validate for PanickyConfig {}

impl EnvConfig for PanickyConfig {
    fn build(&self, _ctx: &BuildContext<'_>) -> rlrt_core::Result<Box<dyn Env>> {
        Ok(Box::new(Panicky {
            config: self.clone(),
            total: 0,
            t: 0,
        }))
    }
}

/// The env.
pub struct Panicky {
    config: PanickyConfig,
    total: u64,
    t: u64,
}

impl Env for Panicky {
    fn observation_space(&self) -> Space {
        Space::vector(&[1])
    }
    fn action_space(&self) -> Space {
        Space::Discrete(2)
    }
    fn reset(&mut self, _seed: Option<u64>) -> rlrt_core::Result<(Obs, Info)> {
        tracing::info!(total_steps = self.total, "panicky env reset");
        self.t = 0;
        Ok((Obs::f32(&[1], vec![0.0]), Info::new()))
    }
    fn step(&mut self, _action: &Action) -> rlrt_core::Result<Step> {
        self.total += 1;
        self.t += 1;
        if self.total == self.config.panic_at {
            panic!("deliberate test panic at step {}", self.total);
        }
        Ok(Step {
            obs: Obs::f32(&[1], vec![self.t as f32]),
            reward: 1.0,
            terminated: self.t >= self.config.episode_length,
            truncated: false,
            info: Info::new(),
        })
    }
}

/// Registers `Panicky`.
pub fn register(r: &mut Registrar<'_>) {
    r.env::<PanickyConfig>("Panicky", "test env that panics in step()");
}

rlrt_core::export_plugin!(register);
