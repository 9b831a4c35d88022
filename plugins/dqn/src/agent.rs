//! The DQN agent: ε-greedy acting, replay, the update rule, and its full saved state.
//!
//! Per env step the runner calls [`Agent::act`], [`Agent::observe`] and [`Agent::learn`]:
//! 1. the first `warmup_steps` actions are uniform; after them ε falls linearly from
//!    `epsilon_start` to `epsilon_end` over `epsilon_decay_steps`;
//! 2. every transition goes into the replay buffer (its newest frame only, with the shaped reward);
//! 3. after the warm-up, every `train_freq` env steps, [`DqnAgent::update`] samples a batch and
//!    runs one learning step, [`DqnLearner::update`] (TD targets, Huber loss, Adam, target update).
//!
//! Everything random comes from one ChaCha8 stream seeded by the stage seed (network
//! initialisation uses a seed drawn from it first), and the numeric kernels are deterministic for a
//! fixed thread count, so a seed fixes every number of a run. [`Agent::save`] writes all of the
//! state; after [`Agent::load`] a run continues bit for bit.

use crate::replay::{Frame, ReplayBuffer};
use crate::{DqnConfig, ValueNetwork};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rlrt_core::metrics::{Cell, MetricsTable};
use rlrt_core::prelude::*;
use rlrt_core::{anyhow, DType, MetricColumn, Metrics, ObsData};
use rlrt_nn::checkpoint::Tensors;
use rlrt_nn::nets::{argmax, QNetSpec, QNetwork};
use rlrt_nn::{DqnLearner, UpdateStats};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Columns of `learn.csv` (one row per `log_every` learning steps, means over them).
pub const LEARN_COLUMNS: [&str; 6] = [
    "update",
    "env_steps",
    "loss",
    "mean_q",
    "grad_norm",
    "epsilon",
];

/// Sums of [`UpdateStats`] since the last `learn.csv` row.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
struct Window {
    count: u64,
    loss: f64,
    mean_q: f64,
    grad_norm: f64,
}

/// The DQN agent.
pub struct DqnAgent {
    cfg: DqnConfig,
    learner: DqnLearner,
    replay: ReplayBuffer,
    rng: ChaCha8Rng,
    obs_shape: Vec<usize>,
    obs_dtype: DType,
    n_actions: usize,
    /// Frames per observation the replay buffer deduplicates (1: observations stored whole).
    stack: usize,
    /// Whether `stack` was confirmed by a first episode.
    stack_checked: bool,
    env_steps: u64,
    /// A transition arrived since the last `learn()`.
    pending: bool,
    window: Window,
    learn_csv: Option<MetricsTable>,
    stage_dir: PathBuf,
    scratch: Vec<f32>,
}

/// The counters and random stream, saved as `state.json` (floats as their bit patterns).
#[derive(Serialize, Deserialize)]
struct SavedState {
    config: DqnConfig,
    env_steps: u64,
    updates: u64,
    pending: bool,
    stack: usize,
    stack_checked: bool,
    rng: ChaCha8Rng,
    window_count: u64,
    window_bits: [u64; 3],
}

impl DqnAgent {
    /// A fresh agent for the context's spaces, seeded by `ctx.build.seed`.
    pub fn new(cfg: DqnConfig, ctx: &AgentContext<'_>) -> Result<DqnAgent> {
        let n_actions = ctx.action_space.discrete_n().ok_or_else(|| {
            anyhow::anyhow!(
                "Dqn needs a Discrete action space, got {:?}",
                ctx.action_space
            )
        })?;
        let (obs_dtype, obs_shape) = match ctx.observation_space {
            Space::Box { dtype, shape, .. } => (*dtype, shape.clone()),
            other => anyhow::bail!("Dqn needs Box observations, got {other:?}"),
        };
        let spec = q_net_spec(&cfg, obs_dtype, &obs_shape, n_actions)?;
        crate::footprint::ensure_networks_fit(&spec, cfg.batch_size)?;
        let mut seeder = ChaCha8Rng::seed_from_u64(ctx.build.seed);
        let learner = DqnLearner::new(&spec, cfg.update_config(), seeder.gen())?;
        let rng = ChaCha8Rng::seed_from_u64(seeder.gen());
        let stack = if cfg.dedup_frames && obs_shape.len() >= 2 && obs_shape[0] >= 2 {
            obs_shape[0]
        } else {
            1
        };
        let replay = new_replay(&cfg, stack, obs_dtype, &obs_shape)?;
        tracing::info!(
            network = ?spec,
            replay_capacity = cfg.replay_capacity,
            replay_mib = replay.memory_bytes() as f64 / (1024.0 * 1024.0),
            replay_bytes_per_transition = replay.memory_bytes() as f64 / cfg.replay_capacity as f64,
            frames_per_obs = stack,
            "Dqn agent created; replay buffer memory when full",
        );
        Ok(DqnAgent {
            learner,
            replay,
            rng,
            obs_shape,
            obs_dtype,
            n_actions,
            stack,
            stack_checked: false,
            env_steps: 0,
            pending: false,
            window: Window::default(),
            learn_csv: None,
            stage_dir: ctx.build.stage_dir.to_path_buf(),
            scratch: Vec::new(),
            cfg,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DqnConfig {
        &self.cfg
    }

    /// The replay buffer.
    pub fn replay(&self) -> &ReplayBuffer {
        &self.replay
    }

    /// The online Q-network.
    pub fn online(&self) -> &QNetwork {
        self.learner.online()
    }

    /// The target Q-network.
    pub fn target(&self) -> &QNetwork {
        self.learner.target()
    }

    /// Env steps observed so far.
    pub fn env_steps(&self) -> u64 {
        self.env_steps
    }

    /// Learning steps run so far.
    pub fn updates(&self) -> u64 {
        self.learner.updates()
    }

    /// The exploration rate of the next `Explore` action (1 during the warm-up).
    pub fn epsilon(&self) -> f64 {
        let c = &self.cfg;
        if self.env_steps < c.warmup_steps {
            return 1.0;
        }
        let done = (self.env_steps - c.warmup_steps) as f64 / c.epsilon_decay_steps.max(1) as f64;
        c.epsilon_start + done.min(1.0) * (c.epsilon_end - c.epsilon_start)
    }

    /// Elements of one frame as the replay buffer stores it.
    fn frame_len(&self) -> usize {
        self.obs_shape.iter().product::<usize>() / self.stack
    }

    /// Checks that `obs` belongs to the observation space.
    fn check_obs(&self, obs: &Obs) -> Result<()> {
        anyhow::ensure!(
            obs.shape == self.obs_shape && obs.dtype() == self.obs_dtype,
            "Dqn: observation of shape {:?} ({:?}), expected {:?} ({:?})",
            obs.shape,
            obs.dtype(),
            self.obs_shape,
            self.obs_dtype
        );
        Ok(())
    }

    /// The greedy action for one observation: batch-1 forward pass of the online network on
    /// its current weights (no copy).
    fn greedy(&mut self, obs: &Obs) -> usize {
        write_input(obs, &mut self.scratch);
        argmax(&self.learner.online().q_values(&self.scratch))
    }

    /// One learning step: a uniformly sampled batch through [`DqnLearner::update`].
    pub fn update(&mut self) -> Result<UpdateStats> {
        let batch = self.replay.sample(self.cfg.batch_size, &mut self.rng);
        self.learner.update(batch)
    }

    /// Adds one update to the `learn.csv` window and writes a row when the window is full.
    fn log_update(&mut self, s: &UpdateStats) -> Result<()> {
        let w = &mut self.window;
        w.count += 1;
        w.loss += s.loss;
        w.mean_q += s.mean_q;
        w.grad_norm += s.grad_norm;
        if w.count < self.cfg.log_every {
            return Ok(());
        }
        let k = w.count as f64;
        let row = [
            Cell::from(self.learner.updates()),
            Cell::from(self.env_steps),
            Cell::from(w.loss / k),
            Cell::from(w.mean_q / k),
            Cell::from(w.grad_norm / k),
            Cell::from(self.epsilon()),
        ];
        self.window = Window::default();
        // Opened on first use: on resume the runner has already cut it back to the checkpoint.
        if self.learn_csv.is_none() {
            let table = MetricsTable::open(&self.stage_dir.join("learn.csv"), &LEARN_COLUMNS)?;
            self.learn_csv = Some(table);
        }
        if let Some(table) = self.learn_csv.as_mut() {
            table.append(&row)?;
        }
        Ok(())
    }

    /// Stores the first frame of an episode; on the first episode, confirms that stacked
    /// observations really are `FrameStack` stacks (all frames equal at reset), and otherwise
    /// falls back to storing observations whole.
    fn start_replay_episode(&mut self, obs: &Obs) -> Result<()> {
        if self.stack > 1 && !self.stack_checked {
            if !frames_all_equal(obs, self.frame_len()) && self.replay.is_empty() {
                tracing::info!(shape = ?obs.shape, "Dqn: observations are not frame stacks; storing them whole");
                self.stack = 1;
                self.replay = new_replay(&self.cfg, 1, self.obs_dtype, &self.obs_shape)?;
            }
            self.stack_checked = true;
        }
        if self.stack > 1 {
            anyhow::ensure!(
                frames_all_equal(obs, self.frame_len()),
                "Dqn: the first observation of an episode is not a reset-padded frame stack \
                 (its {} frames differ); set `dedup_frames: false`",
                self.stack
            );
        }
        self.replay
            .begin_episode(Frame::newest(obs, self.frame_len()))
    }
}

impl Agent for DqnAgent {
    fn act(&mut self, obs: &Obs, mode: ActMode) -> Result<Action> {
        self.check_obs(obs)?;
        let action = match mode {
            ActMode::Greedy => self.greedy(obs),
            ActMode::Explore => {
                if self.env_steps < self.cfg.warmup_steps || self.rng.gen::<f64>() < self.epsilon()
                {
                    self.rng.gen_range(0..self.n_actions)
                } else {
                    self.greedy(obs)
                }
            }
        };
        Ok(Action::Discrete(action))
    }

    fn begin_episode(&mut self, obs: &Obs) -> Result<()> {
        self.check_obs(obs)?;
        self.start_replay_episode(obs)
    }

    fn observe(&mut self, t: &Transition<'_>) -> Result<()> {
        self.check_obs(t.obs)?;
        self.check_obs(t.next_obs)?;
        let action = t.action.index().filter(|&a| a < self.n_actions);
        let action = action.ok_or_else(|| {
            anyhow::anyhow!(
                "Dqn: action {:?} is not one of its {}",
                t.action,
                self.n_actions
            )
        })?;
        if self.stack > 1 {
            // next_obs must be obs shifted by one frame, or the stored stacks would be wrong.
            let shift = self.frame_len();
            let same = match (&t.obs.data, &t.next_obs.data) {
                (ObsData::U8(a), ObsData::U8(b)) => a[shift..] == b[..b.len() - shift],
                (ObsData::F32(a), ObsData::F32(b)) => a[shift..] == b[..b.len() - shift],
                _ => false,
            };
            anyhow::ensure!(
                same,
                "Dqn: next_obs is not obs shifted by one frame; set `dedup_frames: false`"
            );
        }
        self.replay.push(
            action,
            t.reward as f32,
            t.shaped_reward as f32,
            Frame::newest(t.next_obs, self.frame_len()),
            t.terminated,
            t.truncated,
        )?;
        self.env_steps += 1;
        self.pending = true;
        Ok(())
    }

    fn learn(&mut self) -> Result<Option<Metrics>> {
        let c = &self.cfg;
        let due = self.pending
            && self.env_steps >= c.warmup_steps
            && self.env_steps.is_multiple_of(c.train_freq)
            && self.replay.len() >= c.batch_size;
        self.pending = false;
        if !due {
            return Ok(None);
        }
        let stats = self.update()?;
        self.log_update(&stats)?;
        Ok(Some(Metrics::from([
            ("loss".to_string(), stats.loss),
            ("mean_q".to_string(), stats.mean_q),
            ("grad_norm".to_string(), stats.grad_norm),
        ])))
    }

    fn state_metrics(&self) -> Metrics {
        Metrics::from([
            ("epsilon".to_string(), self.epsilon()),
            ("replay_size".to_string(), self.replay.len() as f64),
            ("updates".to_string(), self.updates() as f64),
        ])
    }

    fn progress_note(&self) -> Option<String> {
        (self.cfg.precision == rlrt_nn::Precision::Bf16)
            .then(|| format!("bf16 on {}", self.learner.isa().name()))
    }

    fn metric_columns(&self) -> Vec<MetricColumn> {
        use rlrt_core::EpisodeSummary::{MeanOfUpdates, StateAtEnd};
        [
            ("loss", MeanOfUpdates),
            ("epsilon", StateAtEnd),
            ("mean_q", MeanOfUpdates),
        ]
        .map(|(name, summary)| MetricColumn { name, summary })
        .to_vec()
    }

    fn values(&mut self, batch: &[Obs]) -> Result<Option<Vec<f64>>> {
        let mut input = Vec::with_capacity(batch.len() * self.online().obs_len());
        let mut one = Vec::new();
        for obs in batch {
            self.check_obs(obs)?;
            write_input(obs, &mut one);
            input.extend_from_slice(&one);
        }
        if batch.is_empty() {
            return Ok(Some(Vec::new()));
        }
        let q = match self.cfg.values_from {
            ValueNetwork::Online => self.online().q_values(&input),
            ValueNetwork::Target => self.target().q_values(&input),
        };
        Ok(Some(
            q.chunks_exact(self.n_actions)
                .map(|row| row[argmax(row)] as f64)
                .collect(),
        ))
    }

    fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir)?;
        self.learner.save(dir.join("networks.safetensors"))?;

        self.replay.save(&dir.join("replay.bin"))?;

        let state = SavedState {
            config: self.cfg.clone(),
            env_steps: self.env_steps,
            updates: self.updates(),
            pending: self.pending,
            stack: self.stack,
            stack_checked: self.stack_checked,
            rng: self.rng.clone(),
            window_count: self.window.count,
            window_bits: [
                self.window.loss.to_bits(),
                self.window.mean_q.to_bits(),
                self.window.grad_norm.to_bits(),
            ],
        };
        let mut f = std::fs::File::create(dir.join("state.json"))?;
        f.write_all(&serde_json::to_vec_pretty(&state)?)?;
        f.sync_all()?;
        Ok(())
    }

    fn load(&mut self, dir: &Path) -> Result<()> {
        let read = |name: &str| {
            let path = dir.join(name);
            std::fs::read(&path).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))
        };
        let state: SavedState = serde_json::from_slice(&read("state.json")?)
            .map_err(|e| anyhow::anyhow!("{}: {e}", dir.join("state.json").display()))?;
        anyhow::ensure!(
            state.config == self.cfg,
            "the checkpoint in {} was written by a Dqn with a different configuration",
            dir.display()
        );
        let networks = dir.join("networks.safetensors");
        self.learner.load_tensors(&Tensors::load(&networks)?)?;
        anyhow::ensure!(
            self.learner.updates() == state.updates,
            "{} holds {} updates, state.json {}: the checkpoint is inconsistent",
            networks.display(),
            self.learner.updates(),
            state.updates
        );
        let path = dir.join("replay.bin");
        self.replay = ReplayBuffer::load(&path, self.n_actions)?;
        anyhow::ensure!(
            self.replay.obs_len() == self.online().obs_len() && self.replay.stack() == state.stack,
            "{} does not match the agent's observations",
            path.display()
        );
        self.env_steps = state.env_steps;
        self.pending = state.pending;
        self.stack = state.stack;
        self.stack_checked = state.stack_checked;
        self.rng = state.rng;
        let [loss, mean_q, grad_norm] = state.window_bits.map(f64::from_bits);
        self.window = Window {
            count: state.window_count,
            loss,
            mean_q,
            grad_norm,
        };
        self.learn_csv = None;
        Ok(())
    }
}

/// The Q-network for the observation space: Nature CNN for byte stacks `[k, H, W]` (or one
/// frame `[H, W]`), an MLP of `cfg.hidden` for float observations.
fn q_net_spec(
    cfg: &DqnConfig,
    dtype: DType,
    shape: &[usize],
    n_actions: usize,
) -> Result<QNetSpec> {
    Ok(match (dtype, shape) {
        (DType::U8, &[channels, height, width]) => QNetSpec::NatureCnn { channels, height, width, n_actions },
        (DType::U8, &[height, width]) => QNetSpec::NatureCnn { channels: 1, height, width, n_actions },
        (DType::U8, _) => anyhow::bail!(
            "Dqn: byte observations must be [k, H, W] frame stacks (e.g. view [Grayscale, FrameStack(4)]), got {shape:?}"
        ),
        (DType::F32, _) => QNetSpec::Mlp { inputs: shape.iter().product(), hidden: cfg.hidden.clone(), n_actions },
    })
}

/// A replay buffer for observations of `shape` whose first axis is a stack of `stack` frames.
fn new_replay(
    cfg: &DqnConfig,
    stack: usize,
    dtype: DType,
    shape: &[usize],
) -> Result<ReplayBuffer> {
    let frame_shape = if stack > 1 { &shape[1..] } else { shape };
    ReplayBuffer::new(cfg.replay_capacity, stack, frame_shape, dtype == DType::U8)
}

/// Whether all `frame_len`-element frames of `obs` are equal.
fn frames_all_equal(obs: &Obs, frame_len: usize) -> bool {
    match &obs.data {
        ObsData::U8(v) => v.chunks_exact(frame_len).all(|f| f == &v[..frame_len]),
        ObsData::F32(v) => v.chunks_exact(frame_len).all(|f| f == &v[..frame_len]),
    }
}

/// Writes `obs` as network input into `out` (bytes scaled by `1/255`).
fn write_input(obs: &Obs, out: &mut Vec<f32>) {
    out.clear();
    match &obs.data {
        ObsData::U8(v) => out.extend(v.iter().map(|&b| b as f32 * (1.0 / 255.0))),
        ObsData::F32(v) => out.extend_from_slice(v),
    }
}
