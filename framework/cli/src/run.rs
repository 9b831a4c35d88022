//! `rlrt run` and `rlrt check`.
//!
//! `rlrt run` creates the run directory (with `--sweep`, one folder per sweep point) and then
//! either runs its tasks here, several at a time, or with `--slurm` submits them as a Slurm job
//! array; `--resume RUN_DIR --task K` is what an array task runs.

use crate::opened_run::{open_run, OpenRun};
use crate::plan::{Plan, Task, SWEEP_FILE};
use crate::progress::Bars;
use crate::slurm::{self, SlurmArgs};
use crate::sweep;
use anyhow::{Context, Result};
use clap::Args;
use rlrt_host::lock::Lock;
use rlrt_host::runner::{RunOptions, StageStatus};
use rlrt_host::session::Session;
use rlrt_host::{cache, estimate, rundir, session};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Arguments of `rlrt run`.
#[derive(Args)]
#[command(
    after_help = "Examples:\n  rlrt run scenarios/cartpole-random.ron\n  rlrt run scenarios/cartpole-dqn.ron --seed 3 --set stages.train.budget=Steps(20000)\n  rlrt run --resume runs/cartpole-dqn-20261212-101500\n  rlrt run scenarios/figure4.ron --reps 25 --slurm --time 12:00:00 --mem 8G\n  rlrt run scenarios/lpsa.ron --sweep stages.ground.shaper.omega=0.0025,0.025 --reps 5 --slurm\n  rlrt run --resume runs/figure4-20261212-101500 --slurm\n\nCtrl-C (or SIGTERM) finishes the current episode, writes a checkpoint and exits; a second one exits at once."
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
    #[arg(long, conflicts_with = "slurm")]
    jobs: Option<usize>,
    /// Recompute every stage instead of reusing completed ones from the artifact cache
    /// ($RLRT_CACHE, default runs/.cache); what it computes is still stored there.
    #[arg(long)]
    fresh: bool,
    /// Continue the unfinished run in this directory from its last checkpoints.
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["scenario", "seed", "sets", "reps", "out", "sweeps"])]
    resume: Option<PathBuf>,
    /// Sweep a scenario value: `PATH=V1,V2,...` (paths as in --set). Repeatable: the grid of
    /// every given value, each point run with every repetition into RUN_DIR/<label>/, labelled
    /// `NAME=V` by the path's last segment (e.g. `omega=0.025`).
    #[arg(long = "sweep", value_name = "PATH=V1,V2,...")]
    sweeps: Vec<String>,
    /// Run only task K of the run directory given with --resume (repetition k of sweep point p
    /// is task p × repetitions + k): what each Slurm array task runs.
    #[arg(long, value_name = "K", requires = "resume", conflicts_with_all = ["slurm", "jobs"])]
    task: Option<usize>,
    /// With --resume: continue from a checkpoint whose `runner.json` carries no checksum (the
    /// older, unsealed form), unverified. Without it such a checkpoint is refused.
    #[arg(long, requires = "resume")]
    accept_unverified: bool,
    #[command(flatten)]
    slurm: SlurmArgs,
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

/// The most repetitions a run may have: each is a folder of its own and a task of the task list,
/// which is made in memory before the first task runs; 100 000 repetitions of even the smallest
/// scenario are days of computing, far past any statistical need.
pub const MAX_REPS: u64 = 100_000;

/// Refuses more than [`MAX_REPS`] repetitions, naming where the number came from.
fn check_reps(reps: u64, given: bool) -> Result<()> {
    anyhow::ensure!(
        reps <= MAX_REPS,
        "{} {reps}: rlrt runs at most {MAX_REPS} repetitions (each is a folder and a task, all listed before the first runs); give fewer, e.g. --reps 25, and split a larger study into several runs",
        if given { "--reps" } else { "the scenario's `repetitions:`" }
    );
    Ok(())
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
    check_reps(s.scenario.repetitions, args.reps.is_some())?;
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

/// The lock a local `rlrt run` holds on its run directory while it runs it.
const RUN_LOCK: &str = ".run.lock";

/// A new run from the command line, not yet written: its directory, base session and points.
fn prepare(args: &RunArgs) -> Result<(OpenRun, Session)> {
    let path = args.scenario.as_ref().expect("clap requires a scenario");
    let configure = |sets: &[String]| -> Result<Session> {
        let mut s = session::open(path, sets)?;
        if let Some(seed) = args.seed {
            s.scenario.seed = seed;
        }
        if let Some(reps) = args.reps {
            anyhow::ensure!(reps >= 1, "--reps must be at least 1");
            s.scenario.repetitions = reps;
        }
        check_reps(s.scenario.repetitions, args.reps.is_some())?;
        s.scenario.check_seeds().map_err(anyhow::Error::msg)?;
        Ok(s)
    };
    let base = configure(&args.sets)?;
    let name = base.scenario.display_name(path);
    if let Some(out) = &args.out {
        slurm::refuse_control(
            "--out",
            &out.to_string_lossy(),
            "choose a folder name without control characters",
        )?;
    }
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| rundir::default_dir(Path::new("runs"), &name));
    let sweep = if args.sweeps.is_empty() {
        None
    } else {
        let axes = args
            .sweeps
            .iter()
            .map(|a| sweep::parse_axis(a))
            .collect::<Result<Vec<_>>>()?;
        let points = sweep::grid(&axes)?;
        let tasks = (points.len() as u64).saturating_mul(base.scenario.repetitions);
        anyhow::ensure!(
            tasks <= MAX_REPS,
            "--sweep with {} point(s) x {} repetition(s) is {tasks} tasks; rlrt runs at most {MAX_REPS} in one run directory: sweep fewer values or give fewer --reps",
            points.len(),
            base.scenario.repetitions
        );
        Some(crate::plan::SweepFile { axes, points })
    };
    let points = match &sweep {
        None => vec![configure(&args.sets)?],
        Some(s) => s
            .points
            .iter()
            .map(|p| {
                let sets: Vec<String> = args.sets.iter().chain(&p.sets).cloned().collect();
                let point = configure(&sets)
                    .with_context(|| format!("sweep point `{}`", p.label))?;
                anyhow::ensure!(
                    point.scenario.repetitions == base.scenario.repetitions
                        && point.scenario.seed == base.scenario.seed,
                    "sweep point `{}` changes the seed or the repetitions; sweep other values (every point runs the same seeds), and give --seed/--reps instead",
                    p.label
                );
                Ok(point)
            })
            .collect::<Result<_>>()?,
    };
    let plan = Plan {
        dir,
        sweep,
        reps: base.scenario.repetitions,
        seed: base.scenario.seed,
    };
    let scenario_file = std::fs::canonicalize(path)?;
    Ok((
        OpenRun {
            plan,
            points,
            name,
            scenario_file,
        },
        base,
    ))
}

/// Writes a prepared run's directory: `run.ron`, `meta.json`, and with a sweep `sweep.json`
/// and each point's `run.ron` and `meta.json`. Refuses a directory that holds anything. The
/// directory's run lock is held from before the first check to the last file written, so of two
/// runs started into one `--out` exactly one writes it, and the other is told it holds a run.
fn create(run: &OpenRun, base: &Session) -> Result<()> {
    let dir = &run.plan.dir;
    let already = || {
        anyhow::anyhow!(
            "{} already holds a run: use `rlrt run --resume {}` to continue it, or another --out",
            dir.display(),
            dir.display()
        )
    };
    anyhow::ensure!(!dir.join("run.ron").exists(), already());
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let _creating = match Lock::try_acquire(&dir.join(RUN_LOCK))? {
        Ok(lock) => lock,
        Err(holder) => anyhow::bail!(
            "{} already holds a run, which {} is creating or running: use `rlrt run --resume {}` to continue it once that ends, or another --out",
            dir.display(),
            holder.map_or("another process".into(), |h| h.to_string()),
            dir.display()
        ),
    };
    anyhow::ensure!(!dir.join("run.ron").exists(), already());
    let occupied = std::fs::read_dir(dir)
        .map(|d| d.flatten().any(|e| e.file_name() != RUN_LOCK))
        .unwrap_or(false);
    anyhow::ensure!(
        !occupied,
        "{} already exists and is not empty; a run writes into a folder of its own: choose another --out",
        dir.display()
    );
    // `run.ron` is written after `meta.json`, and the top one last: a run directory holds a run
    // once its top `run.ron` exists, and a write that fails before (a full disk) is undone.
    let write = |dir: &Path, s: &Session| -> Result<()> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let mut meta = rundir::meta_json(s.scenario.seed, &run.scenario_file, &s.plugins);
        // The path networks of `precision: Bf16` run on here (a function of the CPU and
        // RLRT_NN_ISA only, so the plugins' copies of rlrt-nn choose the same).
        meta["nn_bf16_isa"] = match rlrt_nn::bf16::path_for(rlrt_nn::Precision::Bf16) {
            Ok(isa) => isa.name().into(),
            Err(e) => format!("error: {e}").into(),
        };
        meta["rlrt_nn_isa"] = std::env::var(rlrt_nn::bf16::ISA_ENV).ok().into();
        rundir::write_atomic(&dir.join("meta.json"), &serde_json::to_vec_pretty(&meta)?)?;
        rundir::write_atomic(&dir.join("run.ron"), s.scenario.to_ron()?.as_bytes())
    };
    let written = (|| -> Result<()> {
        if let Some(sweep) = &run.plan.sweep {
            rundir::write_atomic(&dir.join(SWEEP_FILE), &serde_json::to_vec_pretty(sweep)?)?;
            for (p, s) in run.points.iter().enumerate() {
                write(&run.plan.point_dir(p), s)?;
            }
        }
        write(dir, base)
    })();
    if let Err(e) = written {
        // The folder held nothing but the lock before: take out what was written.
        let undone = std::fs::read_dir(dir).map(|entries| {
            for e in entries.flatten().filter(|e| e.file_name() != RUN_LOCK) {
                let path = e.path();
                let _ = match e.file_type() {
                    Ok(t) if t.is_dir() => std::fs::remove_dir_all(&path),
                    _ => std::fs::remove_file(&path),
                };
            }
        });
        return Err(e.context(format!(
            "creating the run in {} failed{}: fix the cause (a full disk?) and run the same command again",
            dir.display(),
            if undone.is_ok() { "; nothing of it was kept" } else { "" }
        )));
    }
    Ok(())
}

/// `rlrt run`.
pub fn run(args: RunArgs) -> Result<ExitCode> {
    let stop: &'static AtomicBool = Box::leak(Box::new(AtomicBool::new(false)));
    install_ctrl_c(stop);

    // clap's `requires` does not hold these to --resume: say so instead of ignoring them.
    if args.resume.is_none() {
        if let Some(k) = args.task {
            anyhow::bail!("--task {k} needs --resume RUN_DIR: it runs task {k} of an existing run directory (what a Slurm array task runs), e.g. `rlrt run --resume runs/x --task {k}`")
        }
        anyhow::ensure!(
            !args.accept_unverified,
            "--accept-unverified needs --resume RUN_DIR: it lets a resume continue from an unsealed checkpoint, and a new run has none"
        );
    }
    if let (Some(dir), Some(k)) = (&args.resume, args.task) {
        return run_array_task(dir, k, args.fresh, args.accept_unverified, stop);
    }
    // Before anything is created: every value the Slurm script would hold.
    if args.slurm.slurm {
        args.slurm.validate()?;
    }
    let run = match &args.resume {
        Some(dir) => open_run(dir)?,
        None => {
            let (run, base) = prepare(&args)?;
            if !args.slurm.dry_run {
                create(&run, &base)?;
            }
            run
        }
    };
    if args.slurm.slurm {
        return submit(&run, &args.slurm, args.resume.is_some(), args.fresh);
    }
    run_here(&run, args.jobs, args.fresh, args.accept_unverified, stop)
}

/// The artifact cache of a run (`--fresh`: one that only stores).
fn open_cache(run: &OpenRun, fresh: bool) -> Result<cache::Cache> {
    let cache = cache::Cache::new(cache::default_dir(), &run.points[0].plugins)?;
    Ok(if fresh { cache.store_only() } else { cache })
}

/// Prints each stage's outcome, prefixed with the task when the run has several.
fn print_statuses(run: &OpenRun, task: &Task, statuses: &[StageStatus]) {
    for s in statuses {
        println!(
            "{}stage `{}`: {} ({} episodes, {} env steps, {:.1} s)",
            task_prefix(run, task),
            s.stage,
            s.stopped,
            s.episodes,
            s.env_steps,
            s.wall_time_s
        );
    }
}

/// `rep 3 (seed 3): `, `omega=0.025/rep-3 (seed 3): `, or nothing for a single task.
fn task_prefix(run: &OpenRun, task: &Task) -> String {
    match (&run.plan.sweep, run.plan.reps) {
        (None, 1) => String::new(),
        (None, _) => format!("rep {} (seed {}): ", task.rep, task.seed),
        (Some(_), _) => format!("{} (seed {}): ", task.label, task.seed),
    }
}

/// Runs the run directory's unfinished tasks in this process, `jobs` at a time.
fn run_here(
    run: &OpenRun,
    jobs: Option<usize>,
    fresh: bool,
    accept_unverified: bool,
    stop: &'static AtomicBool,
) -> Result<ExitCode> {
    let dir = &run.plan.dir;
    let _run_lock = lock_run(dir)?;
    let mut tasks = run.plan.tasks();
    leave_queued_to_slurm(run, &mut tasks)?;
    refuse_second_writers(dir, &tasks)?;
    let jobs = jobs.unwrap_or(cores()).clamp(1, tasks.len().max(1));
    tracing::info!("run directory: {}", dir.display());
    eprint!(
        "{}",
        estimate::estimate(
            &run.points[0].scenario,
            run.points[0].registry,
            Path::new(RUNS_ROOT),
            jobs as u64
        )
        .render()
    );
    if tasks.len() > 1 {
        tracing::info!("{} tasks, {jobs} at a time", tasks.len());
    }
    let cache = open_cache(run, fresh)?;
    let results = run_tasks(run, &tasks, jobs, &cache, accept_unverified, stop);
    report_results(run, tasks.len(), results, stop)
}

/// Takes the run's lock, or says who holds it: one `rlrt run` of a run directory at a time.
fn lock_run(dir: &Path) -> Result<Lock> {
    match Lock::try_acquire_within(&dir.join(RUN_LOCK), crate::task::PATIENCE)? {
        Ok(lock) => Ok(lock),
        Err(holder) => anyhow::bail!(
            "{} is being run by {}: a second `rlrt run --resume` of a live run is refused. Wait for it to finish, or stop it (Ctrl-C, or kill that pid) and resume then",
            dir.display(),
            holder.map_or("another process".into(), |h| h.to_string())
        ),
    }
}

/// Drops from `tasks` those that wait in Slurm's queue (with a warning), where the run was
/// submitted to Slurm and the queue can be read.
fn leave_queued_to_slurm(run: &OpenRun, tasks: &mut Vec<Task>) -> Result<()> {
    if slurm::submissions(&run.plan.dir)?.is_empty() {
        return Ok(());
    }
    let Ok(queue) = slurm::queue() else {
        return Ok(());
    };
    let views = crate::status::views(run, Some(&queue))?;
    let live: Vec<usize> = views
        .iter()
        .filter(|v| matches!(v.state, crate::status::State::Queued))
        .map(|v| v.task.id)
        .collect();
    if !live.is_empty() {
        eprintln!(
            "warning: task(s) {} wait in Slurm's queue; they are left to Slurm",
            slurm::array_spec(&live)
        );
        tasks.retain(|t| !live.contains(&t.id));
    }
    Ok(())
}

/// Refuses to run when another process writes one of `tasks` (of run directory `dir`).
fn refuse_second_writers(dir: &Path, tasks: &[Task]) -> Result<()> {
    for t in tasks {
        if let Some(holder) = Lock::holder(&t.dir.join(crate::task::WRITER_LOCK))? {
            anyhow::bail!(
                "{} ({}) is being written by {holder}: a second writer is refused. Wait for it (`rlrt status {}`), or stop that process first",
                t.dir.display(),
                t.label,
                dir.display()
            );
        }
    }
    Ok(())
}

/// The outcome of each task that was run, in the order they finished.
type TaskResults = Vec<(Task, Result<Vec<StageStatus>>)>;

/// Runs `tasks` on `jobs` threads, each taking the next task until none is left or `stop`
/// is set.
fn run_tasks(
    run: &OpenRun,
    tasks: &[Task],
    jobs: usize,
    cache: &cache::Cache,
    accept_unverified: bool,
    stop: &AtomicBool,
) -> TaskResults {
    let next = AtomicUsize::new(0);
    let results: std::sync::Mutex<TaskResults> = Default::default();
    let alone = tasks.len() == 1;
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= tasks.len() || stop.load(Ordering::SeqCst) {
                    break;
                }
                let task = &tasks[i];
                let bars = Bars::new(&task_prefix(run, task));
                let opts = RunOptions {
                    stop,
                    events: &bars,
                    cache: Some(cache),
                    accept_unverified,
                };
                let r = crate::task::run(
                    task,
                    &run.points[task.point].scenario,
                    &run.name,
                    &opts,
                    alone,
                );
                results.lock().unwrap().push((task.clone(), r));
            });
        }
    });
    results.into_inner().unwrap()
}

/// Prints the outcome of each of the `planned` tasks that ran and where the run directory is;
/// exit code 3 when some stage is unfinished, the error of the last task that failed if any
/// failed.
fn report_results(
    run: &OpenRun,
    planned: usize,
    mut results: TaskResults,
    stop: &AtomicBool,
) -> Result<ExitCode> {
    let dir = &run.plan.dir;
    results.sort_by_key(|(t, _)| t.id);
    let mut failed = None;
    let mut unfinished = results.len() < planned;
    for (task, r) in results {
        match r {
            Ok(statuses) => {
                unfinished |= statuses.iter().any(|s| !s.completed);
                print_statuses(run, &task, &statuses);
            }
            Err(e) => {
                if planned > 1 {
                    eprintln!("error: {} failed: {e:#}", task.label);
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

/// `rlrt run --resume RUN_DIR --task K`: one task, in this process alone (a Slurm array task).
fn run_array_task(
    dir: &Path,
    k: usize,
    fresh: bool,
    accept_unverified: bool,
    stop: &'static AtomicBool,
) -> Result<ExitCode> {
    let run = open_run(dir)?;
    let tasks = run.plan.tasks();
    let task = tasks.get(k).with_context(|| {
        format!(
            "--task {k}: {} has {} task(s), numbered 0 to {}",
            dir.display(),
            tasks.len(),
            tasks.len() - 1
        )
    })?;
    if let Some(job) = crate::task::slurm_job() {
        tracing::info!(
            "Slurm array task {job}: {} in {}",
            task.label,
            task.dir.display()
        );
    }
    let cache = open_cache(&run, fresh)?;
    let bars = Bars::new(&task_prefix(&run, task));
    let opts = RunOptions {
        stop,
        events: &bars,
        cache: Some(&cache),
        accept_unverified,
    };
    let statuses = crate::task::run(
        task,
        &run.points[task.point].scenario,
        &run.name,
        &opts,
        true,
    )
    .with_context(|| format!("task {k} ({}) of {}", task.label, dir.display()))?;
    print_statuses(&run, task, &statuses);
    Ok(if statuses.iter().all(|s| s.completed) {
        ExitCode::SUCCESS
    } else {
        println!(
            "unfinished: continue with `rlrt run --resume {} --slurm`",
            dir.display()
        );
        ExitCode::from(3)
    })
}

/// The peak memory of earlier array tasks of scenario `name` under `runs` (MiB), with how many
/// recorded one.
fn measured_memory(runs: &Path, name: &str) -> Option<(u64, usize)> {
    fn walk(dir: &Path, depth: usize, name: &str, found: &mut Vec<u64>) {
        if let Some(r) = crate::task::TaskRecord::read(dir) {
            if r.scenario == name && r.alone && r.state == "done" {
                found.extend(r.peak_rss_mib);
            }
        }
        if depth == 0 {
            return;
        }
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let is_hidden = e.file_name().to_string_lossy().starts_with('.');
            if !is_hidden && e.file_type().is_ok_and(|t| t.is_dir()) {
                walk(&e.path(), depth - 1, name, found);
            }
        }
    }
    let mut found = Vec::new();
    walk(runs, 3, name, &mut found);
    Some((*found.iter().max()?, found.len()))
}

/// `rlrt run --slurm`: writes the job-array script and submits it (prints it with --dry-run).
/// On resume it submits the tasks that are neither done nor running nor queued.
fn submit(run: &OpenRun, args: &SlurmArgs, resume: bool, fresh: bool) -> Result<ExitCode> {
    let dir = &run.plan.dir;
    let mut tasks = run.plan.tasks();
    if resume {
        tasks = tasks_to_resubmit(run, tasks)?;
        if tasks.is_empty() {
            println!(
                "nothing to resubmit: every task of {} is done, running or queued (`rlrt status {}`)",
                dir.display(),
                dir.display()
            );
            return Ok(ExitCode::SUCCESS);
        }
    }
    let (text, ids) = job_script(run, &tasks, args, fresh)?;
    if args.dry_run {
        eprintln!(
            "dry run: nothing was created or submitted; without --dry-run, rlrt creates {} and submits this script",
            dir.display()
        );
        print!("{text}");
        return Ok(ExitCode::SUCCESS);
    }
    let sub = slurm::submit(dir, &text, &ids).with_context(|| {
        format!(
            "submitting {}; the run directory is kept: `rlrt run --resume {} --slurm` submits it again, `rlrt run --resume {}` runs it here",
            dir.display(),
            dir.display(),
            dir.display()
        )
    })?;
    println!(
        "submitted Slurm job {} — {} array task(s) ({}), script {}",
        sub.job_id,
        ids.len(),
        slurm::array_spec(&ids),
        dir.join(&sub.script).display()
    );
    println!("run directory: {}", dir.display());
    println!("watch it with `rlrt status {}`", dir.display());
    Ok(ExitCode::SUCCESS)
}

/// Of `tasks`, those a resubmission runs: neither done nor running nor queued. Refused while
/// the run is being run here.
fn tasks_to_resubmit(run: &OpenRun, mut tasks: Vec<Task>) -> Result<Vec<Task>> {
    let dir = &run.plan.dir;
    if let Some(holder) = Lock::holder(&dir.join(RUN_LOCK))? {
        anyhow::bail!(
            "{} is being run here by {holder}: stop it before resubmitting it to Slurm",
            dir.display()
        );
    }
    let queue = if slurm::submissions(dir)?.is_empty() {
        None
    } else {
        Some(slurm::queue()?)
    };
    let views = crate::status::views(run, queue.as_ref())?;
    let keep: Vec<usize> = views
        .iter()
        .filter(|v| v.state.resumable())
        .map(|v| v.task.id)
        .collect();
    tasks.retain(|t| keep.contains(&t.id));
    Ok(tasks)
}

/// The job-array script that runs `tasks` of `run`, and the ids of the tasks it runs. The
/// script names every path absolutely: tasks start wherever Slurm starts them.
fn job_script(
    run: &OpenRun,
    tasks: &[Task],
    args: &SlurmArgs,
    fresh: bool,
) -> Result<(String, Vec<usize>)> {
    let point = &run.points[0];
    let mem = memory_request(run);
    let time = time_request(point);
    let plugin_path = plugin_path(point)?;
    let plan = Plan {
        dir: absolute(&run.plan.dir)?,
        ..run.plan.clone()
    };
    let tasks: Vec<Task> = plan
        .tasks()
        .into_iter()
        .filter(|t| tasks.iter().any(|u| u.id == t.id))
        .collect();
    let input = slurm::ScriptInput {
        plan: &plan,
        tasks: &tasks,
        name: &run.name,
        exe: std::env::current_exe()
            .and_then(std::fs::canonicalize)
            .context("finding the rlrt executable")?,
        cache: absolute(&cache::default_dir())?,
        plugin_path,
        cwd: std::env::current_dir()?,
        args,
        mem,
        time,
        fresh,
    };
    let text = slurm::script(&input)?;
    Ok((text, tasks.iter().map(|t| t.id).collect()))
}

/// `p` as an absolute path.
fn absolute(p: &Path) -> Result<PathBuf> {
    std::path::absolute(p).with_context(|| format!("resolving {}", p.display()))
}

/// The memory to ask Slurm for: the peak of earlier array tasks of the scenario, +25 % +
/// 256 MiB; none without such tasks.
fn memory_request(run: &OpenRun) -> Option<slurm::Measured> {
    measured_memory(Path::new(RUNS_ROOT), &run.name).map(|(peak, n)| {
        let mib = (peak as f64 * 1.25).ceil() as u64 + 256;
        slurm::Measured {
            value: format!("{mib}M"),
            why: format!(
                "the peak of {n} earlier array task(s) of `{}` was {peak} MiB; +25 % + 256 MiB",
                run.name
            ),
        }
    })
}

/// The time to ask Slurm for: the estimate per repetition from earlier runs, x1.5 + 10
/// minutes; none where some stage has no estimate.
fn time_request(point: &Session) -> Option<slurm::Measured> {
    let est = estimate::estimate(&point.scenario, point.registry, Path::new(RUNS_ROOT), 1);
    est.unknown().is_empty().then(|| {
        let per = est.per_repetition();
        slurm::Measured {
            value: slurm::slurm_time(per * 1.5 + 600.0),
            why: format!(
                "earlier runs give {} per repetition (`rlrt check`); x1.5 + 10 min",
                estimate::duration(per)
            ),
        }
    })
}

/// The absolute directories of the point's plugin files, each once.
fn plugin_path(point: &Session) -> Result<Vec<PathBuf>> {
    let mut plugin_path: Vec<PathBuf> = Vec::new();
    for p in &point.plugins {
        if let Some(parent) = p.file.parent() {
            let abs = absolute(parent)?;
            if !plugin_path.contains(&abs) {
                plugin_path.push(abs);
            }
        }
    }
    Ok(plugin_path)
}
