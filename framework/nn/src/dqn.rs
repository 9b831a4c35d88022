//! The DQN update (Mnih et al. 2015) with a soft target network: [`DqnLearner::update`] is the
//! whole learning step, in the order of CleanRL's `dqn_atari.py` training block:
//! 1. `Q_online(s, ·)` on the autograd tape, and without gradient `Q_target(s', ·)` (and
//!    `Q_online(s', ·)` for double DQN);
//! 2. TD targets `y = r + γ · (1 − terminated) · Q_target(s', a*)` ([`td_targets`]);
//! 3. mean Huber loss between `Q_online(s, a)` and `y` ([`huber_loss_on_actions`]), backward;
//! 4. gradient-norm clipping and one Adam step;
//! 5. every `target_update_every` updates, `θ_target ← (1 − τ) θ_target + τ θ_online`.
//!
//! The `Dqn` agent plugin calls it for every learning step and `rlrt bench nn` times it.

use std::path::Path;

use dfdx::prelude::*;

use crate::bf16::{Isa, Precision};
use crate::checkpoint::Tensors;
use crate::nets::{argmax, QNetSpec, QNetwork};
use crate::optim::{clip_grad_norm, grad_norm, Adam, AdamConfig};

/// Hyper-parameters of one update. The `Dqn` agent fills them from its scenario configuration;
/// the defaults are the LPSA paper's Table 1 (with Huber δ = 1 and the gradient norm clipped at 10).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateConfig {
    /// Discount γ. Default `0.95`.
    pub gamma: f32,
    /// Soft target update rate τ (1 = hard copy). Default `0.01`.
    pub tau: f32,
    /// Updates between target updates. Default `1` (after every update).
    pub target_update_every: u64,
    /// Huber loss threshold δ. Default `1.0`.
    pub huber_delta: f32,
    /// Clip the global gradient norm to this value, if set. Default `Some(10.0)`.
    pub max_grad_norm: Option<f32>,
    /// Choose the bootstrap action with the online network (double DQN). Default `false`.
    pub double_dqn: bool,
    /// Adam's hyper-parameters. Default: learning rate `4e-4`, PyTorch's β and ε.
    pub adam: AdamConfig,
    /// The precision of the networks' products (forward and backward). Default
    /// [`Precision::F32`]; under [`Precision::Bf16`] the weights, Adam, loss and targets stay
    /// f32.
    pub precision: Precision,
}

impl Default for UpdateConfig {
    fn default() -> UpdateConfig {
        UpdateConfig {
            gamma: 0.95,
            tau: 0.01,
            target_update_every: 1,
            huber_delta: 1.0,
            max_grad_norm: Some(10.0),
            double_dqn: false,
            adam: AdamConfig {
                lr: 4e-4,
                ..AdamConfig::default()
            },
            precision: Precision::F32,
        }
    }
}

/// A batch of transitions, owned so the observations move into the network without a copy.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DqnBatch {
    /// `N × obs_len` observations `s`, row-major, as network input.
    pub obs: Vec<f32>,
    /// `N` actions taken.
    pub actions: Vec<usize>,
    /// `N` rewards to learn from (the shaped rewards, if shaping is used).
    pub rewards: Vec<f32>,
    /// `N × obs_len` next observations `s'`.
    pub next_obs: Vec<f32>,
    /// `N` flags: `s'` is terminal (no bootstrap). A time-limit truncation is *not* terminal.
    pub terminated: Vec<bool>,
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

/// What one update measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateStats {
    /// The Huber loss of the batch (before the update).
    pub loss: f64,
    /// Mean `Q_online(s, a)` of the batch's actions (before the update).
    pub mean_q: f64,
    /// Global gradient L2 norm before clipping.
    pub grad_norm: f64,
}

/// TD targets `y_i = r_i + γ · (1 − terminated_i) · Q_target(s'_i, a*_i)` from the target
/// network's values on `s'` (`N × n_actions`, row-major); `a*` maximises `online_next_q` when
/// given (double DQN), else `target_next_q` (NaN never wins, first index among ties).
pub fn td_targets(
    target_next_q: &[f32],
    online_next_q: Option<&[f32]>,
    rewards: &[f32],
    terminated: &[bool],
    n_actions: usize,
    gamma: f32,
) -> Vec<f32> {
    let n = rewards.len();
    assert_eq!(target_next_q.len(), n * n_actions);
    assert_eq!(terminated.len(), n);
    let select = online_next_q.unwrap_or(target_next_q);
    assert_eq!(select.len(), n * n_actions);
    (0..n)
        .map(|i| {
            let row = i * n_actions..(i + 1) * n_actions;
            let best = argmax(&select[row.clone()]);
            let bootstrap = if terminated[i] {
                0.0
            } else {
                target_next_q[row][best]
            };
            rewards[i] + gamma * bootstrap
        })
        .collect()
}

/// Mean Huber loss (threshold `delta`) between `q[i, actions[i]]` and `targets[i]`, on `q`'s
/// tape, and the mean of those `q[i, actions[i]]`.
pub fn huber_loss_on_actions<T: Tape<f32, Cpu>>(
    q: Tensor<(usize, usize), f32, Cpu, T>,
    actions: &[usize],
    targets: &[f32],
    delta: f32,
) -> (Tensor<Rank0, f32, Cpu, T>, f64) {
    let (n, a) = *q.shape();
    assert_eq!(actions.len(), n);
    assert_eq!(targets.len(), n);
    assert!(actions.iter().all(|&x| x < a), "action index out of range");
    let dev = q.device().clone();
    let q_taken: Tensor<(usize,), f32, Cpu, T> =
        q.select(dev.tensor_from_vec(actions.to_vec(), (n,)));
    let mean_q = q_taken.as_vec().iter().map(|&v| v as f64).sum::<f64>() / n as f64;
    let loss = huber_loss(q_taken, dev.tensor_from_vec(targets.to_vec(), (n,)), delta);
    (loss, mean_q)
}

/// Online and target Q-networks with their Adam: everything a DQN agent trains.
#[derive(Debug, Clone)]
pub struct DqnLearner {
    /// Hyper-parameters (may be changed between updates).
    pub cfg: UpdateConfig,
    online: QNetwork,
    target: QNetwork,
    adam: Adam,
}

impl DqnLearner {
    /// A learner whose target network starts as a copy of the online one (initialised from `seed`).
    pub fn new(spec: &QNetSpec, cfg: UpdateConfig, seed: u64) -> anyhow::Result<DqnLearner> {
        anyhow::ensure!(
            cfg.target_update_every >= 1,
            "target_update_every must be at least 1"
        );
        let mut online = QNetwork::new(spec, seed)?;
        online.set_precision(cfg.precision)?;
        let target = online.clone();
        Ok(DqnLearner {
            cfg,
            online,
            target,
            adam: Adam::new(cfg.adam),
        })
    }

    /// The online network (the one that acts and learns).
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

    /// The path the networks' products run on (see [`crate::bf16::isa_for`]).
    pub fn isa(&self) -> Isa {
        self.online.isa()
    }

    /// Updates taken so far.
    pub fn updates(&self) -> u64 {
        self.adam.steps()
    }

    /// One DQN learning step on a batch (the steps are listed in the module docs).
    pub fn update(&mut self, batch: DqnBatch) -> anyhow::Result<UpdateStats> {
        self.check(&batch)?;
        let c = self.cfg;
        self.adam.cfg = c.adam;
        if c.precision != self.online.precision() {
            self.online.set_precision(c.precision)?;
            self.target.set_precision(c.precision)?;
        }

        // 1. Q(s, ·) on the online network's tape, and beside it (sharing the worker threads) the
        //    values on s' without gradient: Q_target(s', ·), and Q_online(s', ·) for double DQN.
        self.online.zero_grad();
        let (online, target, next_obs) = (&self.online, &self.target, &batch.next_obs);
        let (q, (q_next_target, q_next_online)) =
            online.net().forward_data_alongside(batch.obs, || {
                let q_next_online = c.double_dqn.then(|| online.q_values(next_obs));
                (target.q_values(next_obs), q_next_online)
            });

        // 2. TD targets, no gradient. A truncated transition is not terminal: it bootstraps.
        let targets = td_targets(
            &q_next_target,
            q_next_online.as_deref(),
            &batch.rewards,
            &batch.terminated,
            self.online.n_actions(),
            c.gamma,
        );

        // 3. Huber loss between Q(s, a) of the actions taken and the targets; backward fills
        //    the online network's gradients.
        let (loss, mean_q) = huber_loss_on_actions(q, &batch.actions, &targets, c.huber_delta);
        let loss_value = loss.array() as f64;
        let _ = loss.backward();

        // 4. Clip the gradient norm, take an Adam step.
        let norm = match c.max_grad_norm {
            Some(max) => clip_grad_norm(&self.online.params(), max),
            None => grad_norm(&self.online.params()),
        };
        self.adam.step(&mut self.online.params_mut());

        // 5. Soft target update θ' ← (1 − τ)·θ' + τ·θ, every `target_update_every` updates.
        if self.updates().is_multiple_of(c.target_update_every) {
            self.target.soft_update(&self.online, c.tau);
        }
        Ok(UpdateStats {
            loss: loss_value,
            mean_q,
            grad_norm: norm as f64,
        })
    }

    /// Checks that a batch fits the networks.
    fn check(&self, batch: &DqnBatch) -> anyhow::Result<()> {
        let n = batch.len();
        let (obs_len, n_actions) = (self.online.obs_len(), self.online.n_actions());
        anyhow::ensure!(n > 0, "empty batch");
        anyhow::ensure!(
            batch.obs.len() == n * obs_len && batch.next_obs.len() == n * obs_len,
            "observations must be N x {obs_len}"
        );
        anyhow::ensure!(
            batch.rewards.len() == n && batch.terminated.len() == n,
            "rewards and terminated must have N entries"
        );
        anyhow::ensure!(
            batch.actions.iter().all(|&a| a < n_actions),
            "action out of range (n_actions = {n_actions})"
        );
        Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() <= 1e-6 * b.abs().max(1.0)
    }

    #[test]
    fn td_targets_bootstrap_from_the_target_networks_best_action_unless_terminated() {
        // Two actions, three transitions; the last one is terminal.
        let target_next = [1.0, 3.0, 2.0, 0.5, 4.0, 4.0];
        let rewards = [1.0, -1.0, 0.5];
        let terminated = [false, false, true];
        let y = td_targets(&target_next, None, &rewards, &terminated, 2, 0.9);
        // 1 + 0.9·max(1, 3) = 3.7;  −1 + 0.9·max(2, 0.5) = 0.8;  terminal: the reward 0.5.
        for (got, want) in y.iter().zip([3.7, 0.8, 0.5]) {
            assert!(close(*got, want), "{y:?}");
        }
    }

    #[test]
    fn double_dqn_targets_take_the_online_networks_action_and_the_target_networks_value() {
        let target_next = [1.0, 3.0, 2.0, 0.5, 4.0, 4.0];
        let online_next = [5.0, 0.0, 0.0, 1.0, 0.0, 9.0];
        let y = td_targets(
            &target_next,
            Some(&online_next),
            &[1.0, -1.0, 0.5],
            &[false, false, true],
            2,
            0.9,
        );
        // a* = 0: 1 + 0.9·1 = 1.9;  a* = 1: −1 + 0.9·0.5 = −0.55;  terminal: 0.5.
        for (got, want) in y.iter().zip([1.9, -0.55, 0.5]) {
            assert!(close(*got, want), "{y:?}");
        }
    }

    #[test]
    fn a_nan_value_is_never_the_bootstrap_action() {
        let y = td_targets(&[f32::NAN, 1.0, 2.0], None, &[0.0], &[false], 3, 0.5);
        assert_eq!(y, [1.0]);
    }

    #[test]
    fn huber_loss_is_quadratic_inside_delta_linear_outside_and_has_the_matching_gradient() {
        let dev = Cpu::default();
        // Q = [[1, 2], [3, 5]], actions [1, 0]: Q(s, a) = [2, 3]; targets [2.5, 0].
        let q: Tensor<(usize, usize), f32, Cpu, _> =
            dev.tensor_from_vec(vec![1.0, 2.0, 3.0, 5.0], (2, 2));
        let (loss, mean_q) = huber_loss_on_actions(q.leaky_trace(), &[1, 0], &[2.5, 0.0], 1.0);
        // |−0.5| ≤ 1: ½·0.25 = 0.125;  |3| > 1: 1·(3 − ½) = 2.5;  mean 1.3125.
        assert!(close(loss.array(), 1.3125), "loss {}", loss.array());
        assert_eq!(mean_q, 2.5);
        // d/dQ(s, a): (−0.5)/2 = −0.25 and clamp(3, ±1)/2 = 0.5; the other actions get 0.
        let grads = loss.backward();
        let g = grads.get(&q).as_vec();
        for (got, want) in g.iter().zip([0.0, -0.25, 0.5, 0.0]) {
            assert!(close(*got, want), "gradient {g:?}");
        }
    }

    #[test]
    fn the_target_network_moves_only_every_target_update_every_updates() {
        let spec = QNetSpec::Mlp {
            inputs: 3,
            hidden: vec![8],
            n_actions: 2,
        };
        let cfg = UpdateConfig {
            target_update_every: 3,
            tau: 0.5,
            ..UpdateConfig::default()
        };
        let mut learner = DqnLearner::new(&spec, cfg, 0).unwrap();
        let batch = DqnBatch {
            obs: vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
            actions: vec![0, 1],
            rewards: vec![1.0, -1.0],
            next_obs: vec![0.6, 0.5, 0.4, 0.3, 0.2, 0.1],
            terminated: vec![false, true],
        };
        let target_bits = |l: &DqnLearner| -> Vec<u32> {
            l.target()
                .params()
                .iter()
                .flat_map(|p| p.value().iter().map(|v| v.to_bits()).collect::<Vec<_>>())
                .collect()
        };
        let start = target_bits(&learner);
        learner.update(batch.clone()).unwrap();
        learner.update(batch.clone()).unwrap();
        assert_eq!(target_bits(&learner), start, "moved before update 3");
        learner.update(batch).unwrap();
        assert_ne!(target_bits(&learner), start, "did not move at update 3");
        assert_eq!(learner.updates(), 3);
    }
}
