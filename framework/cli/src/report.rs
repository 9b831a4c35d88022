//! `rlrt report`: figures and summary tables from run directories.

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The band drawn around each mean curve.
#[derive(Clone, Copy, ValueEnum)]
enum Band {
    /// The 95 % percentile-bootstrap interval of the mean over repetitions (the tables' method).
    Boot95,
    /// The 95 % Student-t confidence interval of the mean over repetitions.
    Ci95,
    /// The mean ± one sample standard deviation over repetitions.
    Sd,
}

/// Arguments of `rlrt report`.
#[derive(Args)]
#[command(
    after_help = "Writes return_vs_episodes.png, return_vs_wall_time.png, eval_return_vs_episodes.png (when eval.csv has at least two evaluations), shaping_ratio_<label>.png and shaping_strip_<label>.png per shaped agent (`/` in the label written `_`), summary.md and summary.json.\n\n\
The early (window) return is by default each repetition's mean over the episodes that start in the --window-decisions decisions after its stage's warm-up (warmup_steps of the agent in run.ron; the Dqn default 10000 when absent; 0 for agents without one): \"episodes starting in decisions 1 000–5 000\" for a warm-up of 1000. --early-decisions A..B gives the decisions outright, --early K the first K episodes; a window with episodes inside the warm-up is flagged in every table.\n\n\
Each comparison A − B gets a verdict on the window return: better / worse when the Holm-adjusted (across the report's comparisons) exact permutation p < 0.05, else equivalent when TOST passes (the 90 % paired-t interval inside ±--sesoi), else inconclusive; the shaping verdict is printed only where B learned (learning check: post-warm-up minus warm-up mean return, 95 % t interval above 0), and each comparison says whether its pairs share random streams.\n\n\
Agents are labelled <scenario>/<stage> (the scenario's `name` in run.ron, else its file name), so the `ground` stages of an lpsa and a dqn run are two curves. Repetitions of one label are pooled only if their stage entry in run.ron and the env are equal; a stage reached twice (the same directory, or a stage reused from the artifact cache) is counted once. Summaries give per agent the early, final and AUC returns with 95 % bootstrap intervals, and for every pair of agents the difference A − B with an interval and a permutation-test p-value (paired by seed when both ran the same seeds).\n\n\
Examples:\n  rlrt report runs/compare-cartpole-20261212-101500\n  rlrt report runs/a runs/b --out figures --smooth 20 --band sd\n  rlrt report runs/lpsa-1 runs/lpsa-2 --label runs/lpsa-2=lpsa-big-vae"
)]
pub struct ReportArgs {
    /// Run directories (written by `rlrt run`). Curves are keyed by `<scenario>/<stage>`;
    /// repetitions of one label are pooled across directories when their configurations agree.
    #[arg(required = true, value_name = "RUN_DIR")]
    run_dirs: Vec<PathBuf>,
    /// Output directory (default: the first run directory's `report/`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Moving-average window of the training curves, in episodes.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    smooth: u64,
    /// Bootstrap resamples per confidence interval; also the most label splits an unpaired
    /// permutation test enumerates exactly (beyond that it draws this many at random). Paired
    /// sign-flip tests are exact up to 20 pairs (2²⁰ sign vectors) or this many, whichever is
    /// more.
    #[arg(long, default_value_t = 10_000, value_parser = clap::value_parser!(u64).range(1..))]
    bootstrap: u64,
    /// Seed of the bootstrap and of the random permutations (the same inputs and seed give the
    /// same numbers).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// An episode window: the early return averages each repetition's first K episodes
    /// (instead of the default decision window after the warm-up).
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u64).range(1..), conflicts_with_all = ["window_decisions", "early_decisions"])]
    early: Option<u64>,
    /// The early return averages the episodes that start in the W decisions after each
    /// stage's warm-up, i.e. in decisions [warm-up, warm-up + W).
    #[arg(long, value_name = "W", default_value_t = rlrt_report::window::DEFAULT_WINDOW_DECISIONS, value_parser = clap::value_parser!(u64).range(1..))]
    window_decisions: u64,
    /// The early return averages the episodes that start in decisions [A, B), e.g.
    /// `1000..5000` (a window inside a stage's warm-up is flagged).
    #[arg(long, value_name = "A..B", value_parser = parse_decisions, conflicts_with = "window_decisions")]
    early_decisions: Option<(u64, u64)>,
    /// The smallest effect of interest Δ, in return points: a comparison whose 90 % interval
    /// lies inside ±Δ (TOST) is `equivalent`. Without it equivalence is not tested.
    #[arg(long, value_name = "D")]
    sesoi: Option<f64>,
    /// Compare every other agent against this one (its label, as B) instead of every pair;
    /// fewer comparisons make a smaller Holm family.
    #[arg(long, value_name = "LABEL")]
    baseline: Option<String>,
    /// The band around each mean curve on the figures (its method is written on every figure).
    #[arg(long, value_enum, default_value = "boot95")]
    band: Band,
    /// Use NAME instead of DIR's scenario name in its agents' labels (`NAME/<stage>`), e.g. to
    /// keep two runs of one scenario apart. Repeatable; DIR must be one of the run directories.
    #[arg(long = "label", value_name = "DIR=NAME", value_parser = parse_label)]
    labels: Vec<(PathBuf, String)>,
    /// Pool repetitions of one label even when their configurations differ (each difference is
    /// reported as a warning); without it such a report is refused.
    #[arg(long)]
    pool_different: bool,
    /// Report only this agent (its label, `<scenario>/<stage>`). Repeatable; default: every
    /// agent of the inputs.
    #[arg(long = "agent", value_name = "LABEL")]
    agents: Vec<String>,
    /// Skip the shaping strips (`shaping_strip_<label>.png`: one greedy episode of each shaped
    /// agent's first repetition, replayed with the run's plugins, its frames with V(Z(s)) and F).
    #[arg(long)]
    no_strip: bool,
    /// Reset seed of the greedy episode of the shaping strips.
    #[arg(long, default_value_t = 1_000_000)]
    strip_seed: u64,
}

/// Draws the shaping strip of every shaped agent of `summary` into `out`; a strip that cannot be
/// drawn (e.g. the run's plugins are gone) is a warning, not a failure of the report.
fn write_strips(summary: &rlrt_report::summary::Summary, out: &Path, episode_seed: u64) {
    for a in summary.agents.iter().filter(|a| a.shaping.is_some()) {
        let (Some(source), Some(Some(rep_seed))) = (a.sources.first(), a.seeds.first()) else {
            eprintln!(
                "warning: {}: no repetition with a known seed to draw a shaping strip from",
                a.name
            );
            continue;
        };
        let stage_dir = Path::new(source);
        let rep_dir = stage_dir.parent().unwrap_or(Path::new("."));
        let run_dir = match rep_dir.file_name() {
            Some(n) if n.to_string_lossy().starts_with("rep-") => {
                rep_dir.parent().unwrap_or(rep_dir)
            }
            _ => rep_dir,
        };
        let path = out.join(format!("shaping_strip_{}.png", a.name.replace('/', "_")));
        match crate::strip::write(run_dir, rep_dir, *rep_seed, &a.stage, episode_seed, &path) {
            Ok(()) => println!("shaping strip: {}", path.display()),
            Err(e) => eprintln!("warning: {}: no shaping strip: {e:#}", a.name),
        }
    }
}

/// `A..B` (decisions, A < B).
fn parse_decisions(s: &str) -> Result<(u64, u64), String> {
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| format!("`{s}` is not A..B (decisions, e.g. 1000..5000)"))?;
    let parse = |x: &str| {
        x.trim().replace('_', "").parse::<u64>().map_err(|_| {
            format!("`{s}`: `{x}` is not a number of decisions (expected A..B, e.g. 1000..5000)")
        })
    };
    let (a, b) = (parse(a)?, parse(b)?);
    if a >= b {
        return Err(format!(
            "`{s}`: the window is empty; A must be below B (e.g. 1000..5000)"
        ));
    }
    Ok((a, b))
}

/// `DIR=NAME` (split at the last `=`).
fn parse_label(s: &str) -> Result<(PathBuf, String), String> {
    let (dir, name) = s
        .rsplit_once('=')
        .ok_or_else(|| format!("`{s}` is not DIR=NAME"))?;
    if dir.is_empty() || name.is_empty() {
        return Err(format!("`{s}`: both DIR and NAME must be non-empty"));
    }
    if let Some(c) = name.chars().find(|c| c.is_control()) {
        return Err(format!(
            "{s:?}: the NAME holds the control character {c:?}; labels are lines of summary.md and names of figures: give a NAME without control characters"
        ));
    }
    Ok((PathBuf::from(dir), name.to_string()))
}

/// `rlrt report`.
pub fn report(args: ReportArgs) -> Result<ExitCode> {
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.run_dirs[0].join("report"));
    // A sweep's run directory stands for its points, each curve labelled by its point.
    let (inputs, point_labels) = crate::plan::report_inputs(args.run_dirs)?;
    let mut labels = args.labels;
    labels.extend(point_labels);
    let summary = rlrt_report::generate(&rlrt_report::Options {
        inputs,
        out: out.clone(),
        smooth: args.smooth as usize,
        bootstrap: args.bootstrap as usize,
        seed: args.seed,
        window: window(args.early, args.early_decisions, args.window_decisions)?,
        sesoi: args.sesoi,
        baseline: args.baseline,
        band: args.band.kind(),
        labelling: rlrt_report::agents::Labelling {
            names: labels,
            pool_different: args.pool_different,
            only: args.agents,
        },
    })?;
    for w in &summary.warnings {
        eprintln!("warning: {w}");
    }
    print_returns(&summary);
    print_learning(&summary);
    print_verdicts(&summary);
    if !args.no_strip {
        write_strips(&summary, &out, args.strip_seed);
    }
    println!(
        "report: {} ({}, summary.md, summary.json)",
        out.display(),
        summary.figures.join(", ")
    );
    Ok(ExitCode::SUCCESS)
}

impl Band {
    /// The report's name for the band.
    fn kind(self) -> rlrt_report::curves::BandKind {
        match self {
            Band::Boot95 => rlrt_report::curves::BandKind::Boot95,
            Band::Ci95 => rlrt_report::curves::BandKind::Ci95,
            Band::Sd => rlrt_report::curves::BandKind::Sd,
        }
    }
}

/// The early-return window: the first `early` episodes, else the decisions `early_decisions`,
/// else the `window_decisions` decisions after each stage's warm-up.
fn window(
    early: Option<u64>,
    early_decisions: Option<(u64, u64)>,
    window_decisions: u64,
) -> Result<rlrt_report::window::WindowSpec> {
    Ok(match (early, early_decisions) {
        (Some(k), _) => rlrt_report::window::WindowSpec::Episodes {
            first: usize::try_from(k).context("--early is too large")?,
        },
        (None, Some((from, to))) => rlrt_report::window::WindowSpec::Decisions { from, to },
        (None, None) => rlrt_report::window::WindowSpec::AfterWarmup {
            decisions: window_decisions,
        },
    })
}

/// One line per agent (final return, AUC, throughput) and per comparison (the final return's
/// difference).
fn print_returns(summary: &rlrt_report::summary::Summary) {
    for a in &summary.agents {
        println!(
            "{}: {} repetition(s), final return {:.2} [{:.2}, {:.2}], AUC {:.2}, {:.0} env steps/s, {:.0} frames/s",
            a.name,
            a.repetitions,
            a.final_return.mean,
            a.final_return.lo,
            a.final_return.hi,
            a.auc.mean,
            a.throughput.steps_per_s,
            a.throughput.frames_per_s
        );
    }
    for c in &summary.comparisons {
        println!(
            "{} − {} ({}): final return {:.2} [{:.2}, {:.2}], p = {:.4}",
            c.a,
            c.b,
            if c.paired { "paired" } else { "unpaired" },
            c.final_return.difference,
            c.final_return.lo,
            c.final_return.hi,
            c.final_return.p_value
        );
    }
}

/// The early-return window in words, and per agent whether it learned.
fn print_learning(summary: &rlrt_report::summary::Summary) {
    println!("window: {}", summary.window.words);
    for a in &summary.agents {
        let l = &a.learning;
        let word = match l.learned {
            rlrt_report::learning::Learned::Yes => "yes",
            rlrt_report::learning::Learned::No => "no",
            rlrt_report::learning::Learned::Unknown => "unknown",
        };
        println!("{}: learned: {word} ({})", a.name, l.reason);
    }
}

/// The verdict of every comparison that has one, on the window return.
fn print_verdicts(summary: &rlrt_report::summary::Summary) {
    for c in &summary.comparisons {
        let Some(v) = &c.verdict else { continue };
        let interval = v.interval90.map_or(String::new(), |[lo, hi]| {
            format!(" [{lo:.2}, {hi:.2}] (90 % t)")
        });
        let tost = v.tost.map_or(String::new(), |t| {
            format!(", TOST p = {:.4} (Δ = {})", t.p_value, t.sesoi)
        });
        println!(
            "{} − {}: verdict {} on {}: difference {:.2}{interval}, Holm p = {:.4}{tost}; streams {}; shaping verdict: {}",
            c.a,
            c.b,
            v.word.as_str(),
            v.window,
            v.difference,
            v.holm_p,
            match &c.streams {
                Some(s) if s.shared => "shared",
                _ => "not shared",
            },
            v.shaping_verdict
        );
    }
}
