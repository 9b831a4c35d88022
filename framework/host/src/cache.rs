//! The artifact cache: completed stages stored by a hash of everything that determines them, so a
//! later run — of the same scenario or of another one that shares a prefix of stages — reuses
//! them instead of recomputing.
//!
//! A stage's key is the BLAKE3 hash of the rlrt version, the content of the `rlrt` executable and of
//! every loaded plugin file (so a rebuilt plugin with an unchanged version gets new keys), the
//! env, the repetition seed and the resolved configuration of this stage and every stage before
//! it (later stages may use earlier ones by name). Entries live in `$RLRT_CACHE`, by default
//! `runs/.cache` under the working directory; `rlrt run --fresh` recomputes every stage (and
//! stores what it computed).
//!
//! Runs that share a stage — repetitions or sweep points of one run, two local runs, array tasks
//! on a cluster's shared filesystem — build it once: the builder holds a [`Claim`] (a file lock
//! in `.claims/`), the others wait on it and then restore the stored entry. An entry appears by
//! one rename, so nobody reads a half-written one. `cache.log` in the cache records, one line
//! each, who built, stored, reused or waited for which key.
//!
//! Run directories hold hard links into the cache, so a file edited in place in a run directory
//! is edited in the cache entry too. Each entry therefore carries a manifest ([`MANIFEST`]: the
//! BLAKE3 of every file in it, written when it was stored) and is checked against it before
//! every reuse: an entry that differs (or has no manifest) is set aside as
//! `.poisoned-<key>-…`, logged as `poisoned`, and the stage is computed again.

use crate::loader::LoadedPlugin;
use crate::lock::{Holder, Lock};
use crate::scenario::{self, Scenario};
use anyhow::{Context, Result};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

/// Where cache entries live: `$RLRT_CACHE`, else `runs/.cache`.
pub fn default_dir() -> PathBuf {
    std::env::var_os("RLRT_CACHE")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("runs/.cache"))
}

/// The cache's log file, in its root: one line per event (`built`, `stored`, `reused`,
/// `waiting`), each with the time, host, process id and key.
pub const LOG_FILE: &str = "cache.log";

/// The file in each cache entry that lists the BLAKE3 of every other file in it.
pub const MANIFEST: &str = ".rlrt-manifest.json";

/// The BLAKE3 of every file under `dir` but the manifest, by path relative to `dir`.
fn manifest(dir: &Path) -> Result<std::collections::BTreeMap<String, String>> {
    let mut sums = std::collections::BTreeMap::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(d) = pending.pop() {
        for e in std::fs::read_dir(&d).with_context(|| format!("listing {}", d.display()))? {
            let e = e?;
            let path = e.path();
            if e.file_type()?.is_dir() {
                pending.push(path);
            } else if d != dir || e.file_name() != MANIFEST {
                let rel = path.strip_prefix(dir).unwrap_or(&path);
                sums.insert(rel.to_string_lossy().into_owned(), file_digest(&path)?);
            }
        }
    }
    Ok(sums)
}

/// An artifact cache rooted at a directory.
#[derive(Debug, Clone)]
pub struct Cache {
    root: PathBuf,
    salt: String,
    reuse: bool,
}

/// The BLAKE3 hash of a binary of this process (the rlrt executable, a loaded plugin), in hex:
/// the cache key and `meta.json` both name the binaries by it, so it is hashed once per process
/// for each (path, length, modification time).
pub(crate) fn binary_digest(path: &Path) -> Result<String> {
    type Seen = BTreeMap<(PathBuf, u64, Option<std::time::SystemTime>), String>;
    static DIGESTS: Mutex<Seen> = Mutex::new(BTreeMap::new());
    let meta = std::fs::metadata(path)
        .with_context(|| format!("reading {} for the cache key", path.display()))?;
    let id = (path.to_path_buf(), meta.len(), meta.modified().ok());
    if let Some(d) = DIGESTS.lock().unwrap_or_else(|e| e.into_inner()).get(&id) {
        return Ok(d.clone());
    }
    let digest = file_digest(path)?;
    DIGESTS
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .insert(id, digest.clone());
    Ok(digest)
}

/// The BLAKE3 hash of a file's content, in hex.
fn file_digest(path: &Path) -> Result<String> {
    let mut file = std::fs::File::open(path)
        .with_context(|| format!("reading {} for the cache key", path.display()))?;
    let mut hasher = blake3::Hasher::new();
    std::io::copy(&mut file, &mut hasher)
        .with_context(|| format!("reading {} for the cache key", path.display()))?;
    Ok(hasher.finalize().to_hex().to_string())
}

/// The holder's words for a log line or a message: `pid 12 on host since …`, or `an unknown
/// process` while the holder has not recorded itself.
fn describe(holder: Option<&Holder>) -> String {
    holder.map_or("a process that has not recorded itself yet".into(), |h| {
        h.to_string()
    })
}

impl Cache {
    /// A cache in `root`, keyed also by the content of the running executable and of the loaded
    /// plugin files. Errors when one of them cannot be read.
    pub fn new(root: PathBuf, plugins: &[LoadedPlugin]) -> Result<Cache> {
        let mut salt = format!("rlrt {}; ", rlrt_core::plugin::FRAMEWORK_VERSION);
        let exe = std::env::current_exe().context("finding the rlrt executable")?;
        salt += &format!("executable {}; ", binary_digest(&exe)?);
        for p in plugins {
            salt += &format!("{} {} {}; ", p.package, p.version, binary_digest(&p.file)?);
        }
        Ok(Cache {
            root,
            salt,
            reuse: true,
        })
    }

    /// A cache that stores what runs compute but never restores (`rlrt run --fresh`).
    pub fn store_only(mut self) -> Cache {
        self.reuse = false;
        self
    }

    /// The key of stage `index` of `scenario` run with `seed`: 64 hex digits.
    pub fn key(&self, scenario: &Scenario, seed: u64, index: usize) -> Result<String> {
        let stage = &scenario.stages[index];
        let mut text = format!(
            "{}seed {}\nenv {}\n",
            self.salt,
            scenario.cache_seed(seed, index),
            scenario::to_ron(&scenario.env)?
        );
        // Only stages that draw another stage's stream or are shared name their stream: the key
        // of any other stage depends on its seed and the text of the stages up to it alone.
        if stage.seed_from().is_some() || stage.shared() {
            text += &format!("stream {}\n", scenario.stage_seed(seed, index));
        }
        for stage in &scenario.stages[..=index] {
            text += &scenario::to_ron(stage)?;
        }
        Ok(blake3::hash(text.as_bytes()).to_hex().to_string())
    }

    fn entry(&self, key: &str) -> PathBuf {
        self.root.join(key)
    }

    /// Appends one event to `cache.log` (best effort: a cache that cannot log still works).
    fn log(&self, event: &str, key: &str, detail: &str) {
        let me = format!(
            "{} host={} pid={}",
            humantime::format_rfc3339_seconds(std::time::SystemTime::now()),
            gethostname::gethostname().to_string_lossy(),
            std::process::id()
        );
        let line = format!("{me} {event} {key} {detail}\n");
        let _ = std::fs::create_dir_all(&self.root);
        if let Ok(mut f) = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(self.root.join(LOG_FILE))
        {
            let _ = f.write_all(line.as_bytes());
        }
    }

    /// Why the entry at `entry` may not be reused: a file differs from its manifest, or there
    /// is no manifest; `None` when every file is as it was stored.
    fn tampered(entry: &Path) -> Result<Option<String>> {
        let recorded: std::collections::BTreeMap<String, String> =
            match std::fs::read(entry.join(MANIFEST)) {
                Ok(b) => match serde_json::from_slice(&b) {
                    Ok(m) => m,
                    Err(_) => return Ok(Some(format!("its {MANIFEST} is damaged"))),
                },
                Err(_) => {
                    return Ok(Some(format!(
                        "it has no {MANIFEST} (stored by an older rlrt, or edited)"
                    )))
                }
            };
        let found = manifest(entry)?;
        for (file, sum) in &recorded {
            match found.get(file) {
                None => return Ok(Some(format!("{file} is missing"))),
                Some(s) if s != sum => {
                    return Ok(Some(format!(
                        "{file} was changed after it was stored (edited in place in a run directory that links to it?)"
                    )))
                }
                Some(_) => {}
            }
        }
        if let Some(extra) = found.keys().find(|f| !recorded.contains_key(*f)) {
            return Ok(Some(format!("{extra} was added after it was stored")));
        }
        Ok(None)
    }

    /// Copies the cached stage `key` into `stage_dir` if there is one that matches its
    /// manifest; true when it did. An entry that does not match is set aside (renamed to
    /// `.poisoned-<key>-<pid>-<n>` in the cache), logged, and reported as absent, so the stage is
    /// computed again and stored anew.
    pub fn restore(&self, key: &str, stage_dir: &Path) -> Result<bool> {
        static ASIDE: AtomicU64 = AtomicU64::new(0);
        let entry = self.entry(key);
        if !self.reuse || !entry.join("status.json").exists() {
            return Ok(false);
        }
        if let Some(why) = Cache::tampered(&entry)? {
            let aside = self.root.join(format!(
                ".poisoned-{key}-{}-{}",
                std::process::id(),
                ASIDE.fetch_add(1, Ordering::SeqCst)
            ));
            tracing::warn!(
                "the cache entry {} is not reused: {why}; it is set aside as {} and the stage is computed again",
                entry.display(),
                aside.display()
            );
            self.log("poisoned", key, &why.replace(' ', "_"));
            // Another process may have set it aside first: then it is gone already.
            let _ = std::fs::rename(&entry, &aside);
            return Ok(false);
        }
        if stage_dir.exists() {
            std::fs::remove_dir_all(stage_dir)
                .with_context(|| format!("clearing {}", stage_dir.display()))?;
        }
        link_tree(&entry, stage_dir, Some(MANIFEST))
            .with_context(|| format!("restoring {} from the cache", stage_dir.display()))?;
        self.log("reused", key, &format!("into {}", stage_dir.display()));
        Ok(true)
    }

    /// Claims the right to build stage `key`: waits while another process (or thread) holds the
    /// claim, logging whom it waits for. Once it returns, the caller restores again (the other
    /// builder may have stored the stage meanwhile) and, if that finds nothing, computes and
    /// stores the stage, then drops the claim. A holder that dies releases its claim.
    pub fn claim(&self, key: &str, stage: &str) -> Result<Claim> {
        let path = self.root.join(".claims").join(format!("{key}.lock"));
        let lock = Lock::acquire(&path, |holder| {
            let who = describe(holder);
            tracing::info!(
                "stage `{stage}`: waiting for {who}, who is building it (cache key {key})"
            );
            self.log("waiting", key, &format!("stage={stage} for {who}"));
        })
        .with_context(|| {
            format!(
                "claiming stage `{stage}` in the cache {}",
                self.root.display()
            )
        })?;
        Ok(Claim {
            _lock: lock,
            cache: self.clone(),
            key: key.to_string(),
            stage: stage.to_string(),
            built: false,
        })
    }

    /// Stores the completed stage in `stage_dir` under `key` (atomically: a half-written entry is
    /// never visible).
    pub fn store(&self, key: &str, stage_dir: &Path) -> Result<()> {
        static TMP: AtomicU64 = AtomicU64::new(0);
        let entry = self.entry(key);
        if entry.exists() {
            return Ok(());
        }
        std::fs::create_dir_all(&self.root)
            .with_context(|| format!("creating the cache {}", self.root.display()))?;
        let host = this_host();
        self.sweep_stale_stores(&host);
        let tmp = self.root.join(format!(
            ".{key}.{}-{}@{host}.tmp",
            std::process::id(),
            TMP.fetch_add(1, Ordering::SeqCst)
        ));
        let _ = std::fs::remove_dir_all(&tmp);
        let built = link_tree(stage_dir, &tmp, Some(MANIFEST)).and_then(|()| {
            let sums = manifest(&tmp)?;
            std::fs::write(tmp.join(MANIFEST), serde_json::to_vec_pretty(&sums)?)
                .with_context(|| format!("writing {}", tmp.join(MANIFEST).display()))
        });
        if let Err(e) = built {
            // A failed store (a full disk, a read-only cache) leaves nothing behind.
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(e);
        }
        if std::fs::rename(&tmp, &entry).is_err() {
            // Another run stored the same entry first.
            let _ = std::fs::remove_dir_all(&tmp);
        } else {
            self.log("stored", key, &format!("from {}", stage_dir.display()));
        }
        Ok(())
    }

    /// Looks for stage `key` (named `stage`) in the cache for `stage_dir`: restores it when an
    /// entry matches ([`Lookup::Reused`]); otherwise claims the right to build it, waiting for
    /// another builder and restoring again after the wait, and returns the claim
    /// ([`Lookup::Build`], already marked as building). A cache that cannot be claimed in
    /// (read-only, full, not a folder) costs the sharing, not the run: the stage is built
    /// without a claim, with a warning.
    pub fn lookup(&self, key: &str, stage: &str, stage_dir: &Path) -> Result<Lookup> {
        if self.restore(key, stage_dir)? {
            return Ok(Lookup::Reused);
        }
        match self.claim(key, stage) {
            Ok(mut claim) => {
                if self.restore(key, stage_dir)? {
                    return Ok(Lookup::Reused);
                }
                claim.building();
                Ok(Lookup::Build(Some(claim)))
            }
            Err(e) => {
                tracing::warn!(
                    "stage `{stage}`: the artifact cache {} cannot be used ({e:#}); computing the stage without it (set RLRT_CACHE to a writable folder to share stages)",
                    self.root.display()
                );
                Ok(Lookup::Build(None))
            }
        }
    }

    /// Removes what stores killed half-way left behind: `.<key>.<pid>-<n>@<host>.tmp` folders of
    /// this host whose process is gone. Those of other hosts (a cache on a shared file system)
    /// and of live processes are left alone.
    fn sweep_stale_stores(&self, host: &str) {
        let Ok(entries) = std::fs::read_dir(&self.root) else {
            return;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let Some((pid, of)) = stale_store_owner(&name) else {
                continue;
            };
            if of == host && !process_alive(pid) && std::fs::remove_dir_all(e.path()).is_ok() {
                self.log("swept", &name, &format!("left_by_dead_pid={pid}"));
            }
        }
    }

    /// The cache's directory.
    pub fn root(&self) -> &Path {
        &self.root
    }
}

/// This machine's host name, as the cache's temporary folders record it.
fn this_host() -> String {
    gethostname::gethostname()
        .to_string_lossy()
        .replace(['/', '@'], "_")
}

/// The pid and host of a store's temporary folder name `.<key>.<pid>-<n>@<host>.tmp`.
fn stale_store_owner(name: &str) -> Option<(u32, &str)> {
    let (rest, host) = name
        .strip_prefix('.')?
        .strip_suffix(".tmp")?
        .rsplit_once('@')?;
    let (_key, counter) = rest.rsplit_once('.')?;
    let (pid, n) = counter.split_once('-')?;
    n.parse::<u64>().ok()?;
    Some((pid.parse().ok()?, host))
}

/// `true` while process `pid` exists on this machine.
fn process_alive(pid: u32) -> bool {
    // SAFETY: signal 0 only checks that the process exists and may be signalled.
    let r = unsafe { libc::kill(pid as libc::pid_t, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

/// What [`Cache::lookup`] found for a stage.
#[derive(Debug)]
pub enum Lookup {
    /// A matching entry was restored into the stage's folder.
    Reused,
    /// The stage is to be computed, under this claim (`None` where the cache cannot be
    /// claimed in); store it and drop the claim afterwards.
    Build(Option<Claim>),
}

/// The right to build one cached stage, held until dropped (see [`Cache::claim`]).
#[derive(Debug)]
pub struct Claim {
    _lock: Lock,
    cache: Cache,
    key: String,
    stage: String,
    built: bool,
}

impl Claim {
    /// Records in `cache.log` that this claim's holder computes the stage (call it after a
    /// second `restore` found nothing, before computing).
    pub fn building(&mut self) {
        self.built = true;
        self.cache
            .log("built", &self.key, &format!("stage={}", self.stage));
    }
}

/// Recreates the tree `from` at `to`, hard-linking files (copying where links are impossible),
/// leaving out the file `skip` at the top. rlrt never modifies a completed stage's files in
/// place; an edit by hand reaches the entry too, and [`Cache::restore`] detects it.
fn link_tree(from: &Path, to: &Path, skip: Option<&str>) -> Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        if skip.is_some_and(|s| e.file_name() == s) {
            continue;
        }
        let (src, dst) = (e.path(), to.join(e.file_name()));
        if e.file_type()?.is_dir() {
            link_tree(&src, &dst, None)?;
        } else if std::fs::hard_link(&src, &dst).is_err() {
            std::fs::copy(&src, &dst).with_context(|| format!("copying {}", src.display()))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cache(root: &Path) -> Cache {
        Cache::new(root.to_path_buf(), &[]).unwrap()
    }

    fn stage_dir(root: &Path, name: &str, content: &str) -> PathBuf {
        let d = root.join(name);
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("status.json"), "{}").unwrap();
        std::fs::write(d.join("out.txt"), content).unwrap();
        d
    }

    #[test]
    fn a_store_sweeps_what_dead_stores_of_this_host_left_and_nothing_else() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("cache");
        let c = cache(&root);
        let host = this_host();
        // A pid above the kernel's maximum (4 194 304) never runs.
        let dead = 4_194_305 + 7;
        let names = [
            format!(".{}.{dead}-0@{host}.tmp", "a".repeat(64)),
            format!(".{}.{}-3@{host}.tmp", "b".repeat(64), std::process::id()),
            format!(".{}.{dead}-1@another-host.tmp", "c".repeat(64)),
            ".poisoned-x-1-0".to_string(),
        ];
        for n in &names {
            std::fs::create_dir_all(root.join(n).join("inner")).unwrap();
        }
        assert_eq!(stale_store_owner(&names[0]), Some((dead, host.as_str())));
        assert_eq!(stale_store_owner(&names[3]), None);
        c.store(&"d".repeat(64), &stage_dir(dir.path(), "work", "result"))
            .unwrap();
        let left: Vec<bool> = names.iter().map(|n| root.join(n).exists()).collect();
        assert_eq!(left, [false, true, true, true]);
        assert!(std::fs::read_to_string(root.join("cache.log"))
            .unwrap()
            .contains("swept"));
    }

    #[test]
    fn keys_are_blake3_and_change_with_a_plugin_files_content() {
        let dir = tempfile::tempdir().unwrap();
        let plugin = dir.path().join("libp.so");
        std::fs::write(&plugin, b"one build").unwrap();
        let loaded = |_: ()| LoadedPlugin {
            name: "p".into(),
            package: "rlrt-p".into(),
            version: "0.1.0".into(),
            file: plugin.clone(),
        };
        let a = Cache::new(dir.path().join("c"), &[loaded(())]).unwrap();
        std::fs::write(&plugin, b"another build, same version").unwrap();
        let b = Cache::new(dir.path().join("c"), &[loaded(())]).unwrap();
        assert_ne!(a.salt, b.salt);
        assert!(b.salt.contains(&file_digest(&plugin).unwrap()));
        assert_eq!(file_digest(&plugin).unwrap().len(), 64);
    }

    #[test]
    fn an_entry_edited_through_a_run_directorys_hard_link_is_set_aside_not_reused() {
        let dir = tempfile::tempdir().unwrap();
        let c = cache(&dir.path().join("cache"));
        let key = "p".repeat(64);
        c.store(&key, &stage_dir(dir.path(), "work", "result"))
            .unwrap();
        let a = dir.path().join("run-a");
        assert!(c.restore(&key, &a).unwrap());
        // Edited in place: the run's file is the entry's file.
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(a.join("out.txt"))
            .unwrap();
        f.write_all(b" edited").unwrap();
        drop(f);
        assert!(!c.restore(&key, &dir.path().join("run-b")).unwrap());
        assert!(
            !c.root().join(&key).exists(),
            "the poisoned entry is set aside"
        );
        let log = std::fs::read_to_string(c.root().join(LOG_FILE)).unwrap();
        assert!(
            log.contains(" poisoned ") && log.contains("out.txt_was_changed"),
            "{log}"
        );
    }

    #[test]
    fn a_claim_makes_the_second_builder_wait_and_then_restore() {
        let dir = tempfile::tempdir().unwrap();
        let c = cache(&dir.path().join("cache"));
        let key = "k".repeat(64);
        let built = std::sync::atomic::AtomicUsize::new(0);
        std::thread::scope(|s| {
            for t in 0..2 {
                let (c, key, built, root) = (&c, &key, &built, dir.path());
                s.spawn(move || {
                    let target = root.join(format!("run-{t}"));
                    if c.restore(key, &target).unwrap() {
                        return;
                    }
                    let mut claim = c.claim(key, "vae").unwrap();
                    if c.restore(key, &target).unwrap() {
                        return;
                    }
                    claim.building();
                    built.fetch_add(1, Ordering::SeqCst);
                    std::thread::sleep(std::time::Duration::from_millis(300));
                    let d = stage_dir(root, &format!("work-{t}"), "result");
                    c.store(key, &d).unwrap();
                    drop(claim);
                });
            }
        });
        assert_eq!(built.load(Ordering::SeqCst), 1);
        let log = std::fs::read_to_string(c.root().join(LOG_FILE)).unwrap();
        assert_eq!(log.matches(" built ").count(), 1, "{log}");
        assert_eq!(log.matches(" stored ").count(), 1, "{log}");
        assert_eq!(log.matches(" reused ").count(), 1, "{log}");
        for t in 0..2 {
            assert!(!dir.path().join(format!("run-{t}")).join(MANIFEST).exists());
        }
        let restored: Vec<String> = (0..2)
            .map(|t| dir.path().join(format!("run-{t}/out.txt")))
            .filter(|p| p.exists())
            .map(|p| std::fs::read_to_string(p).unwrap())
            .collect();
        assert_eq!(restored, vec!["result".to_string()]);
    }
}
