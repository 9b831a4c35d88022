//! Fitting the MDN-RNN on a `Collect` stage's rollouts (the `Fit` stage of `MdnRnn(...)`).
//!
//! 1. Every frame of `frames.rlds` is encoded with the VAE fitted by the stage named in `vae`
//!    (to μ, what the controller sees through `Encode("vae")`).
//! 2. `steps.rlds` beside it gives each frame's action and whether the episode ended after it, so
//!    step `t` has input `[z_t, onehot(a_t)]` and target `z_{t+1}` unless the episode ended at `t`.
//! 3. Training windows of `seq_len` steps start at uniformly drawn frames, preferring windows that
//!    lie inside one episode; where no episode is that long, a window is masked after its episode
//!    ends. Each Adam step uses `batch` windows (split over the worker threads), BPTT over the whole
//!    window, gradient-norm clipping at `clip`.
//!
//! Writes `rnn.safetensors` (weights; metadata `z_dim`, `action_dim`, `gaussians`) and `loss.csv`
//! (`step, nll, grad_norm, wall_time_s`, means over `log_every` steps) into the stage directory.

use crate::rnn::{MdnRnn, SeqBatch};
use crate::train::{adam, train_step};
use crate::MdnRnnConfig;
use anyhow::{ensure, Context};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rlrt_core::dataset::Reader;
use rlrt_core::metrics::MetricsTable;
use rlrt_core::{FitContext, Progress};
use std::time::Instant;

/// The weights file `fit` writes.
pub const WEIGHTS: &str = "rnn.safetensors";
/// Columns of `loss.csv`.
pub const LOSS_COLUMNS: [&str; 4] = ["step", "nll", "grad_norm", "wall_time_s"];

/// Encoded rollouts: per frame its latent, action and whether step `t → t+1` stays in the episode.
#[derive(Debug, Clone)]
pub struct Rollouts {
    /// Latent width.
    pub z_dim: usize,
    /// Latents, `[N, z_dim]`.
    pub z: Vec<f32>,
    /// Action index of each frame.
    pub actions: Vec<usize>,
    /// `valid[t]`: frame `t + 1` follows frame `t` in the same episode.
    pub valid: Vec<bool>,
}

impl Rollouts {
    /// Builds rollouts from latents and per-frame `[action, reward, ended]` rows.
    pub fn new(z_dim: usize, z: Vec<f32>, steps: &[[f32; 3]]) -> anyhow::Result<Rollouts> {
        let n = steps.len();
        ensure!(z.len() == n * z_dim, "latents and steps disagree in length");
        let actions = steps.iter().map(|s| s[0] as usize).collect();
        let valid = (0..n).map(|t| t + 1 < n && steps[t][2] == 0.0).collect();
        Ok(Rollouts {
            z_dim,
            z,
            actions,
            valid,
        })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// True when there are no frames.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }
}

/// Draws training windows from [`Rollouts`].
pub struct Sampler {
    starts_full: Vec<usize>,
    starts_any: Vec<usize>,
    seq_len: usize,
    action_dim: usize,
}

impl Sampler {
    /// A sampler of windows of `seq_len` steps with `action_dim`-wide one-hot actions.
    pub fn new(r: &Rollouts, seq_len: usize, action_dim: usize) -> anyhow::Result<Sampler> {
        let n = r.len();
        // run[t]: consecutive valid steps from t.
        let mut run = vec![0usize; n + 1];
        for t in (0..n).rev() {
            run[t] = if r.valid[t] { run[t + 1] + 1 } else { 0 };
        }
        let starts_full: Vec<usize> = (0..n).filter(|&t| run[t] >= seq_len).collect();
        let starts_any: Vec<usize> = (0..n).filter(|&t| run[t] >= 1).collect();
        ensure!(
            !starts_any.is_empty(),
            "the rollouts have no two consecutive frames of one episode"
        );
        Ok(Sampler {
            starts_full,
            starts_any,
            seq_len,
            action_dim,
        })
    }

    /// True when every window lies inside one episode (some episode is at least `seq_len + 1`
    /// frames long).
    pub fn full_windows(&self) -> bool {
        !self.starts_full.is_empty()
    }

    /// A batch of `batch` windows.
    pub fn sample(&self, r: &Rollouts, batch: usize, rng: &mut ChaCha8Rng) -> SeqBatch<f32> {
        let (t_len, zd, ad) = (self.seq_len, r.z_dim, self.action_dim);
        let starts = if self.starts_full.is_empty() {
            &self.starts_any
        } else {
            &self.starts_full
        };
        let width = zd + ad;
        let mut x = vec![0.0f32; t_len * batch * width];
        let mut target = vec![0.0f32; t_len * batch * zd];
        let mut mask = vec![0.0f32; t_len * batch];
        for b in 0..batch {
            let s = starts[rng.gen_range(0..starts.len())];
            for t in 0..t_len {
                let f = s + t;
                if f >= r.len() || !r.valid[f] {
                    break;
                }
                let row = t * batch + b;
                x[row * width..row * width + zd].copy_from_slice(&r.z[f * zd..(f + 1) * zd]);
                x[row * width + zd + r.actions[f]] = 1.0;
                target[row * zd..(row + 1) * zd].copy_from_slice(&r.z[(f + 1) * zd..(f + 2) * zd]);
                mask[row] = 1.0;
            }
        }
        SeqBatch {
            steps: t_len,
            batch,
            x,
            target,
            mask,
        }
    }
}

/// Reads `steps.rlds` (per frame `[action, reward, ended]`).
pub fn read_steps(reader: &Reader) -> anyhow::Result<Vec<[f32; 3]>> {
    ensure!(
        reader.shape() == [3],
        "steps.rlds holds rows of shape {:?}, expected [3]",
        reader.shape()
    );
    (0..reader.len())
        .map(|i| {
            let o = reader.get(i)?;
            let v = o.as_f32().context("steps.rlds must hold f32 rows")?;
            Ok([v[0], v[1], v[2]])
        })
        .collect()
}

/// Encodes every frame of `frames` with `vae`, in chunks, reporting progress.
pub fn encode_frames(
    frames: &Reader,
    vae: &mut dyn rlrt_core::Abstraction,
    progress: &dyn Progress,
) -> anyhow::Result<Vec<f32>> {
    const CHUNK: u64 = 256;
    let mut z = Vec::with_capacity(frames.len() as usize * vae.latent_dim());
    let mut start = 0;
    while start < frames.len() {
        let end = (start + CHUNK).min(frames.len());
        let batch: Vec<_> = (start..end)
            .map(|i| frames.get(i))
            .collect::<anyhow::Result<_>>()?;
        for v in vae.encode(&batch)? {
            z.extend_from_slice(&v);
        }
        progress.set_message(&format!("encoding frames: {end}/{}", frames.len()));
        start = end;
    }
    Ok(z)
}

/// Trains a fresh MDN-RNN (initialised from `seed`) on `rollouts`; returns it and each step's loss.
pub fn train(
    cfg: &MdnRnnConfig,
    rollouts: &Rollouts,
    seed: u64,
    progress: &dyn Progress,
    mut log: Option<&mut MetricsTable>,
) -> anyhow::Result<(MdnRnn<f32>, Vec<f64>)> {
    if let Some(&max) = rollouts.actions.iter().max() {
        ensure!(
            max < cfg.actions,
            "the dataset has action index {max}, but `actions` is {}: set it to the env's number of actions",
            cfg.actions
        );
    }
    let mut init = ChaCha8Rng::seed_from_u64(seed);
    let mut model: MdnRnn<f32> = MdnRnn::new(
        rollouts.z_dim,
        cfg.actions,
        cfg.hidden,
        cfg.gaussians,
        || init.gen::<f64>(),
    );
    let mut adam = adam(cfg.learning_rate);
    let sampler = Sampler::new(rollouts, cfg.seq_len, cfg.actions)?;
    if !sampler.full_windows() {
        tracing::warn!(
            seq_len = cfg.seq_len,
            "no episode has seq_len + 1 frames: windows are masked after their episode ends"
        );
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x4d44_4e5f_524e_4e5f);
    let threads = rlrt_nn::threads::num_threads().clamp(1, cfg.batch);
    let started = Instant::now();
    let mut losses = Vec::with_capacity(cfg.steps as usize);
    let (mut acc_loss, mut acc_norm, mut acc_n) = (0.0, 0.0, 0u64);
    for step in 1..=cfg.steps {
        let parts: Vec<SeqBatch<f32>> = (0..threads)
            .map(|p| {
                let size = cfg.batch / threads + usize::from(p < cfg.batch % threads);
                sampler.sample(rollouts, size, &mut rng)
            })
            .collect();
        let (loss, norm) = train_step(&mut model, &mut adam, &parts, cfg.clip);
        ensure!(
            loss.is_finite(),
            "MDN-RNN training diverged at step {step} (loss {loss}); lower learning_rate"
        );
        losses.push(loss);
        acc_loss += loss;
        acc_norm += norm;
        acc_n += 1;
        if step % cfg.log_every == 0 || step == cfg.steps {
            let nll = acc_loss / acc_n as f64;
            if let Some(t) = log.as_deref_mut() {
                t.append(&[
                    step.into(),
                    nll.into(),
                    (acc_norm / acc_n as f64).into(),
                    started.elapsed().as_secs_f64().into(),
                ])?;
            }
            progress.set_position(step);
            progress.set_message(&format!("MDN-RNN step {step}: NLL {nll:.3} per latent dim"));
            (acc_loss, acc_norm, acc_n) = (0.0, 0.0, 0);
        }
    }
    Ok((model, losses))
}

/// The `Fit` stage: encode, train, write `rnn.safetensors` and `loss.csv`.
pub fn fit(cfg: &MdnRnnConfig, ctx: &FitContext<'_>) -> anyhow::Result<()> {
    let data_dir = ctx
        .dataset
        .parent()
        .context("the dataset path has no directory")?;
    let frames = Reader::open(ctx.dataset)?;
    let steps_path = data_dir.join("steps.rlds");
    let steps = read_steps(&Reader::open(&steps_path).with_context(|| {
        format!(
            "the MDN-RNN needs the actions and episode ends in {} (set `sequences: true` on the Collect stage that wrote the frames)",
            steps_path.display()
        )
    })?)?;
    ensure!(
        steps.len() as u64 == frames.len(),
        "{} has {} rows for {} frames",
        steps_path.display(),
        steps.len(),
        frames.len()
    );
    let mut vae = ctx
        .build
        .artifacts
        .abstraction(&cfg.vae)
        .with_context(|| format!("loading the VAE of stage `{}`", cfg.vae))?;
    let z_dim = vae.latent_dim();
    let started = Instant::now();
    let z = encode_frames(&frames, vae.as_mut(), ctx.build.progress)?;
    tracing::info!(
        frames = frames.len(),
        seconds = started.elapsed().as_secs_f64(),
        "frames encoded"
    );
    let rollouts = Rollouts::new(z_dim, z, &steps)?;
    let mut log = MetricsTable::open(&ctx.build.stage_dir.join("loss.csv"), &LOSS_COLUMNS)?;
    log.truncate_to(0)?;
    let (model, losses) = train(
        cfg,
        &rollouts,
        ctx.build.seed,
        ctx.build.progress,
        Some(&mut log),
    )?;
    model.save(&ctx.build.stage_dir.join(WEIGHTS))?;
    tracing::info!(
        first = losses.first().copied().unwrap_or(f64::NAN),
        last = losses.last().copied().unwrap_or(f64::NAN),
        seconds = started.elapsed().as_secs_f64(),
        "MDN-RNN fitted"
    );
    Ok(())
}
