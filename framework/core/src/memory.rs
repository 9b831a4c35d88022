//! Memory checks before large allocations: the bytes a component is about to reserve against the
//! memory this process can still get, so an oversized config is an error that says what fits
//! instead of an allocation abort.
//!
//! The memory available is the smaller of `MemAvailable` in `/proc/meminfo` and, inside a cgroup
//! with a memory limit, that limit less the cgroup's current usage (cgroup v2 `memory.max` /
//! `memory.current`, or v1 `memory.limit_in_bytes` / `memory.usage_in_bytes`). Where neither can
//! be read (another OS), nothing is refused.
//!
//! Each check is about one allocation on its own: two agents created one after the other are both
//! checked against the same available memory, since reserved pages are only counted once touched.

use crate::Result;
use std::path::Path;

/// Where the available memory was read from, and how much there is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Available {
    /// Bytes available.
    pub bytes: u64,
    /// The source of the figure (`MemAvailable in /proc/meminfo`, `cgroup limit …`).
    pub source: String,
}

/// The memory this process can still allocate, when the system says.
pub fn available() -> Option<Available> {
    let meminfo = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| mem_available(&t))
        .map(|bytes| Available {
            bytes,
            source: "MemAvailable in /proc/meminfo".into(),
        });
    let cgroup = cgroup_headroom(Path::new("/sys/fs/cgroup"));
    match (meminfo, cgroup) {
        (Some(m), Some(c)) if c.bytes < m.bytes => Some(c),
        (Some(m), _) => Some(m),
        (None, c) => c,
    }
}

/// `MemAvailable` of a `/proc/meminfo` text, in bytes.
pub fn mem_available(meminfo: &str) -> Option<u64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let mut words = line.split_whitespace().skip(1);
    let value: u64 = words.next()?.parse().ok()?;
    let scale = match words.next() {
        Some("kB") => 1024,
        None => 1,
        Some(_) => return None,
    };
    value.checked_mul(scale)
}

/// A cgroup's limit less its usage, under the cgroup file system mounted at `root`.
pub fn cgroup_headroom(root: &Path) -> Option<Available> {
    let read = |name: &str| -> Option<u64> {
        std::fs::read_to_string(root.join(name))
            .ok()?
            .trim()
            .parse()
            .ok()
    };
    for (limit, usage) in [
        ("memory.max", "memory.current"),
        (
            "memory/memory.limit_in_bytes",
            "memory/memory.usage_in_bytes",
        ),
    ] {
        // `max` (v2) does not parse and v1 writes a huge number for "no limit": both mean none.
        if let (Some(l), Some(u)) = (read(limit), read(usage)) {
            if l < (1 << 60) {
                return Some(Available {
                    bytes: l.saturating_sub(u),
                    source: format!("the cgroup limit {}", root.join(limit).display()),
                });
            }
        }
    }
    None
}

/// Bytes as a short human figure (`1.5 GiB`).
pub fn human(bytes: u128) -> String {
    const UNITS: [&str; 7] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = bytes as f64;
    let mut unit = 0;
    while v >= 1024.0 && unit + 1 < UNITS.len() {
        v /= 1024.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{bytes} B")
    } else {
        format!("{v:.1} {}", UNITS[unit])
    }
}

/// Refuses to reserve `bytes` for `what` when more than `available` is needed. `what_fits` gets
/// the available bytes and says which setting would fit (`replay_capacity: 250000 fits`).
pub fn ensure_fits_in(
    available: Option<&Available>,
    what: &str,
    bytes: u128,
    what_fits: impl FnOnce(u64) -> String,
) -> Result<()> {
    match available {
        Some(a) if bytes > a.bytes as u128 => anyhow::bail!(
            "{what} needs {} but only {} is available ({}): {}",
            human(bytes),
            human(a.bytes as u128),
            a.source,
            what_fits(a.bytes)
        ),
        _ => Ok(()),
    }
}

/// Like [`ensure_fits_in`], for an estimate that is only a lower bound of what will be reserved:
/// refused already when it needs more than half the available memory (the other half is the
/// margin for what the estimate leaves out), so a lower bound that only just passes can never
/// end in an allocation abort.
pub fn ensure_lower_bound_fits_in(
    available: Option<&Available>,
    what: &str,
    bytes: u128,
    what_fits: impl FnOnce(u64) -> String,
) -> Result<()> {
    match available {
        Some(a) if bytes > (a.bytes / 2) as u128 => anyhow::bail!(
            "{what} needs at least {} but only {} is available ({}), and an estimate that is a lower bound may claim at most half of that: {}",
            human(bytes),
            human(a.bytes as u128),
            a.source,
            what_fits(a.bytes)
        ),
        _ => Ok(()),
    }
}

/// [`ensure_lower_bound_fits_in`] against this machine's [`available`] memory.
pub fn ensure_lower_bound_fits(
    what: &str,
    bytes: u128,
    what_fits: impl FnOnce(u64) -> String,
) -> Result<()> {
    ensure_lower_bound_fits_in(available().as_ref(), what, bytes, what_fits)
}

/// [`ensure_fits_in`] against this machine's [`available`] memory.
pub fn ensure_fits(what: &str, bytes: u128, what_fits: impl FnOnce(u64) -> String) -> Result<()> {
    ensure_fits_in(available().as_ref(), what, bytes, what_fits)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lower_bound_keeps_half_the_memory_as_its_margin() {
        let a = Available {
            bytes: 1000,
            source: "test".into(),
        };
        assert!(ensure_lower_bound_fits_in(Some(&a), "x", 500, |_| String::new()).is_ok());
        // 96 % of the memory: a plain check passes, the lower bound does not.
        assert!(ensure_fits_in(Some(&a), "x", 960, |_| String::new()).is_ok());
        let e = ensure_lower_bound_fits_in(Some(&a), "x", 960, |_| "fits".into())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("at most half") && e.contains("is available (test)"),
            "{e}"
        );
    }

    #[test]
    fn reads_mem_available_in_bytes() {
        let text = "MemTotal:       24683532 kB\nMemFree: 1 kB\nMemAvailable:   23664972 kB\n";
        assert_eq!(mem_available(text), Some(23664972 * 1024));
        assert_eq!(mem_available("MemTotal: 5 kB\n"), None);
        assert_eq!(mem_available("MemAvailable: x kB\n"), None);
    }

    #[test]
    fn a_cgroup_limit_below_meminfo_is_the_headroom() {
        let dir = std::env::temp_dir().join(format!("rlrt-cgroup-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("memory.max"), "1073741824\n").unwrap();
        std::fs::write(dir.join("memory.current"), "73741824\n").unwrap();
        let a = cgroup_headroom(&dir).unwrap();
        assert_eq!(a.bytes, 1_000_000_000);
        std::fs::write(dir.join("memory.max"), "max\n").unwrap();
        assert_eq!(cgroup_headroom(&dir), None);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn too_much_is_refused_with_what_fits_and_enough_passes() {
        let a = Available {
            bytes: 1 << 30,
            source: "test".into(),
        };
        let e = ensure_fits_in(Some(&a), "a buffer", 3 << 30, |b| format!("{} fit", b / 8))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("a buffer needs 3.0 GiB but only 1.0 GiB is available (test)"),
            "{e}"
        );
        assert!(e.contains("134217728 fit"), "{e}");
        assert!(ensure_fits_in(Some(&a), "a buffer", 1 << 30, |_| String::new()).is_ok());
        assert!(ensure_fits_in(None, "a buffer", u128::MAX, |_| String::new()).is_ok());
    }
}
