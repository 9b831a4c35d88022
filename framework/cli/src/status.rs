//! `rlrt status RUN_DIR`: each task's state, stage and progress, with the Slurm job and the last
//! lines of its log when it failed.
//!
//! A task is `done` when every stage completed; `running` while a process holds its writer lock
//! (or Slurm says it runs); `pending` while Slurm holds it in the queue or nothing has started
//! it; `interrupted` when a signal (Ctrl-C, preemption, `scancel`) stopped it after a checkpoint;
//! `failed` when its process ended with an error or died without recording why.

use crate::opened_run::{open_run, OpenRun};
use crate::plan::Task;
use crate::slurm;
use crate::task::{TaskRecord, WRITER_LOCK};
use anyhow::Result;
use clap::Args;
use rlrt_host::lock::Lock;
use rlrt_host::scenario::{Budget, Scenario, Stage};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `rlrt status`.
#[derive(Args)]
pub struct StatusArgs {
    /// The run directory.
    run_dir: PathBuf,
    /// Lines of a failed task's log to show.
    #[arg(long, default_value_t = 5)]
    log_lines: usize,
}

/// Where a task stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// Nothing has started it (and Slurm does not hold it).
    NotStarted,
    /// Waiting in Slurm's queue.
    Queued,
    /// A process works on it.
    Running,
    /// Every stage completed.
    Done,
    /// Stopped by a signal with a checkpoint; it continues on resume.
    Interrupted,
    /// Ended with an error, or died without recording why.
    Failed,
}

impl State {
    /// The word `rlrt status` prints.
    pub fn word(self) -> &'static str {
        match self {
            State::NotStarted | State::Queued => "pending",
            State::Running => "running",
            State::Done => "done",
            State::Interrupted => "interrupted",
            State::Failed => "failed",
        }
    }

    /// True when resuming should start it again (nothing runs it or will).
    pub fn resumable(self) -> bool {
        matches!(self, State::NotStarted | State::Interrupted | State::Failed)
    }
}

/// One task as `rlrt status` shows it.
#[derive(Debug, Clone)]
pub struct View {
    /// The task.
    pub task: Task,
    /// Its state.
    pub state: State,
    /// The stage it is at (the last one when done).
    pub stage: String,
    /// Progress within that stage, in words.
    pub progress: String,
    /// The Slurm array task that last ran it, `<job>_<task>`.
    pub job: Option<String>,
    /// More about the state: who runs it, Slurm's word, the error.
    pub detail: String,
}

/// `episode` and `env_steps` and `wall_time_s` of the last row of an `episodes.csv`.
fn last_row(path: &Path) -> Option<(u64, u64, f64)> {
    let bytes = std::fs::read(path).ok()?;
    let cells = rlrt_core::metrics::last_record(&bytes).ok()??;
    Some((
        cells.first()?.parse().ok()?,
        cells.get(1)?.parse().ok()?,
        cells.get(2)?.parse().ok()?,
    ))
}

fn completed(dir: &Path) -> bool {
    std::fs::read(dir.join("status.json"))
        .ok()
        .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
        .is_some_and(|v| v["completed"] == true)
}

/// True when `path` exists but does not hold a JSON document (damaged, cut short).
fn damaged(path: &Path) -> bool {
    match std::fs::read(path) {
        Ok(b) => serde_json::from_slice::<serde_json::Value>(&b).is_err(),
        Err(e) => e.kind() != std::io::ErrorKind::NotFound,
    }
}

/// The stage a task is at and its progress.
fn progress(scenario: &Scenario, dir: &Path) -> (bool, String, String) {
    let n = scenario.stages.len();
    for (i, stage) in scenario.stages.iter().enumerate() {
        let sdir = dir.join(stage.name());
        if completed(&sdir) {
            continue;
        }
        let what = match stage {
            Stage::Train(t) if sdir.join("episodes.csv").exists() => {
                let (ep, steps, wall) = last_row(&sdir.join("episodes.csv")).unwrap_or_default();
                match &t.budget {
                    Budget::Episodes(b) => format!("{ep}/{b} episodes"),
                    Budget::Steps(b) => format!("{steps}/{b} env steps"),
                    Budget::WallTime(b) => format!("{wall:.0}/{b:.0} s, {ep} episodes"),
                    Budget::WallTimeOf(o) => format!("{wall:.0} s of `{o}`'s time, {ep} episodes"),
                }
            }
            _ if sdir.exists() => "started".into(),
            _ => "not started".into(),
        };
        return (
            false,
            stage.name().to_string(),
            format!("stage {}/{n}: {what}", i + 1),
        );
    }
    let last = scenario.stages.last().map_or("-", |s| s.name());
    (true, last.to_string(), format!("{n}/{n} stages"))
}

/// Every task of an opened run with its state; `queue` is Slurm's view when it has one.
pub fn views(run: &OpenRun, queue: Option<&HashMap<String, String>>) -> Result<Vec<View>> {
    let subs = slurm::submissions(&run.plan.dir)?;
    let mut out = Vec::new();
    for task in run.plan.tasks() {
        let scenario = &run.points[task.point].scenario;
        let (done, stage, progress) = progress(scenario, &task.dir);
        let record = TaskRecord::read(&task.dir);
        let job = slurm::latest_job(&subs, task.id)
            .or_else(|| record.as_ref().and_then(|r| r.slurm_job.clone()));
        let slurm_state = job
            .as_ref()
            .and_then(|j| queue.and_then(|q| q.get(j)).cloned());
        let holder = Lock::holder(&task.dir.join(WRITER_LOCK))?;
        let record_file = task.dir.join(crate::task::RECORD_FILE);
        let stage_status = task.dir.join(&stage).join("status.json");
        let started = task.dir.join(&stage).exists()
            || scenario.stages.first().is_some_and(|s| s.name() != stage);
        let (state, detail) = if done {
            (State::Done, String::new())
        } else if let Some(h) = holder {
            (State::Running, h.to_string())
        } else if let Some(s) = slurm_state.as_deref().filter(|s| slurm::is_live(s)) {
            match s {
                "PENDING" | "REQUEUED" | "CONFIGURING" => (State::Queued, format!("Slurm: {s}")),
                _ => (State::Running, format!("Slurm: {s}")),
            }
        } else {
            let slurm_word = slurm_state
                .map(|s| format!("Slurm: {s}; "))
                .unwrap_or_default();
            match record.as_ref().map(|r| r.state.as_str()) {
                _ if damaged(&stage_status) => (
                    State::Failed,
                    format!(
                        "{slurm_word}{} is damaged (not the record a finished stage writes); resume to run stage `{stage}` again from its checkpoint",
                        stage_status.display()
                    ),
                ),
                None if damaged(&record_file) => (
                    State::Failed,
                    format!(
                        "{slurm_word}{} is damaged, so how its last process ended is unknown; it got to {progress}: resume to continue",
                        record_file.display()
                    ),
                ),
                None if started => (
                    State::Failed,
                    format!(
                        "{slurm_word}it got to {progress} but {} is missing, so how its last process ended is unknown (killed?): resume to continue",
                        record_file.display()
                    ),
                ),
                None if job.is_some() && queue.is_some() => (
                    State::Failed,
                    format!("{slurm_word}the array task ended without starting rlrt"),
                ),
                None => (State::NotStarted, "not started".into()),
                Some("done") => (
                    State::Failed,
                    format!(
                        "{slurm_word}{} says done, but {} is missing: resume to run stage `{stage}` again",
                        record_file.display(),
                        stage_status.display()
                    ),
                ),
                Some("interrupted") => (
                    State::Interrupted,
                    format!("{slurm_word}stopped with a checkpoint; resume to continue"),
                ),
                Some("failed") => (
                    State::Failed,
                    format!(
                        "{slurm_word}{}",
                        record
                            .as_ref()
                            .and_then(|r| r.error.clone())
                            .unwrap_or_default()
                    ),
                ),
                Some(other) => (
                    State::Failed,
                    format!(
                        "{slurm_word}its process ({}) ended while `{other}` without recording why (killed?)",
                        record.as_ref().map_or(String::new(), |r| format!("pid {} on {}", r.pid, r.host))
                    ),
                ),
            }
        };
        out.push(View {
            task,
            state,
            stage,
            progress,
            job,
            detail,
        });
    }
    Ok(out)
}

/// The last `n` lines of a file.
fn tail(path: &Path, n: usize) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..]
        .iter()
        .map(|l| l.to_string())
        .collect()
}

/// `rlrt status`.
pub fn status(args: StatusArgs) -> Result<ExitCode> {
    let run = open_run(&args.run_dir)?;
    let subs = slurm::submissions(&run.plan.dir)?;
    let queue = if subs.is_empty() {
        None
    } else {
        match slurm::queue() {
            Ok(q) => Some(q),
            Err(e) => {
                eprintln!("warning: {e:#}; showing what the run directory records");
                None
            }
        }
    };
    let views = views(&run, queue.as_ref())?;
    let mut counts: Vec<(&str, usize)> = Vec::new();
    for v in &views {
        match counts.iter_mut().find(|(w, _)| *w == v.state.word()) {
            Some((_, c)) => *c += 1,
            None => counts.push((v.state.word(), 1)),
        }
    }
    println!(
        "{}: {} task(s): {}{}",
        args.run_dir.display(),
        views.len(),
        counts
            .iter()
            .map(|(w, c)| format!("{c} {w}"))
            .collect::<Vec<_>>()
            .join(", "),
        match subs.last() {
            Some(s) => format!(
                " (Slurm job {}{})",
                s.job_id,
                if subs.len() > 1 {
                    format!(", {} submissions", subs.len())
                } else {
                    String::new()
                }
            ),
            None => String::new(),
        }
    );
    let w =
        |f: &dyn Fn(&View) -> usize, min: usize| views.iter().map(f).max().unwrap_or(0).max(min);
    let width = w(&|v| v.task.label.len(), 5);
    let swidth = w(&|v| v.stage.len(), 5);
    let pwidth = w(&|v| v.progress.len(), 8);
    let jwidth = w(&|v| v.job.as_ref().map_or(1, |j| j.len()), 9);
    println!(
        "{:>4}  {:width$}  {:11}  {:swidth$}  {:pwidth$}  {:jwidth$}  detail",
        "task", "label", "state", "stage", "progress", "slurm job"
    );
    for v in &views {
        println!(
            "{:>4}  {:width$}  {:11}  {:swidth$}  {:pwidth$}  {:jwidth$}  {}",
            v.task.id,
            v.task.label,
            v.state.word(),
            v.stage,
            v.progress,
            v.job.as_deref().unwrap_or("-"),
            v.detail
        );
    }
    for v in views.iter().filter(|v| v.state == State::Failed) {
        if let Some(job) = &v.job {
            let log = slurm::log_path(&run.plan.dir, job);
            println!(
                "\ntask {} ({}) failed; the last lines of {}:",
                v.task.id,
                v.task.label,
                log.display()
            );
            for l in tail(&log, args.log_lines) {
                println!("  | {l}");
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
