//! Helpers for the integration tests: run the real `rlrt` binary, which loads the real plugin
//! libraries (built by `cargo test` as dev-dependencies, found in the executable's `deps/`).

#![allow(dead_code)]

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
