//! A Train stage's checkpoint: the agent's full state and the runner's counters, written beside
//! the old one and swapped in, verified and recovered on resume.
//!
//! `checkpoint/agent/` is whatever [`Agent::save`] writes; `checkpoint/runner.json` holds the
//! runner's counters, the data rows of every table of the stage when it was written, and a
//! BLAKE3 checksum of every file under `agent/`, with a checksum of its own over all of that.
//! A new checkpoint is written into `checkpoint.tmp/`, then `checkpoint/` becomes
//! `checkpoint.old/`, `checkpoint.tmp/` becomes `checkpoint/`, and `checkpoint.old/` goes: a kill
//! at any point leaves one complete checkpoint that [`restore`] finds.

use anyhow::{bail, Context, Result};
use rlrt_core::Agent;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The runner's counters stored with each checkpoint.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub(super) struct Progressed {
    /// Training episodes done.
    pub episodes: u64,
    /// Agent decisions done.
    pub env_steps: u64,
    /// Wall time spent in the stage so far, over all resumes.
    pub wall_time_s: f64,
    /// `true` once the evaluation after the budget was spent is in `eval.csv`.
    #[serde(default)]
    pub final_eval_done: bool,
    /// Data rows of every CSV table in the stage directory (the runner's and the components'
    /// own, e.g. `learn.csv`, `shaping.csv`) when the checkpoint was written.
    #[serde(default)]
    pub tables: BTreeMap<String, u64>,
    /// BLAKE3 of every file under `agent/`, by path relative to it.
    #[serde(default)]
    pub files: BTreeMap<String, String>,
}

/// `runner.json`: the counters, and a checksum over their exact text.
#[derive(Serialize, Deserialize)]
struct Sealed<'a> {
    #[serde(borrow)]
    progress: &'a serde_json::value::RawValue,
    blake3: String,
}

/// The checkpoint folder of the stage in `stage_dir`.
pub(super) fn dir(stage_dir: &Path) -> PathBuf {
    stage_dir.join("checkpoint")
}

/// Writes a checkpoint of `agent` and `at` for the stage in `stage_dir` (see the module docs).
pub(super) fn save(stage_dir: &Path, agent: &dyn Agent, at: &Progressed) -> Result<()> {
    let ckpt = dir(stage_dir);
    let (tmp, old) = (ckpt.with_extension("tmp"), ckpt.with_extension("old"));
    remove_dir(&tmp)?;
    std::fs::create_dir_all(tmp.join("agent"))
        .with_context(|| format!("creating {}", tmp.join("agent").display()))?;
    agent
        .save(&tmp.join("agent"))
        .with_context(|| format!("saving the agent's checkpoint into {}", tmp.display()))?;
    let mut at = at.clone();
    at.tables = table_rows(stage_dir)?;
    at.files = checksums(&tmp.join("agent"))?;
    let progress = serde_json::to_string_pretty(&at)?;
    let sealed = Sealed {
        blake3: blake3::hash(progress.as_bytes()).to_hex().to_string(),
        progress: &serde_json::value::RawValue::from_string(progress)?,
    };
    crate::rundir::write_atomic(&tmp.join("runner.json"), &serde_json::to_vec(&sealed)?)?;
    remove_dir(&old)?;
    if ckpt.exists() {
        rename(&ckpt, &old)?;
    }
    rename(&tmp, &ckpt)?;
    remove_dir(&old)
}

/// Restores the stage in `stage_dir` to its checkpoint: finds a complete one (recovering an
/// interrupted rotation), verifies it, and cuts every table back to the rows it recorded. With no
/// checkpoint, the tables of an earlier attempt are emptied and `None` is returned. The agent's
/// own state is then loaded from [`dir`]`/agent` by the caller. A checkpoint without the seal
/// (the older form of `runner.json`) is refused unless `accept_unverified`.
pub(super) fn restore(stage_dir: &Path, accept_unverified: bool) -> Result<Option<Progressed>> {
    let ckpt = dir(stage_dir);
    if !ckpt.exists() {
        recover_rotation(&ckpt, accept_unverified)?;
    }
    if !ckpt.exists() {
        let empty = table_rows(stage_dir)?.into_keys().map(|k| (k, 0)).collect();
        truncate_tables(stage_dir, &empty)?;
        return Ok(None);
    }
    let at = verify(&ckpt, accept_unverified)?;
    truncate_tables(stage_dir, &at.tables)?;
    Ok(Some(at))
}

/// After a kill inside [`save`]'s rotation, `checkpoint/` is gone and `checkpoint.tmp/` (newer)
/// or `checkpoint.old/` holds a complete checkpoint: the first that verifies becomes `checkpoint/`.
fn recover_rotation(ckpt: &Path, accept_unverified: bool) -> Result<()> {
    let mut failures = Vec::new();
    for candidate in [ckpt.with_extension("tmp"), ckpt.with_extension("old")] {
        if !candidate.exists() {
            continue;
        }
        match verify(&candidate, accept_unverified) {
            Ok(_) => {
                tracing::warn!(
                    "{} is missing: continuing from {} (a checkpoint rotation was interrupted)",
                    ckpt.display(),
                    candidate.display()
                );
                return rename(&candidate, ckpt);
            }
            Err(e) => failures.push(format!("{}: {e:#}", candidate.display())),
        }
    }
    if !failures.is_empty() {
        bail!(
            "{} is missing and no earlier checkpoint is usable ({}); remove the `checkpoint*` folders of the stage to restart it from episode 0",
            ckpt.display(),
            failures.join("; ")
        );
    }
    Ok(())
}

/// Reads a checkpoint's `runner.json` and checks it and every agent file against their checksums.
/// A `runner.json` without its seal is refused unless `accept_unverified`.
fn verify(ckpt: &Path, accept_unverified: bool) -> Result<Progressed> {
    let path = ckpt.join("runner.json");
    let restart = format!(
        "remove {} to restart the stage from episode 0",
        ckpt.display()
    );
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => bail!(
            "{} has no runner.json (the agent's state without the runner's counters); {restart}",
            ckpt.display()
        ),
        Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
    };
    let at: Progressed = match serde_json::from_slice::<Sealed>(&bytes) {
        Ok(sealed) => {
            let text = sealed.progress.get();
            if blake3::hash(text.as_bytes()).to_hex().as_str() != sealed.blake3 {
                bail!(
                    "{} does not match its checksum (edited or damaged); {restart}",
                    path.display()
                );
            }
            serde_json::from_str(text)
                .with_context(|| format!("{} is damaged; {restart}", path.display()))?
        }
        // A checkpoint written before runner.json was sealed: its counters, unverified.
        Err(_) => match serde_json::from_slice::<Progressed>(&bytes) {
            Ok(_) if !accept_unverified => bail!(
                "{} carries no checksum (the older, unsealed form, or rewritten by hand): its counters and the agent's files cannot be verified, and resuming from wrong counters duplicates or loses episodes. Resume with `rlrt run --resume RUN_DIR --accept-unverified` to trust it anyway, or {restart}",
                path.display()
            ),
            Ok(at) => {
                tracing::warn!(
                    "{} carries no checksum: resuming unverified, as --accept-unverified asked",
                    path.display()
                );
                at
            }
            Err(e) => bail!("{} is damaged ({e}); {restart}", path.display()),
        },
    };
    let agent = ckpt.join("agent");
    let found = checksums(&agent)?;
    for (file, sum) in &at.files {
        match found.get(file) {
            None => bail!(
                "{} is missing from the checkpoint; {restart}",
                agent.join(file).display()
            ),
            Some(s) if s != sum => bail!(
                "{} does not match the checksum in {} (damaged); {restart}",
                agent.join(file).display(),
                path.display()
            ),
            Some(_) => {}
        }
    }
    Ok(at)
}

/// BLAKE3 of every file under `dir`, keyed by its path relative to `dir`.
fn checksums(dir: &Path) -> Result<BTreeMap<String, String>> {
    let mut sums = BTreeMap::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(d) = pending.pop() {
        let entries = match std::fs::read_dir(&d) {
            Ok(e) => e,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => return Err(e).with_context(|| format!("listing {}", d.display())),
        };
        for entry in entries {
            let path = entry?.path();
            let kind = std::fs::symlink_metadata(&path)?.file_type();
            if kind.is_dir() {
                pending.push(path);
            } else if kind.is_file() {
                let mut hasher = blake3::Hasher::new();
                let file = std::fs::File::open(&path)
                    .with_context(|| format!("reading {}", path.display()))?;
                hasher
                    .update_reader(file)
                    .with_context(|| format!("reading {}", path.display()))?;
                let rel = path.strip_prefix(dir).unwrap_or(&path);
                sums.insert(
                    rel.to_string_lossy().into_owned(),
                    hasher.finalize().to_hex().to_string(),
                );
            }
        }
    }
    Ok(sums)
}

/// The data rows of every `*.csv` in `dir`.
fn table_rows(dir: &Path) -> Result<BTreeMap<String, u64>> {
    let mut rows = BTreeMap::new();
    let entries = std::fs::read_dir(dir).with_context(|| format!("listing {}", dir.display()))?;
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.ends_with(".csv") {
            rlrt_core::files::refuse_symlink(&e.path())?;
            let bytes = std::fs::read(e.path())
                .with_context(|| format!("reading {}", e.path().display()))?;
            let n = rlrt_core::metrics::data_rows(&bytes)
                .with_context(|| format!("reading {}", e.path().display()))?;
            rows.insert(name, n);
        }
    }
    Ok(rows)
}

/// Cuts every table named in `tables` back to its recorded data rows (before any component opens
/// them), so a resumed stage has no duplicated rows. A table with fewer rows than recorded was
/// cut by something else: that is an error, not a silent gap.
fn truncate_tables(dir: &Path, tables: &BTreeMap<String, u64>) -> Result<()> {
    for (name, &rows) in tables {
        let path = dir.join(name);
        rlrt_core::files::refuse_symlink(&path)?;
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound && rows == 0 => continue,
            Err(e) => {
                return Err(e).with_context(|| {
                    format!(
                        "reading {} (the checkpoint recorded {rows} rows)",
                        path.display()
                    )
                })
            }
        };
        let read = |e| anyhow::anyhow!("reading {}: {e}", path.display());
        let have = rlrt_core::metrics::data_rows(&bytes).map_err(read)?;
        anyhow::ensure!(
            have >= rows,
            "{} has {have} data rows but the checkpoint recorded {rows}: rows were lost after it was written; restore the file, or remove the stage folder to run the stage again",
            path.display()
        );
        if have > rows {
            let end = rlrt_core::metrics::rows_end(&bytes, rows).map_err(read)?;
            crate::rundir::write_atomic(&path, &bytes[..end])?;
        }
    }
    Ok(())
}

fn rename(from: &Path, to: &Path) -> Result<()> {
    std::fs::rename(from, to)
        .with_context(|| format!("renaming {} to {}", from.display(), to.display()))
}

/// Removes `dir` (a symlink there is removed itself, its target left alone).
fn remove_dir(dir: &Path) -> Result<()> {
    match std::fs::symlink_metadata(dir) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e).with_context(|| format!("inspecting {}", dir.display())),
        Ok(m) if m.file_type().is_dir() => {
            std::fs::remove_dir_all(dir).with_context(|| format!("removing {}", dir.display()))
        }
        Ok(_) => std::fs::remove_file(dir).with_context(|| format!("removing {}", dir.display())),
    }
}
