//! A pixel gridworld and a distance-to-goal shaper: an rlrt plugin built outside the rlrt
//! workspace, used by the book's "Writing a plugin" tutorial.

// ANCHOR: env
use rlrt_core::prelude::*;
use rlrt_core::{ShapeInput, Shaper, ShaperConfig, ShaperContext};

/// `GridWorld(size: 5, max_steps: 50)`: reach the goal in the far corner.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GridWorldConfig {
    /// Side of the square grid, in cells.
    pub size: usize,
    /// Steps before the episode is truncated.
    pub max_steps: usize,
}

impl Default for GridWorldConfig {
    fn default() -> Self {
        GridWorldConfig { size: 5, max_steps: 50 }
    }
}

impl Validate for GridWorldConfig {
    fn validate(&self) -> Result<(), String> {
        if self.size < 2 {
            return Err(format!("size must be at least 2, got {}", self.size));
        }
        Ok(())
    }
}

impl EnvConfig for GridWorldConfig {
    fn build(&self, _ctx: &BuildContext<'_>) -> rlrt_core::Result<Box<dyn Env>> {
        Ok(Box::new(GridWorld { config: self.clone(), pos: (0, 0), steps: 0 }))
    }
}

/// The environment: the agent starts in the top-left cell; the goal is the bottom-right one.
pub struct GridWorld {
    config: GridWorldConfig,
    pos: (usize, usize),
    steps: usize,
}

impl GridWorld {
    /// The observation: a `size × size` gray image, agent 255, goal 128, empty 0.
    fn image(&self) -> Obs {
        let n = self.config.size;
        let mut pixels = vec![0u8; n * n];
        pixels[n * n - 1] = 128;
        pixels[self.pos.0 * n + self.pos.1] = 255;
        Obs::u8(&[n, n], pixels)
    }
}

impl Env for GridWorld {
    fn observation_space(&self) -> Space {
        Space::pixels(&[self.config.size, self.config.size])
    }

    fn action_space(&self) -> Space {
        Space::Discrete(4) // up, down, left, right
    }

    fn reset(&mut self, _seed: Option<u64>) -> rlrt_core::Result<(Obs, Info)> {
        self.pos = (0, 0);
        self.steps = 0;
        Ok((self.image(), Info::new()))
    }

    fn step(&mut self, action: &Action) -> rlrt_core::Result<Step> {
        let last = self.config.size - 1;
        let (r, c) = self.pos;
        self.pos = match action.index() {
            Some(0) => (r.saturating_sub(1), c),
            Some(1) => ((r + 1).min(last), c),
            Some(2) => (r, c.saturating_sub(1)),
            Some(3) => (r, (c + 1).min(last)),
            _ => rlrt_core::anyhow::bail!("GridWorld takes Discrete(0..4), got {action:?}"),
        };
        self.steps += 1;
        let terminated = self.pos == (last, last);
        let mut info = Info::new();
        info.insert("position".into(), format!("{:?}", self.pos).into());
        Ok(Step {
            obs: self.image(),
            reward: if terminated { 1.0 } else { -0.01 },
            terminated,
            truncated: !terminated && self.steps >= self.config.max_steps,
            info,
        })
    }
}
// ANCHOR_END: env

// ANCHOR: shaper
/// `GoalDistance(scale: 0.1, gamma: 0.99)`: potential-based shaping with
/// Φ(s) = −scale · (Manhattan distance of the agent to the goal), F = γΦ(s') − Φ(s).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GoalDistanceConfig {
    /// Weight of the potential.
    pub scale: f64,
    /// Discount; must equal the agent's when the agent has one.
    pub gamma: f64,
}

impl Default for GoalDistanceConfig {
    fn default() -> Self {
        GoalDistanceConfig { scale: 0.1, gamma: 0.99 }
    }
}

impl Validate for GoalDistanceConfig {}

impl ShaperConfig for GoalDistanceConfig {
    fn build(&self, ctx: &ShaperContext<'_>) -> rlrt_core::Result<Box<dyn Shaper>> {
        if let Some(g) = ctx.agent_gamma {
            rlrt_core::anyhow::ensure!(
                (g - self.gamma).abs() < 1e-12,
                "GoalDistance: gamma {} differs from the agent's {g}; potential-based shaping needs the same",
                self.gamma
            );
        }
        Ok(Box::new(GoalDistance { config: self.clone() }))
    }
}

/// The shaper.
pub struct GoalDistance {
    config: GoalDistanceConfig,
}

impl GoalDistance {
    /// Φ of a gridworld image: −scale × distance from the bright agent pixel to the corner.
    fn phi(&self, obs: &Obs) -> f64 {
        let n = obs.shape[0];
        let at = obs.as_u8().and_then(|p| p.iter().position(|&v| v == 255)).unwrap_or(n * n - 1);
        let (r, c) = (at / n, at % n);
        -self.config.scale * ((n - 1 - r) + (n - 1 - c)) as f64
    }
}

impl Shaper for GoalDistance {
    fn shape(&mut self, step: &ShapeInput<'_>) -> rlrt_core::Result<f64> {
        let next = if step.terminated { 0.0 } else { self.phi(step.next_obs) };
        Ok(self.config.gamma * next - self.phi(step.obs))
    }

    fn potential(&mut self, obs: &Obs) -> rlrt_core::Result<Option<f64>> {
        Ok(Some(self.phi(obs)))
    }
}
// ANCHOR_END: shaper

// ANCHOR: register
/// The plugin's one entry point: registers what it provides.
pub fn register(r: &mut Registrar<'_>) {
    r.env::<GridWorldConfig>("GridWorld", "a pixel gridworld: reach the far corner");
    r.shaper::<GoalDistanceConfig>("GoalDistance", "potential-based shaping by distance to the goal");
}

rlrt_core::export_plugin!(register);
// ANCHOR_END: register
