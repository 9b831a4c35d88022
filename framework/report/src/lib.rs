//! `rlrt report`: figures and summary tables from run directories.
//!
//! [`data`] reads run directories (`episodes.csv`, `eval.csv`, `shaping.csv` per Train stage
//! and repetition, with the seed and configuration from `run.ron`, parsed by [`config`]),
//! [`agents`] labels and pools them into agents, [`stats`] holds the statistics (means, t and
//! bootstrap intervals, smoothing, time grids) and [`permutation`] the permutation tests,
//! [`curves`] turns repetitions into mean curves with bands, [`summary`] computes and renders
//! the tables with [`throughput`], [`shaping`] and [`compare`] (agent against agent), and
//! [`plot`] draws the figures; [`strip`] draws the shaping strip of a greedy episode that the CLI
//! replays. [`window`] picks the episodes of the window return (by default those starting in
//! the decisions after each stage's warm-up), [`learning`] checks whether each agent learned,
//! [`streams`] says whether a comparison's pairs share random streams and [`verdict`] holds
//! Holm's correction, TOST and the verdict words. [`generate`] does it all but the strip.

pub mod agent_summary;
pub mod agents;
pub mod compare;
pub mod config;
pub mod curves;
pub mod data;
pub mod estimate;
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

use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// Figure of mean training return vs episodes.
pub const FIG_EPISODES: &str = "return_vs_episodes.png";
/// Figure of mean training return vs wall time.
pub const FIG_WALL_TIME: &str = "return_vs_wall_time.png";
/// Figure of mean greedy-evaluation return vs episodes (only when evaluations exist).
pub const FIG_EVAL: &str = "eval_return_vs_episodes.png";
/// Figure of mean training return vs decisions (env steps), with each warm-up's end.
pub const FIG_DECISIONS: &str = "return_vs_decisions.png";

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
pub fn generate(opts: &Options) -> Result<summary::Summary> {
    anyhow::ensure!(!opts.inputs.is_empty(), "no run directories given");
    anyhow::ensure!(
        opts.smooth >= 1,
        "the smoothing window must be at least 1 episode"
    );
    match opts.window {
        window::WindowSpec::Episodes { first } => {
            anyhow::ensure!(first >= 1, "--early: the window must be at least 1 episode")
        }
        window::WindowSpec::AfterWarmup { decisions } => anyhow::ensure!(
            decisions >= 1,
            "--window-decisions: the window must be at least 1 decision"
        ),
        window::WindowSpec::Decisions { from, to } => anyhow::ensure!(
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
    if let Some(base) = &opts.baseline {
        anyhow::ensure!(
            groups.iter().any(|a| a.label == *base),
            "--baseline {base}: no such agent; the inputs have {}",
            groups
                .iter()
                .map(|a| a.label.as_str())
                .collect::<Vec<_>>()
                .join(", ")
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
                "agent `{}`: repetitions ran {lo} to {hi} episodes; the curves run to each repetition's end, marked where the number of repetitions falls",
                agent.label
            ));
        }
        for rep in &agent.reps {
            if window::select(rep, opts.window).is_empty() {
                let last = rep.episodes.last().map_or(0.0, |e| e.env_steps);
                warnings.push(format!(
                    "agent `{}`: {} has no episode in the window ({}; it ran {} decisions); its early return is left out",
                    agent.label,
                    rep.dir.display(),
                    opts.window.words(rep.provenance.warmup),
                    window::grouped(last as u64)
                ));
            }
        }
    }
    let fewest = groups
        .iter()
        .flat_map(|a| a.reps.iter().map(|r| r.episodes.len()))
        .min()
        .unwrap_or(1);
    if let window::WindowSpec::Episodes { first } = opts.window {
        if first > fewest {
            warnings.push(format!(
                "--early {first}: a repetition ran only {fewest} episodes; its early return is over all of them"
            ));
        }
    }
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("creating {}", opts.out.display()))?;
    let curves: Vec<curves::AgentCurves> = groups
        .iter()
        .map(|a| curves::agent_curves(a, opts.smooth, opts.band))
        .collect();
    let mut figures = Vec::new();
    // One colour per agent label, the same on every figure.
    let colors: Vec<plotters::style::RGBColor> = (0..curves.len()).map(plot::agent_color).collect();
    let series = |pick: fn(&curves::AgentCurves) -> &curves::Band| -> Vec<plot::Series<'_>> {
        curves
            .iter()
            .zip(&colors)
            .filter(|(c, _)| !pick(c).is_empty())
            .map(|(c, &color)| plot::Series {
                label: c.name.clone(),
                band: pick(c),
                color,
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
        true,
    )?;
    figures.push(FIG_EPISODES.to_string());
    let by_decisions = series(|c| &c.by_decisions);
    plot::line_chart(
        &opts.out.join(FIG_DECISIONS),
        "Training return vs decisions",
        &plot::subtitle(&by_decisions, Some(opts.smooth)),
        "decisions (env steps)",
        "return",
        &by_decisions,
        true,
    )?;
    figures.push(FIG_DECISIONS.to_string());
    let by_wall_time = series(|c| &c.by_wall_time);
    plot::line_chart(
        &opts.out.join(FIG_WALL_TIME),
        "Training return vs wall time",
        &plot::subtitle(&by_wall_time, Some(opts.smooth)),
        "wall time (s)",
        "return",
        &by_wall_time,
        false,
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
            true,
        )?;
        figures.push(FIG_EVAL.to_string());
    }

    let agents: Vec<agent_summary::AgentSummary> = groups
        .iter()
        .map(|a| agent_summary::summarise(a, opts.window, opts.bootstrap, opts.seed))
        .collect();
    for ((agent, s), &color) in groups.iter().zip(&agents).zip(&colors) {
        let Some(sh) = &s.shaping else { continue };
        let band = shaping::ratio_curve(agent, opts.band);
        let one = [plot::Series {
            label: agent.label.clone(),
            band: &band,
            color,
        }];
        plot::line_chart(
            &opts.out.join(&sh.figure),
            &format!("Shaping Σ F / |return| per episode: {}", agent.label),
            &plot::subtitle(&one, None),
            "episode",
            "Σ F / |return|",
            &one,
            true,
        )?;
        figures.push(sh.figure.clone());
    }
    // Every pair (A before B in the agents' order), or every agent against the baseline (B).
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    match &opts.baseline {
        Some(base) => {
            let b = groups.iter().position(|a| a.label == *base).unwrap_or(0);
            pairs.extend((0..groups.len()).filter(|&a| a != b).map(|a| (a, b)));
        }
        None => {
            for a in 0..groups.len() {
                pairs.extend((a + 1..groups.len()).map(|b| (a, b)));
            }
        }
    }
    let mut comparisons = Vec::new();
    for (ia, ib) in pairs {
        let mut c = compare::compare(&agents[ia], &agents[ib], opts.bootstrap, opts.seed);
        c.streams = Some(pair_streams(&groups[ia], &groups[ib], c.seeds.as_deref()));
        comparisons.push(c);
    }
    compare::add_verdicts(&mut comparisons, &agents, opts.sesoi);
    let warmups: Vec<u64> = agents.iter().map(|a| a.window.warmup_decisions).collect();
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
        early_episodes: match opts.window {
            window::WindowSpec::Episodes { first } => Some(first),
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
    };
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

/// Whether agents `a` and `b` share random streams over their paired `seeds` (`None`:
/// unpaired): every pair must (see [`streams`]); the reason is the first pair's, or the first
/// that does not share.
fn pair_streams(a: &agents::Agent, b: &agents::Agent, seeds: Option<&[u64]>) -> streams::Streams {
    let Some(seeds) = seeds else {
        return streams::streams(&a.reps[0], &b.reps[0], false);
    };
    fn rep(agent: &agents::Agent, seed: u64) -> Option<&data::StageRun> {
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

fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}
