//! Running a scenario's stages into a run directory.
//!
//! [`run_repetition`] is the stage loop: for each stage it skips a completed one, reuses one from
//! the artifact cache (waiting under the cache's claim while another run builds it), or runs it — [`train`](train::train) (the episode loop),
//! [`collect`](collect::collect) or [`fit`](fit::fit) — and writes its `status.json`.
//!
//! Each `Train` stage writes `episodes.csv` (one row per episode, flushed as it happens; see
//! [`episodes`]), `eval.csv` (greedy evaluations), `checkpoint/` (the agent's full state and the
//! runner's counters; see [`checkpoint`]) and `status.json` (why it stopped). An unfinished stage
//! continues from its checkpoint, with every table cut back to the checkpoint's row counts.
//!
//! An agent whose episodes are independent (World Models' population) may have them played on
//! worker threads with an env each; the stage loop still commits them one at a time, in episode
//! order (see `pool.rs`, and `workers.rs` for training episodes). A `Collect` stage with
//! `workers` above 1 records its episodes the same way.

mod artifacts;
mod budget;
pub mod checkpoint;
mod collect;
pub mod episodes;
mod evaluate;
mod fit;
mod pipeline;
mod pool;
pub mod tensorboard;
mod train;
mod workers;

pub use artifacts::RunArtifacts;
pub use episodes::{episode_columns, LEADING_COLUMNS, TRAILING_COLUMNS};
pub use evaluate::EVAL_COLUMNS;
pub use pipeline::Pipeline;

use crate::cache::{Cache, Lookup};
use crate::scenario::{Scenario, Stage};
use anyhow::{Context, Result};
use rlrt_core::{BuildContext, Progress};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// What the runner reports while it works (the CLI draws progress bars from it).
pub trait Events: Sync {
    /// A stage starts; `total` is its budget in its own unit, if known.
    fn stage_started(&self, _stage: &str, _kind: &str, _total: Option<u64>, _unit: &str) {}
    /// Progress within the stage.
    fn progress(&self, _stage: &str, _done: u64, _message: &str) {}
    /// A stage ended.
    fn stage_finished(&self, _stage: &str, _summary: &str) {}
}

/// Events that go nowhere.
pub struct Silent;
impl Events for Silent {}

/// Runner options.
pub struct RunOptions<'a> {
    /// Set to stop after the current episode, with a checkpoint.
    pub stop: &'a AtomicBool,
    /// Progress reporting.
    pub events: &'a dyn Events,
    /// The artifact cache (with `--fresh`, one that only stores).
    pub cache: Option<&'a Cache>,
    /// Resume from a checkpoint whose `runner.json` carries no checksum (the older, unsealed
    /// form) instead of refusing it (`rlrt run --resume --accept-unverified`).
    pub accept_unverified: bool,
}

/// Why a stage stopped (`status.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StageStatus {
    /// Stage name.
    pub stage: String,
    /// `true` when the stage reached its budget (or finished its work).
    pub completed: bool,
    /// Why it stopped, in words.
    pub stopped: String,
    /// Training episodes done.
    pub episodes: u64,
    /// Env steps done.
    pub env_steps: u64,
    /// Wall time spent in the stage, seconds.
    pub wall_time_s: f64,
}

/// Runs every stage of one repetition of `scenario` (seeded `seed`) into `dir`.
pub fn run_repetition(
    scenario: &Scenario,
    seed: u64,
    dir: &Path,
    opts: &RunOptions<'_>,
) -> Result<Vec<StageStatus>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let artifacts = RunArtifacts::new(scenario, dir, seed);
    let mut statuses = Vec::new();
    for (index, stage) in scenario.stages.iter().enumerate() {
        let stage_dir = dir.join(stage.name());
        rlrt_core::files::refuse_symlink(&stage_dir)?;
        if let Some(done) = read_status(&stage_dir)?.filter(|s| s.completed) {
            tracing::info!(stage = stage.name(), "already completed, skipped");
            statuses.push(done);
            continue;
        }
        let key = match opts.cache {
            Some(cache) => Some(cache.key(scenario, seed, index)?),
            None => None,
        };
        // A stage that others may build too is built under a claim, held until it is stored.
        let _claim = match (opts.cache, &key) {
            (Some(cache), Some(key)) => match cache.lookup(key, stage.name(), &stage_dir)? {
                Lookup::Reused => {
                    statuses.push(reused_status(cache, key, stage.name(), &stage_dir, opts)?);
                    continue;
                }
                Lookup::Build(claim) => claim,
            },
            _ => None,
        };
        std::fs::create_dir_all(&stage_dir)
            .with_context(|| format!("creating {}", stage_dir.display()))?;
        let progress = StageProgress {
            events: opts.events,
            stage: stage.name(),
        };
        let ctx = BuildContext {
            seed: scenario.stage_seed(seed, index),
            stage_dir: &stage_dir,
            artifacts: &artifacts,
            progress: &progress,
        };
        let status = match stage {
            Stage::Train(t) => train::train(scenario, t, &ctx, opts)?,
            Stage::Collect(c) => collect::collect(scenario, c, &ctx, opts)?,
            Stage::Fit(f) => fit::fit(f, &ctx, opts)?,
        };
        crate::rundir::write_atomic(
            &stage_dir.join("status.json"),
            &serde_json::to_vec_pretty(&status)?,
        )?;
        opts.events.stage_finished(stage.name(), &status.stopped);
        if let (Some(cache), Some(key), true) = (opts.cache, &key, status.completed) {
            if let Err(e) = cache.store(key, &stage_dir) {
                tracing::warn!(
                    "could not store stage `{}` in the cache: {e:#}",
                    stage.name()
                );
            }
        }
        let completed = status.completed;
        statuses.push(status);
        if !completed {
            break;
        }
    }
    Ok(statuses)
}

/// The status of a stage restored from the cache entry `key`, announced as reused.
fn reused_status(
    cache: &Cache,
    key: &str,
    stage: &str,
    stage_dir: &Path,
    opts: &RunOptions<'_>,
) -> Result<StageStatus> {
    let status = read_status(stage_dir)?.context("cache entry without status")?;
    let msg = format!(
        "reused from the cache ({})",
        cache.root().join(key).display()
    );
    tracing::info!("stage `{stage}`: {msg}");
    opts.events.stage_finished(stage, &msg);
    Ok(StageStatus {
        stopped: format!("{} — {msg}", status.stopped),
        ..status
    })
}

/// A stage's `status.json`, if it has one.
fn read_status(stage_dir: &Path) -> Result<Option<StageStatus>> {
    let p = stage_dir.join("status.json");
    if !p.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
    Ok(Some(
        serde_json::from_str(&text).with_context(|| format!("{} is damaged", p.display()))?,
    ))
}

/// A stage's progress, forwarded to [`Events`].
struct StageProgress<'a> {
    events: &'a dyn Events,
    stage: &'a str,
}

impl Progress for StageProgress<'_> {
    fn set_position(&self, pos: u64) {
        self.events.progress(self.stage, pos, "");
    }
    fn set_message(&self, msg: &str) {
        self.events.progress(self.stage, u64::MAX, msg);
    }
}
