//! # rlrt-dqn
//!
//! `Dqn(...)`: the DQN of the LPSA paper (Table 1), with a replay buffer that stores every frame
//! once, and a full checkpoint (networks, Adam moments, replay, counters, random stream) from which
//! a resumed run continues bit for bit.
//!
//! - [`DqnConfig`]: every hyper-parameter, its default (the paper's where it gives one) and its
//!   validation.
//! - [`agent::DqnAgent`]: acting, observing, learning ([`agent::DqnAgent::update`] samples a batch
//!   and hands it to [`rlrt_nn::DqnLearner::update`], the whole update rule in one function), save
//!   and load.
//! - [`replay::ReplayBuffer`]: frame-deduplicated replay.
//!
//! The Q-network is picked by the observation space: byte observations `[k, H, W]` (stacked
//! grayscale frames) go through the Nature CNN, scaled by `1/255`; float observations (CartPole's
//! state, stacked latent vectors) through an MLP of `hidden` layers.

pub mod agent;
pub mod bench;
pub mod footprint;
pub mod replay;

use rlrt_core::prelude::*;
use rlrt_nn::{AdamConfig, Precision, UpdateConfig};

pub use agent::DqnAgent;
pub use replay::ReplayBuffer;

/// Configuration of `Dqn(...)`. Defaults are the paper's Table 1 where it gives a value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DqnConfig {
    /// Adam learning rate α. Default `4e-4` (Table 1).
    pub learning_rate: f64,
    /// Adam's ε (added to the denominator). Default `1e-8` (PyTorch's).
    pub adam_eps: f64,
    /// Discount γ. Default `0.95` (Table 1).
    pub gamma: f64,
    /// Soft target update rate τ: `target ← (1 − τ)·target + τ·online`. Default `0.01` (Table 1);
    /// `1.0` is a hard copy.
    pub tau: f64,
    /// Learning steps between target updates. Default `1` (Table 1: every learning step).
    pub target_update_every: u64,
    /// Exploration rate when learning starts (after the warm-up). Default `0.1` (Table 1).
    pub epsilon_start: f64,
    /// Exploration rate at the end of the schedule and after it. Default `0.01` (Table 1).
    pub epsilon_end: f64,
    /// Env steps after the warm-up over which ε falls linearly from `epsilon_start` to
    /// `epsilon_end`. Default `100_000` (not given by the paper).
    pub epsilon_decay_steps: u64,
    /// Transitions per learning step. Default `128` (Table 1).
    pub batch_size: usize,
    /// Env steps of uniformly random actions before learning starts. Default `10_000` (Table 1).
    pub warmup_steps: u64,
    /// Transitions the replay buffer holds. Default `100_000` (not given by the paper; about
    /// 0.96 GB for 4×96×96 byte stacks).
    pub replay_capacity: usize,
    /// Env steps between learning steps. Default `4` (not given by the paper; SB3's and
    /// CleanRL's choice).
    pub train_freq: u64,
    /// Clip the global L2 norm of the gradient to this value; `None` disables clipping.
    /// Default `Some(10.0)` (SB3's).
    pub max_grad_norm: Option<f64>,
    /// Double DQN: the online network picks the next action, the target network values it.
    /// Default `false` (the paper's DQN).
    pub double_dqn: bool,
    /// Huber loss threshold δ (quadratic below, linear above). Default `1.0`.
    pub huber_delta: f64,
    /// Hidden layer sizes of the MLP used for float observations. Default `[256, 256]`.
    pub hidden: Vec<usize>,
    /// Store the frames of stacked observations (`[k, ...]`, from `FrameStack(k)`) once each.
    /// Default `true`; observations that turn out not to be stacks are stored whole.
    pub dedup_frames: bool,
    /// Learning steps per row of `learn.csv` (each row holds the means over those steps).
    /// Default `100`.
    pub log_every: u64,
    /// The network whose `max_a Q(s, a)` the agent gives as its state value `V(s)` (what a
    /// shaper such as LPSA reads from a trained agent). Default `Online` (the paper does not say).
    pub values_from: ValueNetwork,
    /// What the networks' matrix products compute with: `F32` (default) or `Bf16`. Under
    /// `Bf16` every product of the convolutions and linear layers — forward `x · wᵀ`, backward
    /// input gradient `dy · w` and weight gradient `dyᵀ · x`, as under PyTorch's bf16 autocast
    /// — takes bf16 operands and accumulates in f32; master weights, Adam, the Huber loss, the
    /// TD targets, bias and gradient sums, the replay buffer and the observations stay f32.
    /// On a CPU with AVX512-BF16 the products run on it; elsewhere an exact emulator gives the
    /// same bits, slower than `F32` (one warning says so). `RLRT_NN_ISA` forces a path
    /// (`f32`, `emulated`, `avx512bf16`; see the book's performance chapter).
    pub precision: Precision,
}

/// Which of the DQN's two networks gives state values `V(s) = max_a Q(s, a)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ValueNetwork {
    /// The network being trained (the one that acts).
    #[default]
    Online,
    /// The slowly moving target network (soft-updated with τ).
    Target,
}

impl Default for DqnConfig {
    fn default() -> Self {
        DqnConfig {
            learning_rate: 4e-4,
            adam_eps: 1e-8,
            gamma: 0.95,
            tau: 0.01,
            target_update_every: 1,
            epsilon_start: 0.1,
            epsilon_end: 0.01,
            epsilon_decay_steps: 100_000,
            batch_size: 128,
            warmup_steps: 10_000,
            replay_capacity: 100_000,
            train_freq: 4,
            max_grad_norm: Some(10.0),
            double_dqn: false,
            huber_delta: 1.0,
            hidden: vec![256, 256],
            dedup_frames: true,
            log_every: 100,
            values_from: ValueNetwork::Online,
            precision: Precision::F32,
        }
    }
}

impl DqnConfig {
    /// The hyper-parameters of one learning step, for [`rlrt_nn::DqnLearner`].
    pub fn update_config(&self) -> UpdateConfig {
        UpdateConfig {
            gamma: self.gamma as f32,
            tau: self.tau as f32,
            target_update_every: self.target_update_every,
            huber_delta: self.huber_delta as f32,
            max_grad_norm: self.max_grad_norm.map(|m| m as f32),
            double_dqn: self.double_dqn,
            adam: AdamConfig {
                lr: self.learning_rate as f32,
                eps: self.adam_eps as f32,
                ..AdamConfig::default()
            },
            precision: self.precision,
        }
    }
}

impl Validate for DqnConfig {
    fn validate(&self) -> Result<(), String> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("{name} must be a positive number, got {v}"))
            }
        };
        let unit = |name: &str, v: f64| {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(format!("{name} must lie in [0, 1], got {v}"))
            }
        };
        let at_least_one = |name: &str, v: u64| {
            if v >= 1 {
                Ok(())
            } else {
                Err(format!("{name} must be at least 1, got {v}"))
            }
        };
        positive("learning_rate", self.learning_rate)?;
        positive("adam_eps", self.adam_eps)?;
        unit("gamma", self.gamma)?;
        unit("tau", self.tau)?;
        if self.tau == 0.0 {
            return Err(
                "tau must be greater than 0 (the target network would never change)".into(),
            );
        }
        at_least_one("target_update_every", self.target_update_every)?;
        unit("epsilon_start", self.epsilon_start)?;
        unit("epsilon_end", self.epsilon_end)?;
        at_least_one("batch_size", self.batch_size as u64)?;
        at_least_one("replay_capacity", self.replay_capacity as u64)?;
        if self.replay_capacity < self.batch_size {
            return Err(format!(
                "replay_capacity ({}) must be at least batch_size ({})",
                self.replay_capacity, self.batch_size
            ));
        }
        at_least_one("train_freq", self.train_freq)?;
        if let Some(c) = self.max_grad_norm {
            positive("max_grad_norm", c)?;
        }
        positive("huber_delta", self.huber_delta)?;
        if self.hidden.contains(&0) {
            return Err(format!(
                "hidden layer sizes must be at least 1, got {:?}",
                self.hidden
            ));
        }
        at_least_one("log_every", self.log_every)?;
        Ok(())
    }
}

impl AgentConfig for DqnConfig {
    fn build(&self, ctx: &AgentContext<'_>) -> rlrt_core::Result<Box<dyn Agent>> {
        Ok(Box::new(DqnAgent::new(self.clone(), ctx)?))
    }

    fn gamma(&self) -> Option<f64> {
        Some(self.gamma)
    }
}

/// Registers this plugin's components.
pub fn register(r: &mut Registrar<'_>) {
    r.agent::<DqnConfig>(
        "Dqn",
        "DQN (LPSA paper, Table 1) with frame-deduplicated replay and exact resume",
    );
    r.benchmark(
        "dqn",
        "DQN learning steps/s, action latency and replay bytes on 4x96x96 pixel stacks",
        bench::run,
    );
}

rlrt_core::export_plugin!(register);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_update_is_the_learners_default() {
        assert_eq!(
            DqnConfig::default().update_config(),
            UpdateConfig::default()
        );
    }

    #[test]
    fn update_config_carries_every_update_hyper_parameter() {
        let cfg = DqnConfig {
            learning_rate: 1e-3,
            adam_eps: 1e-6,
            gamma: 0.5,
            tau: 0.25,
            target_update_every: 7,
            max_grad_norm: None,
            double_dqn: true,
            huber_delta: 2.0,
            ..DqnConfig::default()
        };
        let u = cfg.update_config();
        assert_eq!(
            (u.gamma, u.tau, u.target_update_every, u.huber_delta),
            (0.5, 0.25, 7, 2.0)
        );
        assert_eq!((u.max_grad_norm, u.double_dqn), (None, true));
        assert_eq!((u.adam.lr, u.adam.eps), (1e-3, 1e-6));
        assert_eq!(u.precision, Precision::F32);
        let bf16 = DqnConfig {
            precision: Precision::Bf16,
            ..DqnConfig::default()
        };
        assert_eq!(bf16.update_config().precision, Precision::Bf16);
    }
}
