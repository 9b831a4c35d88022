//! Exclusive file locks (`flock`) that record their holder — the process id, host and time —
//! so that whoever finds one taken can say who holds it. Used for the artifact cache's claims
//! (one process builds a shared stage, the others wait) and for the writer locks of run and
//! repetition directories (a second writer is refused).
//!
//! The lock belongs to the open file: it is released when the [`Lock`] is dropped or the
//! process ends, however it ends, so a crashed holder never leaves a stale lock behind. The file
//! itself stays (removing it would race with a process about to lock it).

use anyhow::{Context, Result};
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// An exclusive lock on a file, held until dropped.
#[derive(Debug)]
pub struct Lock {
    file: File,
    path: PathBuf,
}

/// Who holds a lock, as its holder recorded it in the lock file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Holder {
    /// The holder's process id.
    pub pid: u32,
    /// The holder's host name.
    pub host: String,
    /// When it took the lock (RFC 3339, UTC).
    pub since: String,
}

impl std::fmt::Display for Holder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "pid {} on {} since {}", self.pid, self.host, self.since)
    }
}

impl Holder {
    /// This process.
    fn me() -> Holder {
        Holder {
            pid: std::process::id(),
            host: gethostname::gethostname().to_string_lossy().into_owned(),
            since: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
        }
    }

    /// Parses a lock file's text (`pid=… host=… since=…`); `None` when it is not one.
    fn parse(text: &str) -> Option<Holder> {
        let field = |name: &str| {
            text.split_whitespace()
                .find_map(|w| w.strip_prefix(name)?.strip_prefix('='))
        };
        Some(Holder {
            pid: field("pid")?.parse().ok()?,
            host: field("host")?.to_string(),
            since: field("since")?.to_string(),
        })
    }
}

/// Opens (creating it when missing) the lock file at `path` with the care of
/// [`crate::rundir::write_atomic`]: never through a symbolic link (`O_NOFOLLOW`), never
/// truncating on open, and only a regular file with no other hard link (the lock's holder
/// rewrites it, which must never reach another file).
fn open(path: &Path) -> Result<File> {
    use std::os::unix::fs::MetadataExt;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let file = open_no_follow(
        path,
        OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false),
    )?
    .with_context(|| {
        format!(
            "opening the lock file {}: its folder vanished",
            path.display()
        )
    })?;
    let meta = file
        .metadata()
        .with_context(|| format!("inspecting the lock file {}", path.display()))?;
    anyhow::ensure!(
        meta.file_type().is_file(),
        "the lock file {} is not a regular file; rlrt only locks files it created: remove it (`rm {}`) and try again",
        path.display(),
        path.display()
    );
    anyhow::ensure!(
        meta.nlink() == 1,
        "the lock file {} has {} hard links; its holder rewrites it, which would change the other linked file too: remove it (`rm {}`) and try again",
        path.display(),
        meta.nlink(),
        path.display()
    );
    Ok(file)
}

/// Opens the lock file at `path` with `options`, never through a symbolic link: one already
/// there is refused by name, and one that appears before the open fails it with `ELOOP`
/// (`O_NOFOLLOW`, and `O_NONBLOCK | O_CLOEXEC`). `None`: there is no such file.
fn open_no_follow(path: &Path, options: &mut OpenOptions) -> Result<Option<File>> {
    use std::os::unix::fs::OpenOptionsExt;
    refuse_link(path)?;
    let file = options
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK | libc::O_CLOEXEC)
        .open(path);
    match file {
        Ok(file) => Ok(Some(file)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) if e.raw_os_error() == Some(libc::ELOOP) => {
            refuse_link(path).and(Err(e).with_context(|| {
                format!(
                    "opening the lock file {} (a symbolic link?)",
                    path.display()
                )
            }))
        }
        Err(e) => Err(e).with_context(|| format!("opening the lock file {}", path.display())),
    }
}

/// Refuses a symbolic link at `path` (dangling or not), naming its target.
fn refuse_link(path: &Path) -> Result<()> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => anyhow::bail!(
            "the lock file {} is a symbolic link (to {}); lock files are never followed through links, so the target is left alone: remove the link (`rm {}`) and try again",
            path.display(),
            std::fs::read_link(path).map_or("?".into(), |t| t.display().to_string()),
            path.display()
        ),
        _ => Ok(()),
    }
}

/// The holder recorded in an open lock file; `None` when it records none (yet).
fn recorded(file: &mut File) -> Option<Holder> {
    let mut text = String::new();
    file.rewind().ok()?;
    file.read_to_string(&mut text).ok()?;
    Holder::parse(&text)
}

impl Lock {
    /// Takes the lock at `path` if it is free; `Ok(Err(holder))` when another process (or
    /// another open of the file in this one) holds it — `holder` is `None` when it has not
    /// recorded itself yet.
    pub fn try_acquire(path: &Path) -> Result<std::result::Result<Lock, Option<Holder>>> {
        let mut file = open(path)?;
        match file.try_lock() {
            Ok(()) => Ok(Ok(Lock::record(file, path)?)),
            Err(TryLockError::WouldBlock) => Ok(Err(recorded(&mut file))),
            Err(TryLockError::Error(e)) => {
                Err(e).with_context(|| format!("locking {}", path.display()))
            }
        }
    }

    /// Like [`Lock::try_acquire`], trying again for up to `patience` before answering that the
    /// lock is held: [`Lock::holder`] takes a free lock for an instant, and a writer that starts
    /// just then must not be refused for it.
    pub fn try_acquire_within(
        path: &Path,
        patience: std::time::Duration,
    ) -> Result<std::result::Result<Lock, Option<Holder>>> {
        let start = std::time::Instant::now();
        loop {
            match Lock::try_acquire(path)? {
                Err(_) if start.elapsed() < patience => {
                    std::thread::sleep(std::time::Duration::from_millis(50));
                }
                other => return Ok(other),
            }
        }
    }

    /// Takes the lock at `path`, waiting for it while another process holds it; `on_wait` is
    /// called once, with the holder, when it has to wait.
    pub fn acquire(path: &Path, on_wait: impl FnOnce(Option<&Holder>)) -> Result<Lock> {
        let mut file = open(path)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                on_wait(recorded(&mut file).as_ref());
                file.lock()
                    .with_context(|| format!("waiting for the lock {}", path.display()))?;
            }
            Err(TryLockError::Error(e)) => {
                return Err(e).with_context(|| format!("locking {}", path.display()))
            }
        }
        Lock::record(file, path)
    }

    /// Who holds the lock at `path` now; `None` when it is free (or the file does not exist).
    /// Probing opens the file read-only and takes a shared lock for an instant, so it writes
    /// nothing (it works on a read-only file system) and a writer that starts just then waits
    /// for it ([`Lock::try_acquire_within`]). A symbolic link at `path` is an error (its target
    /// is never opened).
    pub fn holder(path: &Path) -> Result<Option<Holder>> {
        let Some(mut file) = open_no_follow(path, OpenOptions::new().read(true))? else {
            return Ok(None);
        };
        match file.try_lock_shared() {
            Ok(()) => Ok(None),
            Err(TryLockError::WouldBlock) => Ok(Some(recorded(&mut file).unwrap_or(Holder {
                pid: 0,
                host: "?".into(),
                since: "?".into(),
            }))),
            Err(TryLockError::Error(e)) => {
                Err(e).with_context(|| format!("probing the lock {}", path.display()))
            }
        }
    }

    fn record(mut file: File, path: &Path) -> Result<Lock> {
        let me = Holder::me();
        file.set_len(0)?;
        file.rewind()?;
        writeln!(file, "pid={} host={} since={}", me.pid, me.host, me.since)
            .with_context(|| format!("writing {}", path.display()))?;
        file.flush()?;
        Ok(Lock {
            file,
            path: path.to_path_buf(),
        })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for Lock {
    fn drop(&mut self) {
        let _ = self.file.set_len(0);
        let _ = self.file.unlock();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_taker_sees_the_holder_and_gets_it_once_released() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub").join("x.lock");
        assert_eq!(Lock::holder(&path).unwrap(), None);
        let first = Lock::try_acquire(&path).unwrap().expect("free");
        let holder = Lock::try_acquire(&path)
            .unwrap()
            .expect_err("held")
            .expect("recorded");
        assert_eq!(holder.pid, std::process::id());
        assert_eq!(
            Lock::holder(&path).unwrap().unwrap().pid,
            std::process::id()
        );
        drop(first);
        assert_eq!(Lock::holder(&path).unwrap(), None);
        assert!(Lock::try_acquire(&path).unwrap().is_ok());
    }

    #[test]
    fn links_are_refused_and_their_targets_left_alone() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("precious.txt");
        std::fs::write(&target, "keep me").unwrap();
        let link = dir.path().join("x.lock");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        let e = Lock::try_acquire(&link).unwrap_err().to_string();
        assert!(
            e.contains("is a symbolic link") && e.contains("precious.txt"),
            "{e}"
        );
        assert!(Lock::holder(&link).is_err());
        let hard = dir.path().join("y.lock");
        std::fs::hard_link(&target, &hard).unwrap();
        let e = format!("{:#}", Lock::try_acquire(&hard).unwrap_err());
        assert!(e.contains("2 hard links"), "{e}");
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep me");
    }

    #[test]
    fn acquire_waits_for_the_holder_and_says_whom_it_waits_for() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.lock");
        let first = Lock::try_acquire(&path).unwrap().unwrap();
        let released = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let r = released.clone();
        let waiter = std::thread::spawn({
            let path = path.clone();
            move || {
                let mut waited_for = None;
                let _lock = Lock::acquire(&path, |h| waited_for = h.map(|h| h.pid)).unwrap();
                // It got the lock only after the holder let go.
                assert!(r.load(std::sync::atomic::Ordering::SeqCst));
                waited_for
            }
        });
        std::thread::sleep(std::time::Duration::from_millis(200));
        released.store(true, std::sync::atomic::Ordering::SeqCst);
        drop(first);
        assert_eq!(waiter.join().unwrap(), Some(std::process::id()));
    }
}
