//! `rlrt report`: figures and summary tables from run directories.
//!
//! [`generate`] reads top to bottom as the report is made. [`data`] reads run directories
//! (`episodes.csv`, `eval.csv`, `shaping.csv` per Train stage and repetition, with the seed and
//! configuration from `run.ron`, parsed by [`config`]) and [`agents`] labels and pools them into
//! agents. [`window`] picks the episodes of the window return (by default those starting in the
//! decisions after each stage's warm-up). [`curves`] turns repetitions into mean curves with
//! bands, which [`figures`] draws with [`plot`]. [`agent_summary`] computes each agent's numbers
//! ([`estimate`]s over repetitions, with [`learning`] checking whether it learned,
//! [`throughput`] and [`shaping`]); [`compare`] sets agent against agent with [`permutation`]
//! tests and the verdicts of [`verdict`] (Holm's correction, TOST and the words), [`streams`]
//! saying whether a comparison's pairs share random streams. [`summary`] gathers it all into
//! `summary.json` and [`markdown`] renders `summary.md`; [`stats`] holds the statistics (means,
//! t and bootstrap intervals, smoothing, time grids). [`strip`] draws the shaping strip of a
//! greedy episode that the CLI replays: [`generate`] does everything but the strip.

pub mod agent_summary;
pub mod agents;
pub mod compare;
pub mod config;
pub mod curves;
pub mod data;
pub mod estimate;
pub mod figures;
pub mod learning;
pub mod markdown;
pub mod permutation;
pub mod plot;
pub mod shaping;
pub mod stats;
pub mod streams;
pub mod strip;
pub mod summary;
#[cfg(test)]
mod testing;
pub mod throughput;
pub mod verdict;
pub mod window;

use agent_summary::AgentSummary;
use agents::Agent;
use anyhow::{Context, Result};
use compare::Comparison;
pub use figures::{FIG_DECISIONS, FIG_EPISODES, FIG_EVAL, FIG_WALL_TIME};
use std::path::{Path, PathBuf};
use summary::Summary;
use window::WindowSpec;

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
    /// enumerates exactly; sign flips up to [`permutation::EXACT_SIGN_FLIPS`] at least).
    pub bootstrap: usize,
    /// Seed of the bootstrap and of Monte Carlo permutation tests.
    pub seed: u64,
    /// The episodes the early (window) return averages.
    pub window: window::WindowSpec,
    /// Δ of the equivalence tests, in return points (`--sesoi`); `None`: no equivalence test.
    pub sesoi: Option<f64>,
    /// Compare every other agent against this one (as B) instead of every pair.
    pub baseline: Option<String>,
    /// The band on the figures.
    pub band: curves::BandKind,
    /// Scenario names replacing a run directory's in labels, and whether different
    /// configurations may be pooled.
    pub labelling: agents::Labelling,
}

/// Reads `opts.inputs`, writes the figures, `summary.md` and `summary.json` into `opts.out`,
/// and returns the summary.
pub fn generate(opts: &Options) -> Result<Summary> {
    check_options(opts)?;
    let mut warnings = Vec::new();
    let agents = read_agents(opts, &mut warnings)?;
    warn_about_lengths(&agents, opts.window, &mut warnings);
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("creating {}", opts.out.display()))?;
    let mut figures = figures::draw_curves(&agents, opts.smooth, opts.band, &opts.out)?;
    let summaries: Vec<AgentSummary> = agents
        .iter()
        .map(|a| agent_summary::summarise(a, opts.window, opts.bootstrap, opts.seed))
        .collect();
    figures.extend(figures::draw_shaping(
        &agents, &summaries, opts.band, &opts.out,
    )?);
    let comparisons = compare_agents(&agents, &summaries, opts);
    let s = summary(opts, figures, warnings, summaries, comparisons);
    write(
        &opts.out.join("summary.json"),
        &serde_json::to_vec_pretty(&s)?,
    )?;
    write(
        &opts.out.join("summary.md"),
        markdown::markdown(&s).as_bytes(),
    )?;
    Ok(s)
}

/// Refuses options that cannot make a report: no inputs, an empty smoothing window or early
/// window, a Δ that is not a positive number.
fn check_options(opts: &Options) -> Result<()> {
    anyhow::ensure!(!opts.inputs.is_empty(), "no run directories given");
    anyhow::ensure!(
        opts.smooth >= 1,
        "the smoothing window must be at least 1 episode"
    );
    match opts.window {
        WindowSpec::Episodes { first } => {
            anyhow::ensure!(first >= 1, "--early: the window must be at least 1 episode")
        }
        WindowSpec::AfterWarmup { decisions } => anyhow::ensure!(
            decisions >= 1,
            "--window-decisions: the window must be at least 1 decision"
        ),
        WindowSpec::Decisions { from, to } => anyhow::ensure!(
            from < to,
            "--early-decisions {from}..{to}: the window is empty; give A..B with A < B (decisions, e.g. 1000..5000)"
        ),
    }
    if let Some(d) = opts.sesoi {
        anyhow::ensure!(
            d.is_finite() && d > 0.0,
            "--sesoi {d}: the smallest effect of interest must be a positive number of return points"
        );
    }
    Ok(())
}

/// The agents of the report: every Train stage of `opts.inputs` grouped into agents, only
/// those of `--agent` when given. Errors when an `--agent` or the `--baseline` is not among
/// them, or when no agent has an episode; rows and stages left out go to `warnings`.
fn read_agents(opts: &Options, warnings: &mut Vec<String>) -> Result<Vec<Agent>> {
    let mut runs = Vec::new();
    for dir in &opts.inputs {
        runs.extend(data::read_run_dir(dir, warnings)?);
    }
    // The warnings so far are rows left out of the tables.
    let left_out = warnings.len();
    let mut agents = agents::group(runs, &opts.labelling, warnings)?;
    let only = &opts.labelling.only;
    if !only.is_empty() {
        for want in only {
            anyhow::ensure!(
                agents.iter().any(|a| a.label == *want),
                "--agent {want}: no such agent; the inputs have {}",
                labels(&agents)
            );
        }
        agents.retain(|a| only.contains(&a.label));
    }
    if agents.is_empty() {
        return Err(no_episodes(&opts.inputs, &warnings[..left_out]));
    }
    if let Some(base) = &opts.baseline {
        anyhow::ensure!(
            agents.iter().any(|a| a.label == *base),
            "--baseline {base}: no such agent; the inputs have {}",
            labels(&agents)
        );
    }
    Ok(agents)
}

/// The labels of `agents`, joined by `, `.
fn labels(agents: &[Agent]) -> String {
    agents
        .iter()
        .map(|a| a.label.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The error of a report without an episode from `inputs`: why, with the rows `left_out`
/// (the warnings about rows with a non-finite value) when there are some.
fn no_episodes(inputs: &[PathBuf], left_out: &[String]) -> anyhow::Error {
    let inputs = inputs
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", ");
    if left_out.is_empty() {
        anyhow::anyhow!(
            "no episodes to report: every episodes.csv under {inputs} is empty (has the run started?)"
        )
    } else {
        anyhow::anyhow!(
            "no episodes to report: every episodes.csv under {inputs} is empty or has only rows with a non-finite value (NaN or inf), which are left out:\n  {}",
            left_out.join("\n  ")
        )
    }
}

/// Warns about repetitions of unequal length, repetitions without an episode in the window,
/// and an episode window longer than the shortest repetition.
fn warn_about_lengths(agents: &[Agent], window: WindowSpec, warnings: &mut Vec<String>) {
    for agent in agents {
        let lens: Vec<usize> = agent.reps.iter().map(|r| r.episodes.len()).collect();
        let (lo, hi) = (
            lens.iter().min().copied().unwrap_or(0),
            lens.iter().max().copied().unwrap_or(0),
        );
        if lo != hi {
            warnings.push(format!(
                "agent `{}`: repetitions ran {lo} to {hi} episodes; the curves run to each repetition's end, marked where the number of repetitions falls",
                agent.label
            ));
        }
        for rep in &agent.reps {
            if window::select(rep, window).is_empty() {
                let last = rep.episodes.last().map_or(0.0, |e| e.env_steps);
                warnings.push(format!(
                    "agent `{}`: {} has no episode in the window ({}; it ran {} decisions); its early return is left out",
                    agent.label,
                    rep.dir.display(),
                    window.words(rep.provenance.warmup),
                    window::grouped(last as u64)
                ));
            }
        }
    }
    let fewest = agents
        .iter()
        .flat_map(|a| a.reps.iter().map(|r| r.episodes.len()))
        .min()
        .unwrap_or(1);
    if let WindowSpec::Episodes { first } = window {
        if first > fewest {
            warnings.push(format!(
                "--early {first}: a repetition ran only {fewest} episodes; its early return is over all of them"
            ));
        }
    }
}

/// Every pair of agents (A before B in the agents' order), or every agent against the
/// `--baseline` (B), compared, with whether the pairs share random streams and the verdicts.
fn compare_agents(agents: &[Agent], summaries: &[AgentSummary], opts: &Options) -> Vec<Comparison> {
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    match &opts.baseline {
        Some(base) => {
            let b = agents.iter().position(|a| a.label == *base).unwrap_or(0);
            pairs.extend((0..agents.len()).filter(|&a| a != b).map(|a| (a, b)));
        }
        None => {
            for a in 0..agents.len() {
                pairs.extend((a + 1..agents.len()).map(|b| (a, b)));
            }
        }
    }
    let mut comparisons = Vec::new();
    for (ia, ib) in pairs {
        let mut c = compare::compare(&summaries[ia], &summaries[ib], opts.bootstrap, opts.seed);
        c.streams = Some(pair_streams(&agents[ia], &agents[ib], c.seeds.as_deref()));
        comparisons.push(c);
    }
    compare::add_verdicts(&mut comparisons, summaries, opts.sesoi);
    comparisons
}

/// Whether agents `a` and `b` share random streams over their paired `seeds` (`None`:
/// unpaired): every pair must (see [`streams`]); the reason is the first pair's, or the first
/// that does not share.
fn pair_streams(a: &Agent, b: &Agent, seeds: Option<&[u64]>) -> streams::Streams {
    let Some(seeds) = seeds else {
        return streams::streams(&a.reps[0], &b.reps[0], false);
    };
    fn rep(agent: &Agent, seed: u64) -> Option<&data::StageRun> {
        agent.reps.iter().find(|r| r.provenance.seed == Some(seed))
    }
    let mut first = None;
    for &seed in seeds {
        let (Some(ra), Some(rb)) = (rep(a, seed), rep(b, seed)) else {
            continue;
        };
        let s = streams::streams(ra, rb, true);
        if !s.shared {
            return s;
        }
        first.get_or_insert(s);
    }
    first.unwrap_or_else(|| streams::streams(&a.reps[0], &b.reps[0], false))
}

/// `summary.json`'s contents: the settings of `opts` and the methods in words, with the
/// report's figures, warnings, agents and comparisons.
fn summary(
    opts: &Options,
    figures: Vec<String>,
    warnings: Vec<String>,
    agents: Vec<AgentSummary>,
    comparisons: Vec<Comparison>,
) -> Summary {
    let warmups: Vec<u64> = agents.iter().map(|a| a.window.warmup_decisions).collect();
    Summary {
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
        early_episodes: match opts.window {
            WindowSpec::Episodes { first } => Some(first),
            _ => None,
        },
        window: summary::ReportWindow::new(opts.window, &warmups),
        sesoi: opts.sesoi,
        baseline: opts.baseline.clone(),
        verdict_method: summary::verdict_method(opts.sesoi),
        learning_method: summary::learning_method(),
        comparison_method: summary::comparison_method(opts.bootstrap),
        figures,
        warnings,
        agents,
        comparisons,
    }
}

/// Writes `bytes` to `path`, naming the path in the error.
fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}
