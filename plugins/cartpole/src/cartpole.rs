//! The CartPole dynamics and its config.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rlrt_core::prelude::*;

const GRAVITY: f64 = 9.8;
const MASS_CART: f64 = 1.0;
const MASS_POLE: f64 = 0.1;
const TOTAL_MASS: f64 = MASS_CART + MASS_POLE;
const HALF_LENGTH: f64 = 0.5;
const POLE_MASS_LENGTH: f64 = MASS_POLE * HALF_LENGTH;
const FORCE: f64 = 10.0;
const TAU: f64 = 0.02;
const THETA_LIMIT: f64 = 12.0 * 2.0 * std::f64::consts::PI / 360.0;
const X_LIMIT: f64 = 2.4;

/// Configuration of `CartPole(...)`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CartPoleConfig {
    /// Steps after which an episode is truncated (Gymnasium's v1 registers 500).
    pub max_steps: usize,
}

impl Default for CartPoleConfig {
    fn default() -> Self {
        CartPoleConfig { max_steps: 500 }
    }
}

impl Validate for CartPoleConfig {
    fn validate(&self) -> Result<(), String> {
        if self.max_steps == 0 {
            return Err("max_steps must be at least 1".into());
        }
        Ok(())
    }
}

impl EnvConfig for CartPoleConfig {
    fn build(&self, ctx: &BuildContext<'_>) -> rlrt_core::Result<Box<dyn Env>> {
        Ok(Box::new(CartPole::new(self.clone(), ctx.seed)))
    }
}

/// The CartPole environment. The state is `[x, ẋ, θ, θ̇]`, kept in f64 and observed as f32.
pub struct CartPole {
    config: CartPoleConfig,
    state: [f64; 4],
    rng: ChaCha8Rng,
    steps: usize,
    done: bool,
}

impl CartPole {
    /// A CartPole whose unseeded resets draw from a stream seeded with `seed`.
    pub fn new(config: CartPoleConfig, seed: u64) -> CartPole {
        CartPole {
            config,
            state: [0.0; 4],
            rng: ChaCha8Rng::seed_from_u64(seed),
            steps: 0,
            done: true,
        }
    }

    /// The current state `[x, ẋ, θ, θ̇]`.
    pub fn state(&self) -> [f64; 4] {
        self.state
    }

    /// Starts an episode from a given state (for checking against recorded transitions).
    pub fn set_state(&mut self, state: [f64; 4]) {
        self.state = state;
        self.steps = 0;
        self.done = false;
    }

    fn observe(&self) -> Obs {
        Obs::f32(&[4], self.state.iter().map(|&v| v as f32).collect())
    }

    fn info(&self) -> Info {
        let mut info = Info::new();
        info.insert("state".into(), serde_json::json!(self.state));
        info.insert("steps".into(), serde_json::json!(self.steps));
        info
    }

    /// One Euler step of the dynamics under `push_right`.
    fn integrate(&mut self, push_right: bool) {
        let [x, x_dot, theta, theta_dot] = self.state;
        let force = if push_right { FORCE } else { -FORCE };
        let (sin, cos) = theta.sin_cos();
        let temp = (force + POLE_MASS_LENGTH * theta_dot * theta_dot * sin) / TOTAL_MASS;
        let theta_acc = (GRAVITY * sin - cos * temp)
            / (HALF_LENGTH * (4.0 / 3.0 - MASS_POLE * cos * cos / TOTAL_MASS));
        let x_acc = temp - POLE_MASS_LENGTH * theta_acc * cos / TOTAL_MASS;
        self.state = [
            x + TAU * x_dot,
            x_dot + TAU * x_acc,
            theta + TAU * theta_dot,
            theta_dot + TAU * theta_acc,
        ];
    }
}

impl Env for CartPole {
    fn observation_space(&self) -> Space {
        Space::vector(&[4])
    }

    fn action_space(&self) -> Space {
        Space::Discrete(2)
    }

    fn reset(&mut self, seed: Option<u64>) -> rlrt_core::Result<(Obs, Info)> {
        if let Some(seed) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(seed);
        }
        let s: [f64; 4] = std::array::from_fn(|_| self.rng.gen_range(-0.05..0.05));
        self.set_state(s);
        Ok((self.observe(), self.info()))
    }

    fn step(&mut self, action: &Action) -> rlrt_core::Result<Step> {
        rlrt_core::anyhow::ensure!(
            !self.done,
            "CartPole: step() called after the episode ended; call reset() first"
        );
        let push_right = match action {
            Action::Discrete(0) => false,
            Action::Discrete(1) => true,
            other => rlrt_core::anyhow::bail!(
                "CartPole: action must be Discrete(0) or Discrete(1), got {other:?}"
            ),
        };
        self.integrate(push_right);
        self.steps += 1;
        let [x, _, theta, _] = self.state;
        let terminated =
            !(-X_LIMIT..=X_LIMIT).contains(&x) || !(-THETA_LIMIT..=THETA_LIMIT).contains(&theta);
        let truncated = !terminated && self.steps >= self.config.max_steps;
        self.done = terminated || truncated;
        Ok(Step {
            obs: self.observe(),
            reward: 1.0,
            terminated,
            truncated,
            info: self.info(),
        })
    }
}
