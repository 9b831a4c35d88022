//! Bakes the facts a plugin and the host must agree on into the core: the exact compiler, the
//! build profile, and a fingerprint of the ABI-relevant sources (the traits, the registry and the
//! declaration), so that a plugin built from other sources is refused before any call.

use std::collections::hash_map::DefaultHasher;
use std::hash::Hasher;
use std::path::Path;
use std::process::Command;

fn main() {
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let version = Command::new(&rustc)
        .arg("-vV")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .unwrap_or_default();
    let short = version
        .lines()
        .filter(|l| {
            l.starts_with("rustc ") || l.starts_with("commit-hash") || l.starts_with("host")
        })
        .collect::<Vec<_>>()
        .join("; ");
    println!("cargo:rustc-env=RLRT_RUSTC_VERSION={short}");

    // The optimisation level is left out: it does not change the ABI, and an out-of-tree plugin
    // compiles the core as a dependency (often at another opt-level) in the same profile.
    let profile = format!(
        "{} (debug-assertions {}, panic {}, target {})",
        std::env::var("PROFILE").unwrap_or_default(),
        std::env::var("CARGO_CFG_DEBUG_ASSERTIONS").is_ok(),
        std::env::var("CARGO_CFG_PANIC").unwrap_or_default(),
        std::env::var("TARGET").unwrap_or_default(),
    );
    println!("cargo:rustc-env=RLRT_BUILD_PROFILE={profile}");

    // Fingerprint: every source file of the core (the shared types live here), plus the manifest.
    let mut files = Vec::new();
    collect(Path::new("src"), &mut files);
    files.push(Path::new("Cargo.toml").to_path_buf());
    files.sort();
    let mut hasher = DefaultHasher::new();
    for f in &files {
        println!("cargo:rerun-if-changed={}", f.display());
        hasher.write(f.to_string_lossy().as_bytes());
        hasher.write(&std::fs::read(f).unwrap_or_default());
    }
    hasher.write(short.as_bytes());
    println!(
        "cargo:rustc-env=RLRT_ABI_FINGERPRINT={:016x}",
        hasher.finish()
    );
}

fn collect(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            collect(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}
