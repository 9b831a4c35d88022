//! `rlrt`: run scenarios, check them, list plugins, step environments by hand, run benchmarks.

mod bench;
mod image_out;
mod new_plugin;
mod opened_run;
mod plan;
mod play;
mod plugins;
mod progress;
mod render;
mod report;
mod run;
mod slurm;
mod status;
mod strip;
mod sweep;
mod task;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// rlrt — a plugin-based reinforcement-learning runtime.
///
/// Scenarios (RON files in `scenarios/`) compose plugins — environments, agents, abstractions,
/// shapers — into stages. Plugins are shared libraries found on RLRT_PLUGIN_PATH, next to this
/// executable, and in a scenario's `plugin_paths`. Set RUST_LOG (e.g. `RUST_LOG=debug`) for logs.
#[derive(Parser)]
#[command(name = "rlrt", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario (or resume an unfinished run) and write its run directory.
    Run(run::RunArgs),
    /// Each task of a run directory (repetition or sweep point): its state, stage and progress,
    /// with the Slurm job and its log's last lines when it failed.
    Status(status::StatusArgs),
    /// Validate a scenario: load its plugins and parse it, without running anything.
    Check(run::CheckArgs),
    /// List every plugin on the search path with its components, version and file.
    Plugins(plugins::PluginsArgs),
    /// Step an environment through a fixed action sequence and print a JSON summary.
    Play(play::PlayArgs),
    /// Run benchmarks: one JSON line per result, with a reference measured in the same run.
    Bench(bench::BenchArgs),
    /// Figures (return vs episodes and wall time, with 95 % CI or ±1 SD bands), summary tables,
    /// comparisons with permutation tests, and shaping diagnostics from run directories.
    Report(report::ReportArgs),
    /// Record episodes of a policy (random, or a trained stage of a run) as an animated GIF.
    Render(render::RenderArgs),
    /// Create a new plugin crate (env, agent, abstraction or shaper) that builds and loads as is.
    NewPlugin(new_plugin::NewPluginArgs),
}

// The variable `rlrt-nn` (in this binary and in the plugins) reads for its worker-thread count.
use rlrt_nn::threads::THREADS_ENV;

/// The most worker threads per core `RLRT_THREADS` may ask for.
const THREADS_PER_CORE_CAP: usize = 4;
/// `RLRT_THREADS` may always ask for this many, however few the cores.
const THREADS_FLOOR_CAP: usize = 64;

/// The largest `RLRT_THREADS` accepted on a machine with `cores` cores: 4 per core, at least 64.
fn threads_cap(cores: usize) -> usize {
    (THREADS_PER_CORE_CAP * cores).max(THREADS_FLOOR_CAP)
}

/// `RLRT_THREADS`, when set, must be a positive integer (the plugins would otherwise ignore it)
/// and at most [`threads_cap`]: thousands of threads make a run crawl and stop answering signals.
fn check_threads_env() -> anyhow::Result<()> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    match std::env::var(THREADS_ENV) {
        Ok(v) if v.trim().parse::<usize>().is_ok_and(|n| n > threads_cap(cores)) => anyhow::bail!(
            "{THREADS_ENV}={v:?} asks for more worker threads than rlrt allows on this machine: at most {} ({THREADS_PER_CORE_CAP} per core on its {cores} core(s), and never fewer than {THREADS_FLOOR_CAP}); set it to the number of cores ({cores}), or unset it to use every core",
            threads_cap(cores)
        ),
        Ok(v) if v.trim().parse::<usize>().is_ok_and(|n| n >= 1) => Ok(()),
        Ok(v) => anyhow::bail!(
            "{THREADS_ENV}={v:?} is not a positive integer: set it to the number of worker threads (e.g. 2), or unset it to use every core"
        ),
        Err(std::env::VarError::NotPresent) => Ok(()),
        Err(e) => anyhow::bail!("{THREADS_ENV}: {e}"),
    }
}

/// Tells glibc's allocator to keep freed memory (mmap threshold 256 MiB, no trimming): training
/// allocates and frees the same large buffers every step, and without this each of them would
/// come back as fresh, page-faulting, kernel-zeroed pages. The setting is per process, so it
/// covers the plugins this binary loads.
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes allocator tuning parameters; any value is valid.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 256 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX);
    }
}

fn main() -> ExitCode {
    keep_freed_memory();
    let cli = Cli::parse();
    progress::init_tracing();
    if let Err(e) = check_threads_env() {
        eprintln!("error: {e}");
        return ExitCode::FAILURE;
    }
    let result = match cli.command {
        Command::Run(a) => run::run(a),
        Command::Check(a) => run::check(a),
        Command::Status(a) => status::status(a),
        Command::Plugins(a) => plugins::list(a),
        Command::Play(a) => play::play(a),
        Command::Bench(a) => bench::bench(a),
        Command::Report(a) => report::report(a),
        Command::Render(a) => render::render(a),
        Command::NewPlugin(a) => new_plugin::new_plugin(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            progress::clear();
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}
