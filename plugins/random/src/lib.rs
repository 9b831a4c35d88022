//! # rlrt-random
//!
//! `Random()`: an agent that picks actions uniformly at random from a seeded stream. It learns
//! nothing; it is the floor every learning agent must beat, and the simplest agent to test the
//! framework's plumbing with.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rlrt_core::prelude::*;
use rlrt_core::{anyhow, Metrics};
use std::path::Path;

/// Configuration of `Random()`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RandomConfig {}

impl Validate for RandomConfig {}

impl AgentConfig for RandomConfig {
    fn build(&self, ctx: &AgentContext<'_>) -> rlrt_core::Result<Box<dyn Agent>> {
        tracing::info!(seed = ctx.build.seed, "random agent created");
        Ok(Box::new(RandomAgent::new(
            ctx.action_space.clone(),
            ctx.build.seed,
        )?))
    }
}

/// The random agent.
pub struct RandomAgent {
    space: Space,
    rng: ChaCha8Rng,
}

impl RandomAgent {
    /// A random agent over `space` (discrete, or a box of f32 with finite bounds).
    pub fn new(space: Space, seed: u64) -> rlrt_core::Result<Self> {
        if let Space::Box { low, high, .. } = &space {
            anyhow::ensure!(
                low.is_finite() && high.is_finite(),
                "Random: the action box must have finite bounds"
            );
        }
        Ok(RandomAgent {
            space,
            rng: ChaCha8Rng::seed_from_u64(seed),
        })
    }
}

impl Agent for RandomAgent {
    fn act(&mut self, _obs: &Obs, _mode: ActMode) -> rlrt_core::Result<Action> {
        Ok(match &self.space {
            Space::Discrete(n) => Action::Discrete(self.rng.gen_range(0..*n)),
            Space::Box { .. } => {
                let b = self.space.element_bounds().expect("a Box has bounds");
                Action::Continuous(
                    b.low
                        .iter()
                        .zip(&b.high)
                        .map(|(lo, hi)| self.rng.gen_range(*lo..=*hi))
                        .collect(),
                )
            }
        })
    }

    fn observe(&mut self, _t: &Transition<'_>) -> rlrt_core::Result<()> {
        Ok(())
    }

    fn learn(&mut self) -> rlrt_core::Result<Option<Metrics>> {
        Ok(None)
    }

    fn save(&self, dir: &Path) -> rlrt_core::Result<()> {
        // The stream's seed, stream and position (rand_chacha's serde form).
        std::fs::write(dir.join("random.json"), serde_json::to_vec(&self.rng)?)?;
        Ok(())
    }

    fn load(&mut self, dir: &Path) -> rlrt_core::Result<()> {
        let path = dir.join("random.json");
        let bytes = std::fs::read(&path)
            .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
        self.rng = serde_json::from_slice(&bytes)
            .map_err(|e| anyhow::anyhow!("{} is damaged: {e}", path.display()))?;
        Ok(())
    }
}

/// Registers this plugin's components.
pub fn register(r: &mut Registrar<'_>) {
    r.agent::<RandomConfig>("Random", "uniform random actions (learns nothing)");
}

rlrt_core::export_plugin!(register);
