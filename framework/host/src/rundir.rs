//! Run directories: `run.ron` (the resolved scenario), `meta.json`, one folder per stage.

use crate::loader::LoadedPlugin;
use anyhow::Context;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

/// `runs/<name>-<UTC timestamp>` under `base`.
pub fn default_dir(base: &Path, name: &str) -> PathBuf {
    let stamp = humantime::format_rfc3339_seconds(SystemTime::now()).to_string();
    let stamp: String = stamp
        .chars()
        .filter(|c| c.is_ascii_digit() || *c == 'T')
        .collect::<String>()
        .replace('T', "-");
    base.join(format!("{name}-{stamp}"))
}

/// Writes `contents` to `path` atomically (temporary file, fsync, rename). The temporary file
/// is this writer's own — `.<name>.<pid>-<n>.tmp` beside `path`, created anew (`O_EXCL`, which
/// never follows a symlink) — so two processes writing the same file never touch each other's
/// temporary file, and whatever else lies beside `path` is left alone. A failed write removes
/// its own temporary file.
pub fn write_atomic(path: &Path, contents: &[u8]) -> anyhow::Result<()> {
    use std::io::Write;
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let name = path
        .file_name()
        .with_context(|| format!("{} names no file", path.display()))?
        .to_string_lossy()
        .into_owned();
    let (tmp, mut f) = loop {
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let tmp = path.with_file_name(format!(".{name}.{}-{n}.tmp", std::process::id()));
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
        {
            Ok(f) => break (tmp, f),
            // Left by an earlier process with this pid: take the next name.
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && n < (1 << 20) => {}
            Err(e) => return Err(e).with_context(|| format!("writing {}", tmp.display())),
        }
    };
    let written = f
        .write_all(contents)
        .and_then(|()| f.sync_all())
        .with_context(|| format!("writing {}", tmp.display()))
        .and_then(|()| {
            std::fs::rename(&tmp, path)
                .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
        });
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// The CPU's model name (`/proc/cpuinfo`), when the system says.
fn cpu_model() -> Option<String> {
    let info = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    info.lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split_once(':'))
        .map(|(_, v)| v.trim().to_string())
}

/// The run's provenance, written to `meta.json`. `git_commit` is the `HEAD` of the git checkout
/// that holds the scenario file (what the scenario is), which need not be the commit the
/// binaries were built from; those are named by the BLAKE3 of their files (`executable_blake3`,
/// each plugin's `blake3`), the hashes the artifact cache keys on.
pub fn meta_json(seed: u64, scenario_file: &Path, plugins: &[LoadedPlugin]) -> serde_json::Value {
    let exe = std::env::current_exe().ok();
    let commit = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .current_dir(
            scenario_file
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(Path::new(".")),
        )
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    serde_json::json!({
        "rlrt_version": rlrt_core::plugin::FRAMEWORK_VERSION,
        "rustc": rlrt_core::plugin::RUSTC_VERSION,
        "profile": rlrt_core::plugin::BUILD_PROFILE,
        "seed": seed,
        "scenario_file": scenario_file.display().to_string(),
        "plugins": plugins.iter().map(|p| serde_json::json!({
            "name": p.name, "package": p.package, "version": p.version, "file": p.file.display().to_string(),
            "blake3": crate::cache::binary_digest(&p.file).ok(),
        })).collect::<Vec<_>>(),
        "executable": exe.as_ref().map(|e| e.display().to_string()),
        "executable_blake3": exe.as_deref().and_then(|e| crate::cache::binary_digest(e).ok()),
        "git_commit": commit,
        "host": gethostname::gethostname().to_string_lossy(),
        "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        "cpu": cpu_model(),
        "rlrt_threads": std::env::var("RLRT_THREADS").ok(),
        "started": humantime::format_rfc3339_seconds(SystemTime::now()).to_string(),
    })
}
