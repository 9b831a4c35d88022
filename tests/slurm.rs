//! `rlrt run --slurm`, `--sweep`, `rlrt status`, shared cached stages and writer locks, through
//! the real binary — and, where `sbatch` is on PATH, through a real Slurm (`.ci/run` starts a
//! single-node one with `tests/slurm-up.sh`). Without `sbatch` the Slurm tests skip with one
//! line, unless RLRT_REQUIRE_SLURM is set (CI), where they fail instead.

mod common;

use common::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Slurm tests one at a time: the node has few CPUs, and the shared-stage test wants two of its
/// own tasks to run at once.
static SLURM: Mutex<()> = Mutex::new(());

/// True when `sbatch` is on PATH; otherwise skips (one line) or, under RLRT_REQUIRE_SLURM,
/// fails.
fn have_slurm(test: &str) -> bool {
    let found = Command::new("sbatch").arg("--version").output().is_ok();
    if !found {
        assert!(
            std::env::var_os("RLRT_REQUIRE_SLURM").is_none(),
            "{test}: RLRT_REQUIRE_SLURM is set but sbatch is not on PATH (run tests/slurm-up.sh)"
        );
        eprintln!(
            "skipping {test}: sbatch is not on PATH (tests/slurm-up.sh starts a single-node Slurm)"
        );
    }
    found
}

fn scenario(name: &str) -> String {
    root()
        .join("scenarios")
        .join(name)
        .to_string_lossy()
        .into_owned()
}

/// A working directory and an artifact cache for one test.
struct Place {
    tmp: tempfile::TempDir,
}

impl Place {
    fn new() -> Place {
        Place {
            tmp: tempfile::tempdir().unwrap(),
        }
    }
    fn path(&self, p: &str) -> PathBuf {
        self.tmp.path().join(p)
    }
    fn cache(&self) -> PathBuf {
        self.path("cache")
    }
    fn rlrt(&self, args: &[&str]) -> std::process::Output {
        rlrt_with_cache(self.tmp.path(), &self.cache(), args)
    }
}

/// `rlrt ARGS`, asserting success; stdout.
fn ok(place: &Place, args: &[&str]) -> String {
    let o = place.rlrt(args);
    let (out, err) = text(&o);
    assert!(
        o.status.success(),
        "rlrt {args:?}\nstdout:\n{out}\nstderr:\n{err}"
    );
    out
}

/// The job id in `rlrt run --slurm`'s output.
fn job_id(stdout: &str) -> String {
    stdout
        .split_whitespace()
        .skip_while(|w| *w != "job")
        .nth(1)
        .unwrap_or_else(|| panic!("no job id in:\n{stdout}"))
        .to_string()
}

/// Waits until Slurm no longer lists job `id` (every array task ended).
fn wait_for_job(id: &str) {
    let start = Instant::now();
    loop {
        let o = Command::new("squeue")
            .args(["-h", "-j", id, "-o", "%T"])
            .output()
            .expect("squeue runs");
        if String::from_utf8_lossy(&o.stdout).trim().is_empty() {
            return;
        }
        assert!(
            start.elapsed() < Duration::from_secs(600),
            "job {id} still queued after 10 min:\n{}",
            String::from_utf8_lossy(&o.stdout)
        );
        std::thread::sleep(Duration::from_millis(500));
    }
}

/// `summary.json` of `rlrt report DIR` with what depends on the clock or the directory left out
/// (throughput, paths).
fn report(place: &Place, dir: &Path) -> serde_json::Value {
    let out = place.path(&format!(
        "report-{}",
        dir.file_name().unwrap().to_string_lossy()
    ));
    ok(
        place,
        &[
            "report",
            dir.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--no-strip",
        ],
    );
    let mut v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("inputs");
    for a in v["agents"].as_array_mut().unwrap() {
        let a = a.as_object_mut().unwrap();
        a.remove("throughput");
        a.remove("sources");
    }
    v
}

fn agent_names(summary: &serde_json::Value) -> Vec<String> {
    summary["agents"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["name"].as_str().unwrap().to_string())
        .collect()
}

const SMALL_DQN: [&str; 6] = [
    "--set",
    "stages.train.eval=Eval(every_episodes: 10, episodes: 3)",
    "--set",
    "stages.train.agent.warmup_steps=300",
    "--set",
    "stages.train.agent.hidden=[32, 32]",
];

fn run_args<'a>(scenario: &'a str, out: &'a str, rest: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec!["run", scenario, "--out", out];
    a.extend_from_slice(rest);
    a
}

#[test]
fn figure4_dry_run_prints_the_script_and_creates_nothing() {
    let place = Place::new();
    let out = place.path("fig4");
    let o = place.rlrt(&[
        "run",
        &scenario("figure4.ron"),
        "--reps",
        "25",
        "--slurm",
        "--dry-run",
        "--out",
        out.to_str().unwrap(),
        "--partition",
        "long",
        "--sbatch-arg=--account=proj42",
    ]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    for needle in [
        "#!/bin/bash\n",
        "#SBATCH --array=0-24\n",
        "#SBATCH --partition=long\n",
        "#SBATCH --account=proj42\n",
        "#SBATCH --signal=B:TERM@120\n",
        "#SBATCH --requeue\n",
        &format!("#SBATCH --output={}/slurm/logs/%A_%a.log\n", out.display()),
        "#    24  rep-24  (24)\n",
        &format!(
            "run --resume '{}' --task \"$SLURM_ARRAY_TASK_ID\"\n",
            out.display()
        ),
    ] {
        assert!(
            stdout.contains(needle),
            "script lacks {needle:?}:\n{stdout}"
        );
    }
    assert!(
        stderr.contains("nothing was created or submitted"),
        "{stderr}"
    );
    assert!(!out.exists(), "--dry-run created {}", out.display());
    assert!(!place.path("runs").exists());
}

#[test]
fn an_array_task_run_by_hand_records_its_memory_for_the_next_scripts_default() {
    let place = Place::new();
    let runs = place.path("runs");
    let dir = runs.join("first");
    let s = scenario("cartpole-random.ron");
    ok(
        &place,
        &run_args(&s, dir.to_str().unwrap(), &["--reps", "2"]),
    );
    // Repetition 1 again, alone, as an array task runs it.
    std::fs::remove_dir_all(dir.join("rep-1")).unwrap();
    let out = ok(
        &place,
        &["run", "--resume", dir.to_str().unwrap(), "--task", "1"],
    );
    assert!(out.contains("stage `train`"), "{out}");
    let record: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("rep-1/task.json")).unwrap()).unwrap();
    assert_eq!(record["state"], "done");
    assert_eq!(record["alone"], true);
    let peak = record["peak_rss_mib"]
        .as_u64()
        .expect("peak memory recorded");
    assert!(peak > 0);
    let o = place.rlrt(&[
        "run",
        &s,
        "--slurm",
        "--dry-run",
        "--out",
        place.path("second").to_str().unwrap(),
    ]);
    let (script, err) = text(&o);
    assert!(o.status.success(), "{err}");
    let mib = (peak as f64 * 1.25).ceil() as u64 + 256;
    assert!(
        script.contains(&format!("#SBATCH --mem={mib}M\n")),
        "expected --mem={mib}M from the peak {peak} MiB:\n{script}"
    );
    let o = place.rlrt(&["run", "--resume", dir.to_str().unwrap(), "--task", "2"]);
    assert_user_error(&o, &["--task 2", "has 2 task(s), numbered 0 to 1"]);
}

#[test]
fn a_second_writer_is_refused_naming_the_holder_and_status_sees_a_killed_one() {
    let place = Place::new();
    let dir = place.path("long");
    let s = scenario("cartpole-dqn.ron");
    let mut args = run_args(
        &s,
        dir.to_str().unwrap(),
        &["--set", "stages.train.budget=Steps(10000000)"],
    );
    args.extend_from_slice(&SMALL_DQN);
    let mut child = Command::new(env!("CARGO_BIN_EXE_rlrt"))
        .args(&args)
        .current_dir(place.tmp.path())
        .env("RLRT_CACHE", place.cache())
        .env("RLRT_PLUGIN_PATH", plugin_dir())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !dir.join("train/episodes.csv").exists() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the run did not start"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let pid = child.id().to_string();
    let o = place.rlrt(&["run", "--resume", dir.to_str().unwrap()]);
    assert_user_error(&o, &["is being run by pid", &pid, "refused"]);
    let status = ok(&place, &["status", dir.to_str().unwrap()]);
    assert!(
        status.contains("running") && status.contains(&pid),
        "{status}"
    );
    child.kill().unwrap();
    child.wait().unwrap();
    let status = ok(&place, &["status", dir.to_str().unwrap()]);
    assert!(
        status.contains("failed") && status.contains("without recording why"),
        "{status}"
    );
}

#[test]
fn a_local_two_by_two_sweep_gives_four_labelled_curves() {
    let place = Place::new();
    let dir = place.path("sweep");
    let s = scenario("cartpole-dqn.ron");
    let mut args = run_args(
        &s,
        dir.to_str().unwrap(),
        &[
            "--set",
            "stages.train.budget=Episodes(12)",
            "--sweep",
            "stages.train.agent.learning_rate=1e-3,5e-4",
            "--sweep",
            "stages.train.agent.batch_size=16,32",
            "--reps",
            "2",
        ],
    );
    args.extend_from_slice(&SMALL_DQN);
    let out = ok(&place, &args);
    assert!(
        out.contains("learning_rate=5e-4,batch_size=16/rep-1 (seed 1): stage `train`"),
        "{out}"
    );
    let ron =
        std::fs::read_to_string(dir.join("learning_rate=5e-4,batch_size=16/run.ron")).unwrap();
    assert!(
        ron.contains("learning_rate: 0.0005") && ron.contains("batch_size: 16"),
        "{ron}"
    );
    let status = ok(&place, &["status", dir.to_str().unwrap()]);
    assert!(status.contains("8 task(s): 8 done"), "{status}");
    let mut names = agent_names(&report(&place, &dir));
    names.sort();
    assert_eq!(
        names,
        [
            "learning_rate=1e-3,batch_size=16/train",
            "learning_rate=1e-3,batch_size=32/train",
            "learning_rate=5e-4,batch_size=16/train",
            "learning_rate=5e-4,batch_size=32/train",
        ]
    );
}

/// `built` lines of `cache.log` for stage `stage`.
fn built(cache: &Path, stage: &str) -> usize {
    events(cache, "built", stage)
}

/// `cache.log` lines of `event` for stage `stage` (`reused` lines name the stage's folder).
fn events(cache: &Path, event: &str, stage: &str) -> usize {
    let log = std::fs::read_to_string(cache.join("cache.log")).unwrap_or_default();
    log.lines()
        .filter(|l| {
            l.contains(&format!(" {event} "))
                && (l.ends_with(&format!("stage={stage}")) || l.ends_with(&format!("/{stage}")))
        })
        .count()
}

const SHARED: [&str; 4] = [
    "--set",
    "stages.random.budget=Episodes(3000)",
    "--set",
    "stages.dqn.budget=Episodes(5)",
];

/// Starts `rlrt ARGS` in `place` without waiting.
fn spawn(place: &Place, args: &[&str]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_rlrt"))
        .args(args)
        .current_dir(place.tmp.path())
        .env("RLRT_CACHE", place.cache())
        .env("RLRT_PLUGIN_PATH", plugin_dir())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn two_local_runs_that_share_a_stage_build_it_once() {
    let place = Place::new();
    let s = scenario("compare-cartpole.ron");
    let children: Vec<_> = ["a", "b"]
        .iter()
        .map(|name| {
            let out = place.path(name);
            let mut args = run_args(&s, out.to_str().unwrap(), &["--reps", "1"]);
            args.extend_from_slice(&SHARED);
            spawn(&place, &args)
        })
        .collect();
    for c in children {
        let o = c.wait_with_output().unwrap();
        assert!(o.status.success(), "{:?}", text(&o));
    }
    assert_eq!(built(&place.cache(), "random"), 1);
    assert_eq!(built(&place.cache(), "dqn"), 1);
    let rows = |run: &str| csv_without_time(&place.path(run).join("random/episodes.csv"));
    assert_eq!(rows("a"), rows("b"));
    assert_eq!(rows("a").len(), 3000);
    // The other run waited for the builder or found the stage stored: either way it reused it.
    assert_eq!(events(&place.cache(), "reused", "random"), 1);
}

#[test]
fn slurm_repetitions_report_as_the_same_run_done_here() {
    if !have_slurm("slurm_repetitions_report_as_the_same_run_done_here") {
        return;
    }
    let _one = SLURM.lock().unwrap_or_else(|e| e.into_inner());
    let place = Place::new();
    let s = scenario("cartpole-dqn.ron");
    let mut rest = vec!["--reps", "3", "--set", "stages.train.budget=Steps(3000)"];
    rest.extend_from_slice(&SMALL_DQN);
    let (here, there) = (place.path("here"), place.path("there"));
    ok(&place, &run_args(&s, here.to_str().unwrap(), &rest));
    let mut slurm_rest = rest.clone();
    slurm_rest.push("--slurm");
    let out = ok(&place, &run_args(&s, there.to_str().unwrap(), &slurm_rest));
    assert!(out.contains("3 array task(s) (0-2)"), "{out}");
    let job = job_id(&out);
    wait_for_job(&job);
    let status = ok(&place, &["status", there.to_str().unwrap()]);
    assert!(status.contains("3 task(s): 3 done"), "{status}");
    for k in 0..3 {
        assert!(status.contains(&format!("{job}_{k}")), "{status}");
        let log = there.join(format!("slurm/logs/{job}_{k}.log"));
        let log = std::fs::read_to_string(&log).unwrap();
        assert!(log.contains("budget reached: 3000 env steps"), "{log}");
    }
    assert_eq!(report(&place, &here), report(&place, &there));
}

#[test]
fn scancel_of_one_task_and_resume_slurm_lose_and_duplicate_no_rows() {
    if !have_slurm("scancel_of_one_task_and_resume_slurm_lose_and_duplicate_no_rows") {
        return;
    }
    let _one = SLURM.lock().unwrap_or_else(|e| e.into_inner());
    let place = Place::new();
    let s = scenario("cartpole-dqn.ron");
    let mut rest = vec![
        "--reps",
        "2",
        "--set",
        "stages.train.budget=Steps(15000)",
        "--set",
        "stages.train.checkpoint_every=5",
    ];
    rest.extend_from_slice(&SMALL_DQN);
    let (here, there) = (place.path("here"), place.path("there"));
    let mut slurm_rest = rest.clone();
    slurm_rest.push("--slurm");
    let job = job_id(&ok(
        &place,
        &run_args(&s, there.to_str().unwrap(), &slurm_rest),
    ));
    // Cancel task 1 once it has written some episodes.
    let csv = there.join("rep-1/train/episodes.csv");
    let start = Instant::now();
    while std::fs::read_to_string(&csv).map_or(0, |t| t.lines().count()) < 20 {
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "task 1 did not start"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let o = Command::new("scancel")
        .arg(format!("{job}_1"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{:?}", o);
    wait_for_job(&job);
    let status = ok(&place, &["status", there.to_str().unwrap()]);
    assert!(status.contains("1 done, 1 interrupted"), "{status}");
    let interrupted_rows = std::fs::read_to_string(&csv).unwrap().lines().count();

    let out = ok(
        &place,
        &["run", "--resume", there.to_str().unwrap(), "--slurm"],
    );
    assert!(out.contains("1 array task(s) (1)"), "{out}");
    let again = job_id(&out);
    assert!(std::fs::read_to_string(there.join("slurm/submit-2.sbatch"))
        .unwrap()
        .contains("#SBATCH --array=1\n"));
    wait_for_job(&again);
    let status = ok(&place, &["status", there.to_str().unwrap()]);
    assert!(status.contains("2 task(s): 2 done"), "{status}");
    assert!(status.contains(&format!("{again}_1")), "{status}");
    let out = ok(
        &place,
        &["run", "--resume", there.to_str().unwrap(), "--slurm"],
    );
    assert!(out.contains("nothing to resubmit"), "{out}");

    ok(&place, &run_args(&s, here.to_str().unwrap(), &rest));
    for k in 0..2 {
        let rel = format!("rep-{k}/train/episodes.csv");
        let (a, b) = (
            csv_without_time(&here.join(&rel)),
            csv_without_time(&there.join(&rel)),
        );
        assert_eq!(
            a, b,
            "{rel}: the resumed run differs from the uninterrupted one"
        );
    }
    assert!(csv_without_time(&csv).len() > interrupted_rows);
}

#[test]
fn a_slurm_two_by_two_sweep_gives_four_labelled_curves() {
    if !have_slurm("a_slurm_two_by_two_sweep_gives_four_labelled_curves") {
        return;
    }
    let _one = SLURM.lock().unwrap_or_else(|e| e.into_inner());
    let place = Place::new();
    let dir = place.path("sweep");
    let s = scenario("cartpole-dqn.ron");
    let mut rest = vec![
        "--set",
        "stages.train.budget=Episodes(10)",
        "--sweep",
        "stages.train.agent.learning_rate=1e-3,5e-4",
        "--sweep",
        "stages.train.agent.gamma=0.9,0.99",
        "--slurm",
    ];
    rest.extend_from_slice(&SMALL_DQN);
    let out = ok(&place, &run_args(&s, dir.to_str().unwrap(), &rest));
    assert!(out.contains("4 array task(s) (0-3)"), "{out}");
    wait_for_job(&job_id(&out));
    let status = ok(&place, &["status", dir.to_str().unwrap()]);
    assert!(status.contains("4 task(s): 4 done"), "{status}");
    assert!(
        status.contains("learning_rate=5e-4,gamma=0.9/rep-0"),
        "{status}"
    );
    let mut names = agent_names(&report(&place, &dir));
    names.sort();
    assert_eq!(
        names,
        [
            "learning_rate=1e-3,gamma=0.9/train",
            "learning_rate=1e-3,gamma=0.99/train",
            "learning_rate=5e-4,gamma=0.9/train",
            "learning_rate=5e-4,gamma=0.99/train",
        ]
    );
}

#[test]
fn slurm_tasks_that_share_a_stage_build_it_once() {
    if !have_slurm("slurm_tasks_that_share_a_stage_build_it_once") {
        return;
    }
    let _one = SLURM.lock().unwrap_or_else(|e| e.into_inner());
    let place = Place::new();
    let dir = place.path("shared");
    let s = scenario("compare-cartpole.ron");
    let mut rest = vec![
        "--reps",
        "1",
        "--sweep",
        "stages.dqn.agent.learning_rate=1e-3,5e-4",
        "--slurm",
    ];
    rest.extend_from_slice(&SHARED);
    let out = ok(&place, &run_args(&s, dir.to_str().unwrap(), &rest));
    wait_for_job(&job_id(&out));
    let status = ok(&place, &["status", dir.to_str().unwrap()]);
    assert!(status.contains("2 task(s): 2 done"), "{status}");
    // Both points have the `random` stage; the cache built it once, and built each `dqn`.
    assert_eq!(built(&place.cache(), "random"), 1);
    assert_eq!(built(&place.cache(), "dqn"), 2);
    assert_eq!(events(&place.cache(), "reused", "random"), 1);
    let rows = |p: &str| csv_without_time(&dir.join(p).join("random/episodes.csv"));
    assert_eq!(rows("learning_rate=1e-3"), rows("learning_rate=5e-4"));
}

#[test]
fn bad_sweeps_a_missing_sbatch_and_status_of_a_non_run_are_errors_with_the_fix() {
    let place = Place::new();
    let s = scenario("cartpole-random.ron");
    let o = place.rlrt(&["run", &s, "--sweep", "stages.train.budget"]);
    assert_user_error(&o, &["--sweep stages.train.budget", "expected PATH=V1,V2"]);
    let o = place.rlrt(&["run", &s, "--sweep", "stages.nosuch.budget=Episodes(1)"]);
    assert_user_error(&o, &["sweep point `budget=Episodes(1)`"]);
    let o = place.rlrt(&["status", place.path("nothing").to_str().unwrap()]);
    assert_user_error(&o, &["is not a run directory"]);

    let dir = place.path("kept");
    let o = Command::new(env!("CARGO_BIN_EXE_rlrt"))
        .args(["run", &s, "--slurm", "--out", dir.to_str().unwrap()])
        .current_dir(place.tmp.path())
        .env("PATH", place.path("no-bin"))
        .env("RLRT_CACHE", place.cache())
        .env("RLRT_PLUGIN_PATH", plugin_dir())
        .output()
        .unwrap();
    assert_user_error(
        &o,
        &[
            "running sbatch",
            "needs Slurm's `sbatch` on PATH",
            "tests/slurm-up.sh",
            &format!(
                "`rlrt run --resume {} --slurm` submits it again",
                dir.display()
            ),
        ],
    );
    assert!(dir.join("run.ron").exists() && dir.join("slurm/submit-1.sbatch").exists());
}

/// A stand-in `sbatch` in `place/bin`: it checks that the script parses (`bash -n`), runs it as
/// array task 0 (`SLURM_ARRAY_TASK_ID=0`), as Slurm would, appending everything it printed and
/// its exit status to `place/standin.log`, and prints a job id.
fn standin_sbatch(place: &Place) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let bin = place.path("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let sbatch = bin.join("sbatch");
    std::fs::write(
        &sbatch,
        r#"#!/bin/bash
script="${!#}"
bash -n "$script" >>"$STANDIN_LOG" 2>&1 || { echo "stand-in sbatch: $script does not parse" >&2; exit 1; }
SLURM_ARRAY_JOB_ID=4242 SLURM_ARRAY_TASK_ID=0 bash "$script" >>"$STANDIN_LOG" 2>&1
echo "exit=$?" >>"$STANDIN_LOG"
echo 4242
"#,
    )
    .unwrap();
    std::fs::set_permissions(&sbatch, std::fs::Permissions::from_mode(0o755)).unwrap();
    bin
}

/// `rlrt ARGS` in `place` with the stand-in `sbatch` first on PATH.
fn rlrt_standin(place: &Place, args: &[&str]) -> std::process::Output {
    let bin = standin_sbatch(place);
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    Command::new(env!("CARGO_BIN_EXE_rlrt"))
        .args(args)
        .current_dir(place.tmp.path())
        .env("PATH", path)
        .env("RLRT_CACHE", place.cache())
        .env("RLRT_PLUGIN_PATH", plugin_dir())
        .env("STANDIN_LOG", place.path("standin.log"))
        .output()
        .unwrap()
}

/// Every file under `dir` whose name starts with `PWNED`: what an injected `touch PWNED-…`
/// (run in `dir`, where the stand-in runs the script) would have made.
fn pwned(dir: &Path) -> Vec<PathBuf> {
    let mut found = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if e.file_name().to_string_lossy().starts_with("PWNED") {
            found.push(p.clone());
        }
        if e.file_type().unwrap().is_dir() {
            found.extend(pwned(&p));
        }
    }
    found
}

#[test]
fn a_newline_in_any_slurm_value_is_refused_before_anything_is_written_or_run() {
    let s = scenario("cartpole-random.ron");
    let cases: [(&[&str], &[&str]); 6] = [
        (
            &["--partition", "debug\ntouch PWNED-partition"],
            &[
                "--partition \"debug\\ntouch PWNED-partition\"",
                "control character '\\n'",
            ],
        ),
        (
            &["--mem", "1G\ntouch PWNED-mem"],
            &["--mem \"1G\\ntouch PWNED-mem\"", "control character"],
        ),
        (
            &["--time", "10\ntouch PWNED-time"],
            &["--time \"10\\ntouch PWNED-time\"", "control character"],
        ),
        (
            &["--sbatch-arg=--account=x\ntouch PWNED-arg"],
            &[
                "--sbatch-arg \"--account=x\\ntouch PWNED-arg\"",
                "control character",
            ],
        ),
        (
            &["--sweep", "stages.train.name=\"a\ntouch PWNED-sweep\""],
            &["--sweep", "PWNED-sweep", "control character '\\n'"],
        ),
        (
            &[],
            &[
                "--out",
                "\\ntouch PWNED-out",
                "control character",
                "choose a folder name",
            ],
        ),
    ];
    for (extra, needles) in cases {
        let place = Place::new();
        let out = if extra.is_empty() {
            "run\ntouch PWNED-out".to_string()
        } else {
            "run".to_string()
        };
        let mut args = vec!["run", s.as_str(), "--slurm", "--out", out.as_str()];
        args.extend_from_slice(extra);
        let o = rlrt_standin(&place, &args);
        assert_user_error(&o, needles);
        assert_eq!(pwned(place.tmp.path()), Vec::<PathBuf>::new(), "{extra:?}");
        assert!(
            !place.path("standin.log").exists(),
            "{extra:?}: sbatch was called"
        );
        assert!(
            !place.path(&out).exists(),
            "{extra:?}: the run directory was created"
        );
    }
}

#[test]
fn shell_and_sbatch_metacharacters_in_slurm_options_are_refused_by_slurms_grammar() {
    let s = scenario("cartpole-random.ron");
    let cases: [(&[&str], &[&str]); 9] = [
        (
            &["--partition", "debug;touch PWNED"],
            &[
                "--partition \"debug;touch PWNED\" is not a partition name",
                "sinfo",
            ],
        ),
        (
            &["--partition", "de'bug"],
            &["--partition \"de'bug\" is not a partition name"],
        ),
        (
            &["--mem", "$(touch PWNED)"],
            &[
                "--mem \"$(touch PWNED)\" is not a Slurm memory size",
                "e.g. --mem 4G",
            ],
        ),
        (
            &["--mem", "4GB"],
            &["--mem \"4GB\" is not a Slurm memory size"],
        ),
        (
            &["--time", "`touch PWNED`"],
            &[
                "--time \"`touch PWNED`\" is not a Slurm time limit",
                "HH:MM:SS",
                "UNLIMITED",
            ],
        ),
        (
            &["--time", "4h"],
            &["--time \"4h\" is not a Slurm time limit"],
        ),
        (
            &["--sbatch-arg=--account=\"x\""],
            &[
                "--sbatch-arg \"--account=\\\"x\\\"\"",
                "the value holds '\"'",
                "one long option per --sbatch-arg",
            ],
        ),
        (
            &["--sbatch-arg=--account=p --wrap=touch"],
            &["the value holds ' '"],
        ),
        (
            &["--sbatch-arg=--array=0-99"],
            &["rlrt writes `--array` itself"],
        ),
    ];
    for (extra, needles) in cases {
        let place = Place::new();
        let mut args = vec!["run", s.as_str(), "--slurm", "--out", "run"];
        args.extend_from_slice(extra);
        let o = rlrt_standin(&place, &args);
        assert_user_error(&o, needles);
        assert!(
            !place.path("standin.log").exists(),
            "{extra:?}: sbatch was called"
        );
        assert!(
            !place.path("run").exists(),
            "{extra:?}: the run directory was created"
        );
    }
    let place = Place::new();
    let o = rlrt_standin(&place, &["run", &s, "--slurm", "--cpus-per-task", "0"]);
    assert_user_error(&o, &["--cpus-per-task 0", "at least one CPU"]);
}

#[test]
fn metacharacters_in_the_run_directory_and_a_sweep_value_are_quoted_and_never_run() {
    let place = Place::new();
    let s = scenario("cartpole-random.ron");
    let out = place.path("r a;touch PWNED-1;$(touch PWNED-2)`touch PWNED-3`'q\"&&touch PWNED-4");
    let stage = "t;touch PWNED-5;$(touch PWNED-6)`touch PWNED-7`'";
    let sweep = format!("stages.train.name=\"{stage}\"");
    let o = rlrt_standin(
        &place,
        &[
            "run",
            &s,
            "--out",
            out.to_str().unwrap(),
            "--set",
            "stages.train.budget=Episodes(3)",
            "--sweep",
            &sweep,
            "--slurm",
            "--partition",
            "debug",
            "--mem",
            "1G",
            "--time",
            "0-00:10",
            "--sbatch-arg=--account=proj42",
        ],
    );
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("submitted Slurm job 4242"), "{stdout}");
    let log = std::fs::read_to_string(place.path("standin.log")).unwrap();
    assert!(log.ends_with("exit=0\n"), "the array task failed:\n{log}");
    assert_eq!(pwned(place.tmp.path()), Vec::<PathBuf>::new(), "{log}");
    // The array task read the quoted run directory exactly and ran the point's stage.
    let point = out.join(format!("name=\"{stage}\""));
    let status: serde_json::Value =
        serde_json::from_slice(&std::fs::read(point.join(stage).join("status.json")).unwrap())
            .unwrap();
    assert_eq!(status["completed"], true, "{status}");
    let script = std::fs::read_to_string(out.join("slurm/submit-1.sbatch")).unwrap();
    let quoted = format!("'{}'", out.display().to_string().replace('\'', r"'\''"));
    assert!(
        script.contains(&format!(" run --resume {quoted} --task ")),
        "{script}"
    );
}

#[test]
fn a_run_directory_full_of_metacharacters_reaches_real_slurm_literally() {
    if !have_slurm("a_run_directory_full_of_metacharacters_reaches_real_slurm_literally") {
        return;
    }
    let _one = SLURM.lock().unwrap_or_else(|e| e.into_inner());
    let place = Place::new();
    let s = scenario("cartpole-random.ron");
    let out = place.path("r a;touch PWNED-1;$(touch PWNED-2)`touch PWNED-3`'q\"#x");
    let out_s = out.to_str().unwrap();
    let stdout = ok(
        &place,
        &run_args(
            &s,
            out_s,
            &["--set", "stages.train.budget=Episodes(3)", "--slurm"],
        ),
    );
    let job = job_id(&stdout);
    wait_for_job(&job);
    // sbatch read --chdir and --output literally: the log is where the quoted line says.
    let log = std::fs::read_to_string(out.join(format!("slurm/logs/{job}_0.log"))).unwrap();
    assert!(log.contains("stage `train`"), "{log}");
    let status = ok(&place, &["status", out_s]);
    assert!(status.contains("1 task(s): 1 done"), "{status}");
    assert_eq!(pwned(place.tmp.path()), Vec::<PathBuf>::new());
}
