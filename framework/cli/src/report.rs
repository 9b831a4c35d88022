//! `rlrt report`: figures and summary tables from run directories.

use anyhow::Result;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `rlrt report`.
#[derive(Args)]
#[command(
    after_help = "Writes return_vs_episodes.png, return_vs_wall_time.png, eval_return_vs_episodes.png (when eval.csv exists), summary.md and summary.json.\n\nExamples:\n  rlrt report runs/compare-cartpole-20261212-101500\n  rlrt report runs/a runs/b --out figures --smooth 20"
)]
pub struct ReportArgs {
    /// Run directories (written by `rlrt run`). Curves are keyed by stage name; repetitions of
    /// a stage name are pooled across directories.
    #[arg(required = true, value_name = "RUN_DIR")]
    run_dirs: Vec<PathBuf>,
    /// Output directory (default: the first run directory's `report/`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Moving-average window of the training curves, in episodes.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    smooth: u64,
    /// Bootstrap resamples per confidence interval.
    #[arg(long, default_value_t = 10_000, value_parser = clap::value_parser!(u64).range(1..))]
    bootstrap: u64,
    /// Seed of the bootstrap (the same inputs and seed give the same intervals).
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// `rlrt report`.
pub fn report(args: ReportArgs) -> Result<ExitCode> {
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.run_dirs[0].join("report"));
    let summary = rlrt_report::generate(&rlrt_report::Options {
        inputs: args.run_dirs,
        out: out.clone(),
        smooth: args.smooth as usize,
        bootstrap: args.bootstrap as usize,
        seed: args.seed,
    })?;
    for w in &summary.warnings {
        eprintln!("warning: {w}");
    }
    for a in &summary.agents {
        println!(
            "{}: {} repetition(s), final return {:.2} [{:.2}, {:.2}], AUC {:.2}, {:.0} env steps/s",
            a.name,
            a.repetitions,
            a.final_return.mean,
            a.final_return.lo,
            a.final_return.hi,
            a.auc.mean,
            a.throughput.steps_per_s
        );
    }
    println!(
        "report: {} ({}, summary.md, summary.json)",
        out.display(),
        summary.figures.join(", ")
    );
    Ok(ExitCode::SUCCESS)
}
