//! The DQN update (Mnih et al. 2015) with a soft target network: the pieces, and
//! [`DqnLearner`], which puts them together and checkpoints everything for an exact resume.
//!
//! One [`DqnLearner::train_step`]:
//! 1. `y = r + γ · (1 − terminal) · Q_target(s', a*)`, with `a* = argmax_a Q_target(s', a)`, or
//!    `argmax_a Q_online(s', a)` for double DQN ([`td_targets`]);
//! 2. Huber loss (δ = 1, mean over the batch) between `Q_online(s, a)` and `y`
//!    ([`huber_loss_on_actions`]), backward through the online network;
//! 3. gradient-norm clipping, Adam, then `θ_target ← (1 − τ) θ_target + τ θ_online`.

use std::path::Path;

use dfdx::prelude::*;

use crate::checkpoint::Tensors;
use crate::nets::{ActSnapshot, QNetSpec, QNetwork};
use crate::optim::{clip_grad_norm, grad_norm, Adam, AdamConfig};

/// Hyper-parameters of the DQN update (defaults: LPSA's Table 1, Huber δ = 1, clip at 10).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DqnConfig {
    /// Discount γ.
    pub gamma: f32,
    /// Soft target update rate τ, applied after every step (1 = hard copy each step).
    pub tau: f32,
    /// Huber loss threshold δ.
    pub huber_delta: f32,
    /// Clip the global gradient norm to this value, if set.
    pub max_grad_norm: Option<f32>,
    /// Choose the bootstrap action with the online network (double DQN).
    pub double_dqn: bool,
    /// Adam's hyper-parameters.
    pub adam: AdamConfig,
}

impl Default for DqnConfig {
    fn default() -> DqnConfig {
        DqnConfig {
            gamma: 0.95,
            tau: 0.01,
            huber_delta: 1.0,
            max_grad_norm: Some(10.0),
            double_dqn: false,
            adam: AdamConfig {
                lr: 4e-4,
                ..AdamConfig::default()
            },
        }
    }
}

/// A batch of transitions, owned so the observations move into the network without a copy.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DqnBatch {
    /// `N × obs_len` observations `s`.
    pub obs: Vec<f32>,
    /// `N` actions taken.
    pub actions: Vec<usize>,
    /// `N` rewards (already shaped, if shaping is used).
    pub rewards: Vec<f32>,
    /// `N × obs_len` next observations `s'`.
    pub next_obs: Vec<f32>,
    /// `N` flags: `s'` is terminal (no bootstrap). A time-limit truncation is *not* terminal.
    pub terminals: Vec<bool>,
}

impl DqnBatch {
    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// Whether the batch is empty.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }
}

/// What one training step measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DqnStepStats {
    /// Huber loss before the update.
    pub loss: f32,
    /// Mean `Q_online(s, a)` over the batch.
    pub mean_q: f32,
    /// Global gradient norm before clipping.
    pub grad_norm: f32,
}

/// Index of the largest value in each row of `n_actions` values (first among ties).
fn row_argmax(row: &[f32]) -> usize {
    crate::nets::argmax(row)
}

/// TD targets `r + γ (1 − terminal) Q_target(s', a*)` from the target network's values on `s'`
/// (`N × n_actions`); `a*` maximises `online_next_q` when given (double DQN), else `target_next_q`.
pub fn td_targets(
    target_next_q: &[f32],
    online_next_q: Option<&[f32]>,
    rewards: &[f32],
    terminals: &[bool],
    n_actions: usize,
    gamma: f32,
) -> Vec<f32> {
    let n = rewards.len();
    assert_eq!(target_next_q.len(), n * n_actions);
    assert_eq!(terminals.len(), n);
    (0..n)
        .map(|i| {
            if terminals[i] {
                return rewards[i];
            }
            let t = &target_next_q[i * n_actions..(i + 1) * n_actions];
            let a = match online_next_q {
                Some(o) => row_argmax(&o[i * n_actions..(i + 1) * n_actions]),
                None => row_argmax(t),
            };
            rewards[i] + gamma * t[a]
        })
        .collect()
}

/// Mean Huber loss between `q[i, actions[i]]` and `targets[i]`, on `q`'s tape.
pub fn huber_loss_on_actions<T: Tape<f32, Cpu>>(
    q: Tensor<(usize, usize), f32, Cpu, T>,
    actions: &[usize],
    targets: &[f32],
    delta: f32,
) -> Tensor<Rank0, f32, Cpu, T> {
    let (n, a) = *q.shape();
    assert_eq!(actions.len(), n);
    assert_eq!(targets.len(), n);
    assert!(actions.iter().all(|&x| x < a), "action index out of range");
    let dev = q.device().clone();
    let chosen: Tensor<(usize,), f32, Cpu, T> =
        q.select(dev.tensor_from_vec(actions.to_vec(), (n,)));
    huber_loss(chosen, dev.tensor_from_vec(targets.to_vec(), (n,)), delta)
}

/// Online and target Q-networks with their Adam: everything a DQN agent trains.
#[derive(Debug, Clone)]
pub struct DqnLearner {
    /// Hyper-parameters (may be changed between steps).
    pub cfg: DqnConfig,
    online: QNetwork,
    target: QNetwork,
    adam: Adam,
}

impl DqnLearner {
    /// A learner whose target network starts as a copy of the online one.
    pub fn new(spec: &QNetSpec, cfg: DqnConfig, seed: u64) -> anyhow::Result<DqnLearner> {
        let online = QNetwork::new(spec, seed)?;
        let target = online.clone();
        Ok(DqnLearner {
            cfg,
            online,
            target,
            adam: Adam::new(cfg.adam),
        })
    }

    /// The online network.
    pub fn online(&self) -> &QNetwork {
        &self.online
    }

    /// The target network.
    pub fn target(&self) -> &QNetwork {
        &self.target
    }

    /// The optimiser.
    pub fn adam(&self) -> &Adam {
        &self.adam
    }

    /// Updates taken so far.
    pub fn steps(&self) -> u64 {
        self.adam.steps()
    }

    /// A frozen copy of the online network for acting.
    pub fn snapshot(&self) -> ActSnapshot {
        ActSnapshot::new(&self.online)
    }

    /// One DQN update on a batch (see the module docs).
    pub fn train_step(&mut self, batch: DqnBatch) -> anyhow::Result<DqnStepStats> {
        let n = batch.len();
        let (obs_len, n_actions) = (self.online.obs_len(), self.online.n_actions());
        anyhow::ensure!(n > 0, "empty batch");
        anyhow::ensure!(
            batch.obs.len() == n * obs_len && batch.next_obs.len() == n * obs_len,
            "observations must be N x {obs_len}"
        );
        anyhow::ensure!(
            batch.rewards.len() == n && batch.terminals.len() == n,
            "rewards and terminals must have N entries"
        );
        anyhow::ensure!(
            batch.actions.iter().all(|&a| a < n_actions),
            "action out of range (n_actions = {n_actions})"
        );
        let cfg = self.cfg;
        self.adam.cfg = cfg.adam;

        self.online.zero_grad();
        // The target network's pass on s' runs beside the online network's on s.
        let (online, target) = (&self.online, &self.target);
        let next_obs = &batch.next_obs;
        let (q, (target_next, online_next)) =
            online.net().forward_data_alongside(batch.obs, || {
                let online_next = cfg.double_dqn.then(|| online.q_values(next_obs));
                (target.q_values(next_obs), online_next)
            });
        let targets = td_targets(
            &target_next,
            online_next.as_deref(),
            &batch.rewards,
            &batch.terminals,
            n_actions,
            cfg.gamma,
        );

        let q_values = q.as_vec();
        let mean_q = (0..n)
            .map(|i| q_values[i * n_actions + batch.actions[i]] as f64)
            .sum::<f64>()
            / n as f64;
        let loss = huber_loss_on_actions(q, &batch.actions, &targets, cfg.huber_delta);
        let loss_value = loss.as_vec()[0];
        let _ = loss.backward();

        let norm = match cfg.max_grad_norm {
            Some(max) => clip_grad_norm(&self.online.params(), max),
            None => grad_norm(&self.online.params()),
        };
        self.adam.step(&mut self.online.params_mut());
        self.target.soft_update(&self.online, cfg.tau);
        Ok(DqnStepStats {
            loss: loss_value,
            mean_q: mean_q as f32,
            grad_norm: norm,
        })
    }

    /// All state as tensors: `online.*`, `target.*`, `adam.m.*`, `adam.v.*`, metadata `adam.step`.
    pub fn to_tensors(&self) -> Tensors {
        let mut t = Tensors::new();
        self.online.to_tensors("online.", &mut t);
        self.target.to_tensors("target.", &mut t);
        self.adam.to_tensors("adam", &self.online.params(), &mut t);
        t
    }

    /// Restores state written by [`DqnLearner::to_tensors`] (same architecture required).
    pub fn load_tensors(&mut self, t: &Tensors) -> anyhow::Result<()> {
        self.online.load_tensors("online.", t)?;
        self.target.load_tensors("target.", t)?;
        self.adam.load_tensors("adam", &self.online.params(), t)
    }

    /// Saves networks and optimiser state; [`DqnLearner::load`] then resumes bit for bit.
    pub fn save(&self, path: impl AsRef<Path>) -> anyhow::Result<()> {
        self.to_tensors().save(path)
    }

    /// Loads a checkpoint written by [`DqnLearner::save`].
    pub fn load(&mut self, path: impl AsRef<Path>) -> anyhow::Result<()> {
        self.load_tensors(&Tensors::load(path)?)
    }
}
