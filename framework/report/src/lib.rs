//! `rlrt report`: figures and summary tables from run directories.
//!
//! [`data`] reads run directories (`episodes.csv`, `eval.csv`, `shaping.csv` per Train stage
//! and repetition, with the seed and configuration from `run.ron`, parsed by [`config`]),
//! [`agents`] labels and pools them into agents, [`stats`] holds the statistics (means, t and
//! bootstrap intervals, smoothing, time grids) and [`permutation`] the permutation tests,
//! [`curves`] turns repetitions into mean curves with bands, [`summary`] computes and renders
//! the tables with [`throughput`], [`shaping`] and [`compare`] (agent against agent), and
//! [`plot`] draws the figures; [`strip`] draws the shaping strip of a greedy episode that the CLI
//! replays. [`generate`] does it all but the strip.

pub mod agents;
pub mod compare;
pub mod config;
pub mod curves;
pub mod data;
pub mod permutation;
pub mod plot;
pub mod shaping;
pub mod stats;
pub mod strip;
pub mod summary;
pub mod throughput;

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
    /// Run directories to read (curves are keyed by `<scenario>/<stage>` labels and pooled
    /// across them; see [`agents`]).
    pub inputs: Vec<PathBuf>,
    /// Output directory (created if missing).
    pub out: PathBuf,
    /// Moving-average window of the training curves, episodes (≥ 1).
    pub smooth: usize,
    /// Bootstrap resamples per interval (and the most rearrangements a permutation test
    /// enumerates exactly).
    pub bootstrap: usize,
    /// Seed of the bootstrap and of Monte Carlo permutation tests.
    pub seed: u64,
    /// Episodes the early return averages; `None`: 10 % of the fewest episodes of any
    /// repetition of any agent (at least one).
    pub early: Option<usize>,
    /// The band on the figures.
    pub band: curves::BandKind,
    /// Scenario names replacing a run directory's in labels, and whether different
    /// configurations may be pooled.
    pub labelling: agents::Labelling,
}

/// Reads `opts.inputs`, writes the figures, `summary.md` and `summary.json` into `opts.out`,
/// and returns the summary.
pub fn generate(opts: &Options) -> Result<summary::Summary> {
    anyhow::ensure!(!opts.inputs.is_empty(), "no run directories given");
    anyhow::ensure!(
        opts.smooth >= 1,
        "the smoothing window must be at least 1 episode"
    );
    anyhow::ensure!(
        opts.early != Some(0),
        "the early window must be at least 1 episode"
    );
    let mut warnings = Vec::new();
    let mut runs = Vec::new();
    for dir in &opts.inputs {
        runs.extend(data::read_run_dir(dir, &mut warnings)?);
    }
    let left_out = warnings.len();
    let mut groups = agents::group(runs, &opts.labelling, &mut warnings)?;
    let only = &opts.labelling.only;
    if !only.is_empty() {
        for want in only {
            anyhow::ensure!(
                groups.iter().any(|a| a.label == *want),
                "--agent {want}: no such agent; the inputs have {}",
                groups
                    .iter()
                    .map(|a| a.label.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        groups.retain(|a| only.contains(&a.label));
    }
    if groups.is_empty() {
        let inputs = opts
            .inputs
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ");
        if left_out > 0 {
            anyhow::bail!(
                "no episodes to report: every episodes.csv under {inputs} is empty or has only rows with a non-finite value (NaN or inf), which are left out:\n  {}",
                warnings[..left_out].join("\n  ")
            );
        }
        anyhow::bail!(
            "no episodes to report: every episodes.csv under {inputs} is empty (has the run started?)"
        );
    }
    for agent in &groups {
        let lens: Vec<usize> = agent.reps.iter().map(|r| r.episodes.len()).collect();
        let (lo, hi) = (
            lens.iter().min().copied().unwrap_or(0),
            lens.iter().max().copied().unwrap_or(0),
        );
        if lo != hi {
            warnings.push(format!(
                "agent `{}`: repetitions ran {lo} to {hi} episodes; the episode curve stops at {lo}",
                agent.label
            ));
        }
    }
    let fewest = groups
        .iter()
        .flat_map(|a| a.reps.iter().map(|r| r.episodes.len()))
        .min()
        .unwrap_or(1);
    let early = opts.early.unwrap_or_else(|| summary::final_window(fewest));
    if early > fewest {
        warnings.push(format!(
            "--early {early}: a repetition ran only {fewest} episodes; its early return is over all of them"
        ));
    }

    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("creating {}", opts.out.display()))?;
    let curves: Vec<curves::AgentCurves> = groups
        .iter()
        .map(|a| curves::agent_curves(a, opts.smooth, opts.band))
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
    let by_episode = series(|c| &c.by_episode);
    plot::line_chart(
        &opts.out.join(FIG_EPISODES),
        "Training return vs episodes",
        &plot::subtitle(&by_episode, Some(opts.smooth)),
        "episode",
        "return",
        &by_episode,
    )?;
    figures.push(FIG_EPISODES.to_string());
    let by_wall_time = series(|c| &c.by_wall_time);
    plot::line_chart(
        &opts.out.join(FIG_WALL_TIME),
        "Training return vs wall time",
        &plot::subtitle(&by_wall_time, Some(opts.smooth)),
        "wall time (s)",
        "return",
        &by_wall_time,
    )?;
    figures.push(FIG_WALL_TIME.to_string());
    let evals = series(|c| &c.eval_by_episode);
    // A curve needs two evaluations; with only a final one per run, the summary has the numbers.
    if evals.iter().any(|s| s.band.x.len() >= 2) {
        plot::line_chart(
            &opts.out.join(FIG_EVAL),
            "Greedy evaluation return vs training episodes",
            &plot::subtitle(&evals, None),
            "training episode",
            "mean evaluation return",
            &evals,
        )?;
        figures.push(FIG_EVAL.to_string());
    }

    let agents: Vec<summary::AgentSummary> = groups
        .iter()
        .map(|a| summary::summarise(a, early, opts.bootstrap, opts.seed))
        .collect();
    for (agent, s) in groups.iter().zip(&agents) {
        let Some(sh) = &s.shaping else { continue };
        let band = shaping::ratio_curve(agent, opts.band);
        let one = [plot::Series {
            label: agent.label.clone(),
            band: &band,
        }];
        plot::line_chart(
            &opts.out.join(&sh.figure),
            &format!("Shaping Σ F / |return| per episode: {}", agent.label),
            &plot::subtitle(&one, None),
            "episode",
            "Σ F / |return|",
            &one,
        )?;
        figures.push(sh.figure.clone());
    }
    let mut comparisons = Vec::new();
    for (i, a) in agents.iter().enumerate() {
        for b in &agents[i + 1..] {
            comparisons.push(compare::compare(a, b, opts.bootstrap, opts.seed));
        }
    }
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
        band: opts.band.name().into(),
        band_method: opts.band.method().into(),
        interval_method: "percentile bootstrap of the mean over repetitions".into(),
        early_episodes: early,
        comparison_method: summary::comparison_method(opts.bootstrap),
        figures,
        warnings,
        agents,
        comparisons,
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
