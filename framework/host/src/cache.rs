//! The artifact cache: completed stages stored by a hash of everything that determines them, so a
//! later run — of the same scenario or of another one that shares a prefix of stages — reuses
//! them instead of recomputing.
//!
//! A stage's key hashes the rlrt version, the plugins' versions, the env, the repetition seed and
//! the resolved configuration of this stage and every stage before it (later stages may use
//! earlier ones by name). Entries live in `$RLRT_CACHE`, by default `runs/.cache` under the
//! working directory; `rlrt run --fresh` recomputes every stage (and stores what it computed).

use crate::loader::LoadedPlugin;
use crate::scenario::{self, Scenario};
use anyhow::{Context, Result};
use std::hash::Hasher;
use std::path::{Path, PathBuf};

/// Where cache entries live: `$RLRT_CACHE`, else `runs/.cache`.
pub fn default_dir() -> PathBuf {
    std::env::var_os("RLRT_CACHE")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("runs/.cache"))
}

/// An artifact cache rooted at a directory.
#[derive(Debug, Clone)]
pub struct Cache {
    root: PathBuf,
    salt: String,
    reuse: bool,
}

impl Cache {
    /// A cache in `root`, keyed also by the versions of the loaded plugins.
    pub fn new(root: PathBuf, plugins: &[LoadedPlugin]) -> Cache {
        let mut salt = format!("rlrt {}; ", rlrt_core::plugin::FRAMEWORK_VERSION);
        for p in plugins {
            salt += &format!("{} {}; ", p.package, p.version);
        }
        Cache {
            root,
            salt,
            reuse: true,
        }
    }

    /// A cache that stores what runs compute but never restores (`rlrt run --fresh`).
    pub fn store_only(mut self) -> Cache {
        self.reuse = false;
        self
    }

    /// The key of stage `index` of `scenario` run with `seed`.
    pub fn key(&self, scenario: &Scenario, seed: u64, index: usize) -> Result<String> {
        let mut text = format!(
            "{}seed {seed}\nenv {}\n",
            self.salt,
            scenario::to_ron(&scenario.env)?
        );
        for stage in &scenario.stages[..=index] {
            text += &scenario::to_ron(stage)?;
        }
        // Two independently salted 64-bit SipHashes (fixed keys, so stable across runs).
        let mut a = std::collections::hash_map::DefaultHasher::new();
        a.write(text.as_bytes());
        let mut b = std::collections::hash_map::DefaultHasher::new();
        b.write(b"rlrt-cache-second-half");
        b.write(text.as_bytes());
        Ok(format!("{:016x}{:016x}", a.finish(), b.finish()))
    }

    fn entry(&self, key: &str) -> PathBuf {
        self.root.join(key)
    }

    /// Copies the cached stage `key` into `stage_dir` if there is one; true when it did.
    pub fn restore(&self, key: &str, stage_dir: &Path) -> Result<bool> {
        let entry = self.entry(key);
        if !self.reuse || !entry.join("status.json").exists() {
            return Ok(false);
        }
        if stage_dir.exists() {
            std::fs::remove_dir_all(stage_dir)
                .with_context(|| format!("clearing {}", stage_dir.display()))?;
        }
        link_tree(&entry, stage_dir)
            .with_context(|| format!("restoring {} from the cache", stage_dir.display()))?;
        Ok(true)
    }

    /// Stores the completed stage in `stage_dir` under `key` (atomically: a half-written entry is
    /// never visible).
    pub fn store(&self, key: &str, stage_dir: &Path) -> Result<()> {
        let entry = self.entry(key);
        if entry.exists() {
            return Ok(());
        }
        std::fs::create_dir_all(&self.root)
            .with_context(|| format!("creating the cache {}", self.root.display()))?;
        let tmp = self.root.join(format!(".{key}.{}.tmp", std::process::id()));
        let _ = std::fs::remove_dir_all(&tmp);
        link_tree(stage_dir, &tmp)?;
        if std::fs::rename(&tmp, &entry).is_err() {
            // Another run stored the same entry first.
            let _ = std::fs::remove_dir_all(&tmp);
        }
        Ok(())
    }

    /// The cache's directory.
    pub fn root(&self) -> &Path {
        &self.root
    }
}

/// Recreates the tree `from` at `to`, hard-linking files (copying where links are impossible).
/// Safe because stage outputs are never modified in place once the stage completed.
fn link_tree(from: &Path, to: &Path) -> Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        let (src, dst) = (e.path(), to.join(e.file_name()));
        if e.file_type()?.is_dir() {
            link_tree(&src, &dst)?;
        } else if std::fs::hard_link(&src, &dst).is_err() {
            std::fs::copy(&src, &dst).with_context(|| format!("copying {}", src.display()))?;
        }
    }
    Ok(())
}
