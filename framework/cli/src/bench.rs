//! `rlrt bench`: runs the benchmarks plugins register, and `nn` (the `rlrt-nn` layers against
//! PyTorch, [`nn`]), which is built in; prints one JSON line per result.

mod nn;

use anyhow::{bail, Result};
use clap::Args;
use rlrt_core::registry::BenchEntry;
use rlrt_core::BenchRecord;
use std::process::ExitCode;

/// Arguments of `rlrt bench`.
#[derive(Args)]
#[command(
    after_help = "Each line is {\"bench\", \"metric\", \"value\", \"unit\", \"reference\", \"ratio\"}: the reference is the \
same quantity measured in the same run on the reference system (PyTorch, Gymnasium) when it is installed, and \
ratio = value / reference. `rlrt bench --list` shows the benchmarks."
)]
pub struct BenchArgs {
    /// Benchmarks to run (default: all).
    names: Vec<String>,
    /// List the benchmarks instead of running them.
    #[arg(long)]
    list: bool,
}

/// `rlrt bench`.
pub fn bench(args: BenchArgs) -> Result<ExitCode> {
    let registry = crate::play::registry_with_all_plugins();
    let nn = nn_benchmark();
    let benches: Vec<&BenchEntry> = std::iter::once(&nn).chain(&registry.benchmarks).collect();
    if args.list {
        for b in benches {
            println!("{:<10} {} (plugin {})", b.name, b.about, b.plugin);
        }
        return Ok(ExitCode::SUCCESS);
    }
    for n in &args.names {
        if !benches.iter().any(|b| b.name == n) {
            let known: Vec<&str> = benches.iter().map(|b| b.name).collect();
            let hint = rlrt_core::diagnose::suggest(n, known.iter().copied())
                .map(|s| format!(" did you mean `{s}`?"))
                .unwrap_or_default();
            bail!(
                "no benchmark named `{n}`.{hint} Known: {}",
                if known.is_empty() {
                    "none (no plugin registers one)".into()
                } else {
                    known.join(", ")
                }
            );
        }
    }
    for b in benches
        .iter()
        .filter(|b| args.names.is_empty() || args.names.iter().any(|n| n == b.name))
    {
        tracing::info!("running benchmark `{}` ({})", b.name, b.about);
        for record in (b.run)()? {
            println!("{}", serde_json::to_string(&record)?);
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The `nn` benchmark of `rlrt-nn` (thread count from `RLRT_THREADS`, default: every core).
fn nn_benchmark() -> BenchEntry {
    BenchEntry {
        name: nn::GROUP,
        about: "DQN and VAE train steps and batch-1 forward of rlrt-nn vs PyTorch",
        plugin: "rlrt".into(),
        run: Box::new(run_nn),
    }
}

/// Runs the `nn` benchmark and returns its measurements as records.
fn run_nn() -> Result<Vec<BenchRecord>> {
    Ok(nn::run()?
        .into_iter()
        .map(|m| {
            BenchRecord::new(nn::GROUP, &m.metric, m.value, m.unit)
                .with_reference(m.reference)
                .with_note(m.note)
        })
        .collect())
}
