//! Helpers for the integration tests: run the real `rlrt` binary, which loads the real plugin
//! libraries (built by `cargo test` as dev-dependencies, found in the executable's `deps/`).

#![allow(dead_code)]

pub mod mutation;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The workspace root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Where `cargo test` puts the plugin libraries it builds (the test binary's own directory).
pub fn plugin_dir() -> PathBuf {
    std::env::current_exe()
        .unwrap()
        .parent()
        .unwrap()
        .to_path_buf()
}

/// Runs `rlrt ARGS` in the workspace root.
pub fn rlrt(args: &[&str]) -> Output {
    rlrt_in(&root(), args)
}

/// Runs `rlrt ARGS` in `dir`, with an artifact cache of its own (so no run reuses another's
/// stages unless a test asks for it with [`rlrt_with_cache`]).
pub fn rlrt_in(dir: &Path, args: &[&str]) -> Output {
    let cache = tempfile::tempdir().unwrap();
    rlrt_with_cache(dir, cache.path(), args)
}

/// Runs `rlrt ARGS` in `dir` with the artifact cache in `cache`.
pub fn rlrt_with_cache(dir: &Path, cache: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rlrt"))
        .args(args)
        .current_dir(dir)
        .env("RLRT_CACHE", cache)
        .env("RUST_LOG", "info")
        .env("RLRT_PLUGIN_PATH", plugin_dir())
        .output()
        .expect("rlrt runs")
}

/// stdout and stderr as text.
pub fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Asserts a user error: non-zero exit, no panic backtrace, and stderr containing every needle.
pub fn assert_user_error(o: &Output, needles: &[&str]) {
    let (out, err) = text(o);
    assert!(
        !o.status.success(),
        "expected failure\nstdout:\n{out}\nstderr:\n{err}"
    );
    assert_eq!(
        o.status.code(),
        Some(1),
        "exit code (an abort would be a signal)\nstderr:\n{err}"
    );
    assert!(
        !err.contains("panicked at") || err.contains("deliberate test panic"),
        "panic leaked:\n{err}"
    );
    assert!(!err.contains("stack backtrace"), "backtrace shown:\n{err}");
    for n in needles {
        assert!(err.contains(n), "stderr lacks `{n}`:\n{err}");
    }
}

/// Writes `text` as a scenario file in a fresh temporary directory.
pub fn scenario_file(text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scenario.ron");
    std::fs::write(&path, text).unwrap();
    (dir, path)
}

/// The rows of a CSV file, without the wall-clock columns (which differ between runs).
pub fn csv_without_time(path: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| {
            !matches!(
                header[i],
                "wall_time_s" | "steps_per_s" | "env_time_s" | "shaper_time_s" | "agent_time_s"
            )
        })
        .collect();
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            keep.iter().map(|&i| cells[i].to_string()).collect()
        })
        .collect()
}

/// `rlrt run scenarios/cartpole-dqn.ron --out OUT` made small: `episodes` episodes, a checkpoint
/// every `checkpoint_every`, a greedy evaluation (2 episodes) every 10, a 32×32 network that
/// starts learning after 300 steps.
pub fn small_cartpole_dqn(out: &Path, episodes: u64, checkpoint_every: u64) -> Vec<String> {
    let scenario = root().join("scenarios/cartpole-dqn.ron");
    let mut args = vec![
        "run".to_string(),
        scenario.display().to_string(),
        "--out".into(),
        out.display().to_string(),
    ];
    for set in [
        format!("stages.train.budget=Episodes({episodes})"),
        format!("stages.train.checkpoint_every={checkpoint_every}"),
        "stages.train.eval=Eval(every_episodes: 10, episodes: 2)".into(),
        "stages.train.agent.warmup_steps=300".into(),
        "stages.train.agent.batch_size=32".into(),
        "stages.train.agent.hidden=[32, 32]".into(),
        "stages.train.agent.replay_capacity=5000".into(),
    ] {
        args.extend(["--set".to_string(), set]);
    }
    args
}

/// Starts `rlrt ARGS` in the background (output discarded), with the artifact cache in `cache`.
pub fn spawn_rlrt(args: &[String], cache: &Path) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_rlrt"))
        .args(args)
        .env("RLRT_PLUGIN_PATH", plugin_dir())
        .env("RLRT_CACHE", cache)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("rlrt starts")
}

/// Waits (at most two minutes) until `csv` has `rows` data rows.
pub fn wait_for_rows(csv: &Path, rows: usize) {
    let started = std::time::Instant::now();
    while std::fs::read_to_string(csv).map_or(0, |t| t.lines().count()) < rows + 1 {
        assert!(
            started.elapsed().as_secs() < 120,
            "no progress in {}",
            csv.display()
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// `rlrt run SCENARIO --out OUT`, asserting success.
pub fn run_ok(scenario: &Path, out: &Path) {
    let o = rlrt(&[
        "run",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
}
