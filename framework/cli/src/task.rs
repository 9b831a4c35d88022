//! Running one task (a repetition of a sweep point) into its folder: the folder's writer lock,
//! the stages, and `task.json`, the record `rlrt status` reads.
//!
//! A task takes `.writer.lock` in its folder before it writes anything; a second writer — a
//! second `rlrt run --resume` of a live run, or a requeued array task while the first still
//! runs — is refused with the holder's pid and host.

use crate::plan::Task;
use anyhow::{Context, Result};
use rlrt_host::lock::Lock;
use rlrt_host::runner::{self, RunOptions, StageStatus};
use rlrt_host::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A task folder's writer lock.
pub const WRITER_LOCK: &str = ".writer.lock";
/// How long a writer tries again before it is refused (an `rlrt status` probing the lock holds
/// it for an instant).
pub const PATIENCE: std::time::Duration = std::time::Duration::from_secs(1);
/// A task folder's record.
pub const RECORD_FILE: &str = "task.json";

/// `task.json`: what a task's last process did.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct TaskRecord {
    /// The array task id.
    pub task: usize,
    /// `rep-3` or `omega=0.025/rep-3`.
    pub label: String,
    /// The scenario's name.
    pub scenario: String,
    /// `running`, `done`, `interrupted` (stopped by a signal, with a checkpoint) or `failed`.
    pub state: String,
    /// The process that ran it.
    pub pid: u32,
    /// Its host.
    pub host: String,
    /// When it started (RFC 3339, UTC).
    pub started: String,
    /// When it ended.
    #[serde(default)]
    pub finished: Option<String>,
    /// `<array job id>_<task id>` when Slurm ran it.
    #[serde(default)]
    pub slurm_job: Option<String>,
    /// The error, when it failed.
    #[serde(default)]
    pub error: Option<String>,
    /// The process's peak resident memory (`VmHWM`), MiB.
    #[serde(default)]
    pub peak_rss_mib: Option<u64>,
    /// True when the process ran this task alone (an array task), so its peak memory is the
    /// task's own.
    #[serde(default)]
    pub alone: bool,
}

impl TaskRecord {
    /// The record in task folder `dir`, if it has a readable one.
    pub fn read(dir: &Path) -> Option<TaskRecord> {
        serde_json::from_slice(&std::fs::read(dir.join(RECORD_FILE)).ok()?).ok()
    }

    fn write(&self, dir: &Path) -> Result<()> {
        rlrt_host::rundir::write_atomic(&dir.join(RECORD_FILE), &serde_json::to_vec_pretty(self)?)
    }
}

/// This process's peak resident memory in MiB (Linux `/proc/self/status`).
fn peak_rss_mib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kib: u64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))?
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some(kib.div_ceil(1024))
}

fn now() -> String {
    humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string()
}

/// The Slurm array task running this process, as `<array job id>_<task id>`.
pub fn slurm_job() -> Option<String> {
    let job = std::env::var("SLURM_ARRAY_JOB_ID").ok()?;
    let task = std::env::var("SLURM_ARRAY_TASK_ID").ok()?;
    Some(format!("{job}_{task}"))
}

/// Runs `task` of `scenario` under its folder's writer lock, recording it in `task.json`.
/// `alone` says this process runs nothing else.
pub fn run(
    task: &Task,
    scenario: &Scenario,
    name: &str,
    opts: &RunOptions<'_>,
    alone: bool,
) -> Result<Vec<StageStatus>> {
    std::fs::create_dir_all(&task.dir)
        .with_context(|| format!("creating {}", task.dir.display()))?;
    let _lock = match Lock::try_acquire_within(&task.dir.join(WRITER_LOCK), PATIENCE)? {
        Ok(lock) => lock,
        Err(holder) => anyhow::bail!(
            "{} ({}) is being written by {}: a second writer is refused. Wait for it to finish (`rlrt status`), or stop that process first",
            task.dir.display(),
            task.label,
            holder.map_or("another process".into(), |h| h.to_string())
        ),
    };
    let mut record = TaskRecord {
        task: task.id,
        label: task.label.clone(),
        scenario: name.to_string(),
        state: "running".into(),
        pid: std::process::id(),
        host: gethostname::gethostname().to_string_lossy().into_owned(),
        started: now(),
        slurm_job: slurm_job(),
        alone,
        ..Default::default()
    };
    record.write(&task.dir)?;
    let result = runner::run_repetition(scenario, task.seed, &task.dir, opts);
    record.finished = Some(now());
    record.peak_rss_mib = peak_rss_mib();
    match &result {
        Ok(statuses) if statuses.iter().all(|s| s.completed) => record.state = "done".into(),
        Ok(_) => record.state = "interrupted".into(),
        Err(e) => {
            record.state = "failed".into();
            record.error = Some(format!("{e:#}"));
        }
    }
    record.write(&task.dir)?;
    result
}
