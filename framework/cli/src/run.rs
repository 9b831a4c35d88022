//! `rlrt run` and `rlrt check`.

use crate::progress::Bars;
use anyhow::{Context, Result};
use clap::Args;
use rlrt_host::runner::{self, RunOptions, StageStatus};
use rlrt_host::{cache, estimate, rundir, session};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Arguments of `rlrt run`.
#[derive(Args)]
#[command(
    after_help = "Examples:\n  rlrt run scenarios/cartpole-random.ron\n  rlrt run scenarios/cartpole-dqn.ron --seed 3 --set stages.train.budget=Steps(20000)\n  rlrt run --resume runs/cartpole-dqn-20261212-101500\n\nCtrl-C finishes the current episode, writes a checkpoint and exits; a second Ctrl-C exits at once."
)]
pub struct RunArgs {
    /// The scenario file (RON).
    #[arg(required_unless_present = "resume")]
    scenario: Option<PathBuf>,
    /// The run seed (overrides the scenario's `seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// The run directory (default: runs/<scenario>-<UTC time>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Override a scenario value before parsing: `PATH=VALUE`, e.g. `stages.train.budget=Episodes(5)`
    /// (fields by name, list elements by index or by stage name). Repeatable.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    sets: Vec<String>,
    /// Number of repetitions (seeds seed, seed+1, …; overrides the scenario's `repetitions`).
    #[arg(long)]
    reps: Option<u64>,
    /// Repetitions run in parallel (default: the number of cores, at most the repetitions).
    #[arg(long)]
    jobs: Option<usize>,
    /// Recompute every stage instead of reusing completed ones from the artifact cache
    /// ($RLRT_CACHE, default runs/.cache); what it computes is still stored there.
    #[arg(long)]
    fresh: bool,
    /// Continue the unfinished run in this directory from its last checkpoints.
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["scenario", "seed", "sets", "reps", "out"])]
    resume: Option<PathBuf>,
}

/// Arguments of `rlrt check`.
#[derive(Args)]
pub struct CheckArgs {
    /// The scenario file (RON).
    scenario: PathBuf,
    /// Override values as in `rlrt run --set`.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    sets: Vec<String>,
    /// Print the resolved scenario (every default filled in).
    #[arg(long)]
    print: bool,
    /// Repetitions to estimate the time of (default: the scenario's `repetitions`).
    #[arg(long)]
    reps: Option<u64>,
    /// Repetitions run in parallel, for the time estimate (default: the number of cores).
    #[arg(long)]
    jobs: Option<usize>,
}

/// The folder whose run directories give the measured speeds of a time estimate.
const RUNS_ROOT: &str = "runs";

fn cores() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// `rlrt check`.
pub fn check(args: CheckArgs) -> Result<ExitCode> {
    let mut s = session::open(&args.scenario, &args.sets)?;
    if let Some(reps) = args.reps {
        anyhow::ensure!(reps >= 1, "--reps must be at least 1");
        s.scenario.repetitions = reps;
    }
    if args.print {
        println!("{}", s.scenario.to_ron()?);
    }
    let plugins: Vec<String> = s
        .plugins
        .iter()
        .map(|p| format!("{} {}", p.package, p.version))
        .collect();
    println!(
        "ok: {} — {} stage(s) [{}], plugins: {}",
        args.scenario.display(),
        s.scenario.stages.len(),
        s.scenario
            .stages
            .iter()
            .map(|st| st.name().to_string())
            .collect::<Vec<_>>()
            .join(", "),
        if plugins.is_empty() {
            "none".into()
        } else {
            plugins.join(", ")
        }
    );
    let jobs = args.jobs.unwrap_or(cores()) as u64;
    print!(
        "{}",
        estimate::estimate(&s.scenario, s.registry, Path::new(RUNS_ROOT), jobs).render()
    );
    Ok(ExitCode::SUCCESS)
}

fn install_ctrl_c(stop: &'static AtomicBool) {
    static PRESSES: AtomicUsize = AtomicUsize::new(0);
    let _ = ctrlc::set_handler(move || {
        if PRESSES.fetch_add(1, Ordering::SeqCst) == 0 {
            stop.store(true, Ordering::SeqCst);
            eprintln!("\ninterrupt: finishing the current episode and writing a checkpoint (Ctrl-C again to exit now)");
        } else {
            eprintln!("\ninterrupt: exiting now");
            std::process::exit(130);
        }
    });
}

/// `rlrt run`.
pub fn run(args: RunArgs) -> Result<ExitCode> {
    let stop: &'static AtomicBool = Box::leak(Box::new(AtomicBool::new(false)));
    install_ctrl_c(stop);

    let (session, dir) = match &args.resume {
        Some(dir) => {
            let run_ron = dir.join("run.ron");
            let text = std::fs::read_to_string(&run_ron).with_context(|| {
                format!(
                    "{} is not a run directory (no readable run.ron)",
                    dir.display()
                )
            })?;
            let meta: serde_json::Value = std::fs::read(dir.join("meta.json"))
                .ok()
                .and_then(|b| serde_json::from_slice(&b).ok())
                .unwrap_or_default();
            // Relative plugin paths resolve against the original scenario file.
            let origin = meta["scenario_file"]
                .as_str()
                .map(PathBuf::from)
                .unwrap_or(run_ron.clone());
            let origin = if origin.exists() {
                origin
            } else {
                run_ron.clone()
            };
            let s = session::open_text(&origin, text)
                .with_context(|| format!("reading {}", run_ron.display()))?;
            (s, dir.clone())
        }
        None => {
            let path = args.scenario.as_ref().expect("clap requires a scenario");
            let mut s = session::open(path, &args.sets)?;
            if let Some(seed) = args.seed {
                s.scenario.seed = seed;
            }
            if let Some(reps) = args.reps {
                anyhow::ensure!(reps >= 1, "--reps must be at least 1");
                s.scenario.repetitions = reps;
            }
            s.scenario.check_seeds().map_err(anyhow::Error::msg)?;
            let dir = args.out.clone().unwrap_or_else(|| {
                rundir::default_dir(Path::new("runs"), &s.scenario.display_name(path))
            });
            anyhow::ensure!(
                !dir.join("run.ron").exists(),
                "{} already holds a run: use `rlrt run --resume {}` to continue it, or another --out",
                dir.display(),
                dir.display()
            );
            let occupied = std::fs::read_dir(&dir)
                .map(|mut d| d.next().is_some())
                .unwrap_or(false);
            anyhow::ensure!(
                !occupied,
                "{} already exists and is not empty; a run writes into a folder of its own: choose another --out",
                dir.display()
            );
            std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
            rundir::write_atomic(&dir.join("run.ron"), s.scenario.to_ron()?.as_bytes())?;
            let meta =
                rundir::meta_json(s.scenario.seed, &std::fs::canonicalize(path)?, &s.plugins);
            rundir::write_atomic(&dir.join("meta.json"), &serde_json::to_vec_pretty(&meta)?)?;
            (s, dir)
        }
    };
    let scenario = &session.scenario;
    let reps = scenario.repetitions;
    let jobs = args.jobs.unwrap_or(cores()).clamp(1, reps as usize);
    tracing::info!("run directory: {}", dir.display());
    eprint!(
        "{}",
        estimate::estimate(
            scenario,
            session.registry,
            Path::new(RUNS_ROOT),
            jobs as u64
        )
        .render()
    );
    if reps > 1 {
        tracing::info!("{reps} repetitions, {jobs} at a time");
    }

    let cache = cache::Cache::new(cache::default_dir(), &session.plugins)?;
    let cache = Some(if args.fresh {
        cache.store_only()
    } else {
        cache
    });
    let next = AtomicUsize::new(0);
    let results: std::sync::Mutex<Vec<(u64, Result<Vec<StageStatus>>)>> = Default::default();
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::SeqCst) as u64;
                if k >= reps || stop.load(Ordering::SeqCst) {
                    break;
                }
                let (rep_dir, prefix) = if reps == 1 {
                    (dir.clone(), String::new())
                } else {
                    (
                        dir.join(format!("rep-{k}")),
                        format!("rep {k} (seed {}): ", scenario.seed + k),
                    )
                };
                let bars = Bars::new(&prefix);
                let opts = RunOptions {
                    stop,
                    events: &bars,
                    cache: cache.as_ref(),
                };
                let r = runner::run_repetition(scenario, scenario.seed + k, &rep_dir, &opts);
                results.lock().unwrap().push((k, r));
            });
        }
    });

    let mut results = results.into_inner().unwrap();
    results.sort_by_key(|(k, _)| *k);
    let mut failed = None;
    let mut unfinished = false;
    for (k, r) in results {
        match r {
            Ok(statuses) => {
                for s in &statuses {
                    unfinished |= !s.completed;
                    println!(
                        "{}stage `{}`: {} ({} episodes, {} env steps, {:.1} s)",
                        if reps > 1 {
                            format!("rep {k} (seed {}): ", scenario.seed + k)
                        } else {
                            String::new()
                        },
                        s.stage,
                        s.stopped,
                        s.episodes,
                        s.env_steps,
                        s.wall_time_s
                    );
                }
            }
            Err(e) => {
                if reps > 1 {
                    eprintln!("error: repetition {k} failed: {e:#}");
                }
                failed = Some(e);
            }
        }
    }
    println!("run directory: {}", dir.display());
    if unfinished || stop.load(Ordering::SeqCst) {
        println!(
            "unfinished: continue with `rlrt run --resume {}`",
            dir.display()
        );
    }
    match failed {
        Some(e) => Err(e.context(format!(
            "the run in {} failed; rows already written are kept",
            dir.display()
        ))),
        None => Ok(if unfinished {
            ExitCode::from(3)
        } else {
            ExitCode::SUCCESS
        }),
    }
}
