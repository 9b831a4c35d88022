//! `rlrt report`: figures and summary tables from run directories.
//!
//! [`data`] reads run directories (`episodes.csv`, `eval.csv` per Train stage and repetition),
//! [`stats`] holds the statistics (means, t and bootstrap intervals, smoothing, time grids),
//! [`curves`] turns repetitions into mean curves with bands, [`summary`] computes and renders
//! the tables, and [`plot`] draws the figures. [`generate`] does it all.

pub mod curves;
pub mod data;
pub mod plot;
pub mod stats;
pub mod summary;

use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// Figure of mean training return vs episodes.
pub const FIG_EPISODES: &str = "return_vs_episodes.png";
/// Figure of mean training return vs wall time.
pub const FIG_WALL_TIME: &str = "return_vs_wall_time.png";
/// Figure of mean greedy-evaluation return vs episodes (only when evaluations exist).
pub const FIG_EVAL: &str = "eval_return_vs_episodes.png";

/// What to report and how.
#[derive(Debug, Clone)]
pub struct Options {
    /// Run directories to read (curves are keyed by stage name and pooled across them).
    pub inputs: Vec<PathBuf>,
    /// Output directory (created if missing).
    pub out: PathBuf,
    /// Moving-average window of the training curves, episodes (≥ 1).
    pub smooth: usize,
    /// Bootstrap resamples per interval.
    pub bootstrap: usize,
    /// Seed of the bootstrap.
    pub seed: u64,
}

/// Reads `opts.inputs`, writes the figures, `summary.md` and `summary.json` into `opts.out`,
/// and returns the summary.
pub fn generate(opts: &Options) -> Result<summary::Summary> {
    anyhow::ensure!(!opts.inputs.is_empty(), "no run directories given");
    anyhow::ensure!(
        opts.smooth >= 1,
        "the smoothing window must be at least 1 episode"
    );
    let mut runs = Vec::new();
    for dir in &opts.inputs {
        runs.extend(data::read_run_dir(dir)?);
    }
    let mut warnings = Vec::new();
    let groups = data::group_by_stage(runs, &mut warnings);
    anyhow::ensure!(
        !groups.is_empty(),
        "no episodes to report: every episodes.csv under {} is empty (has the run started?)",
        opts.inputs
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    for (name, reps) in &groups {
        let lens: Vec<usize> = reps.iter().map(|r| r.episodes.len()).collect();
        let (lo, hi) = (
            lens.iter().min().copied().unwrap_or(0),
            lens.iter().max().copied().unwrap_or(0),
        );
        if lo != hi {
            warnings.push(format!(
                "agent `{name}`: repetitions ran {lo} to {hi} episodes; the episode curve stops at {lo}"
            ));
        }
    }

    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("creating {}", opts.out.display()))?;
    let curves: Vec<curves::AgentCurves> = groups
        .iter()
        .map(|(name, reps)| curves::agent_curves(name, reps, opts.smooth))
        .collect();
    let mut figures = Vec::new();
    let series = |pick: fn(&curves::AgentCurves) -> &curves::Band| -> Vec<plot::Series<'_>> {
        curves
            .iter()
            .filter(|c| !pick(c).is_empty())
            .map(|c| plot::Series {
                label: c.name.clone(),
                band: pick(c),
            })
            .collect()
    };
    let smoothing = if opts.smooth > 1 {
        format!(", smoothed over {} episodes", opts.smooth)
    } else {
        String::new()
    };
    plot::line_chart(
        &opts.out.join(FIG_EPISODES),
        &format!("Training return vs episodes (mean, 95 % t-band{smoothing})"),
        "episode",
        "return",
        &series(|c| &c.by_episode),
    )?;
    figures.push(FIG_EPISODES.to_string());
    plot::line_chart(
        &opts.out.join(FIG_WALL_TIME),
        &format!("Training return vs wall time (mean, 95 % t-band{smoothing})"),
        "wall time (s)",
        "return",
        &series(|c| &c.by_wall_time),
    )?;
    figures.push(FIG_WALL_TIME.to_string());
    let evals = series(|c| &c.eval_by_episode);
    // A curve needs two evaluations; with only a final one per run, the summary has the numbers.
    if evals.iter().any(|s| s.band.x.len() >= 2) {
        plot::line_chart(
            &opts.out.join(FIG_EVAL),
            "Greedy evaluation return vs training episodes (mean, 95 % t-band)",
            "training episode",
            "mean evaluation return",
            &evals,
        )?;
        figures.push(FIG_EVAL.to_string());
    }

    let agents = groups
        .iter()
        .map(|(name, reps)| summary::summarise(name, reps, opts.bootstrap, opts.seed))
        .collect();
    let s = summary::Summary {
        inputs: opts
            .inputs
            .iter()
            .map(|p| p.display().to_string())
            .collect(),
        smooth: opts.smooth,
        bootstrap_resamples: opts.bootstrap,
        seed: opts.seed,
        confidence: stats::CONFIDENCE,
        band_method: "Student-t interval over repetitions at each point".into(),
        interval_method: "percentile bootstrap of the mean over repetitions".into(),
        figures,
        warnings,
        agents,
    };
    write(
        &opts.out.join("summary.json"),
        &serde_json::to_vec_pretty(&s)?,
    )?;
    write(
        &opts.out.join("summary.md"),
        summary::markdown(&s).as_bytes(),
    )?;
    Ok(s)
}

fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}
