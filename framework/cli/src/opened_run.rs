//! An existing run directory, opened: its scenario (one session per sweep point, plugins
//! loaded) and its plan of tasks. `rlrt run` creates and resumes runs through it, `rlrt status`
//! reads them.

use crate::plan::Plan;
use anyhow::{Context, Result};
use rlrt_host::session::{self, Session};
use std::path::{Path, PathBuf};

/// A run directory's scenario and tasks, opened (plugins loaded) or about to be created.
pub struct OpenRun {
    /// The layout.
    pub plan: Plan,
    /// Each sweep point's session (one without a sweep).
    pub points: Vec<Session>,
    /// The scenario's name (for labels, job names and measured sizes).
    pub name: String,
    /// The scenario file the run came from.
    pub scenario_file: PathBuf,
}

/// Opens `dir/run.ron` (relative plugin paths resolve against the original scenario file).
fn open_run_ron(dir: &Path) -> Result<(Session, PathBuf)> {
    let run_ron = dir.join("run.ron");
    let text = std::fs::read_to_string(&run_ron).with_context(|| {
        format!(
            "{} is not a run directory (no readable run.ron)",
            dir.display()
        )
    })?;
    let meta: serde_json::Value = std::fs::read(dir.join("meta.json"))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .unwrap_or_default();
    let origin = meta["scenario_file"]
        .as_str()
        .map(PathBuf::from)
        .filter(|p| p.exists())
        .unwrap_or(run_ron.clone());
    let s = session::open_copy(&run_ron, &origin, text)
        .with_context(|| format!("reading {}", run_ron.display()))?;
    Ok((s, origin))
}

/// Opens an existing run directory: its scenario, sweep points and tasks.
pub fn open_run(dir: &Path) -> Result<OpenRun> {
    let (base, origin) = open_run_ron(dir)?;
    let name = base.scenario.display_name(&origin);
    let plan = Plan::read(dir, base.scenario.repetitions, base.scenario.seed)?;
    let points = match &plan.sweep {
        None => vec![base],
        Some(_) => (0..plan.points())
            .map(|p| open_run_ron(&plan.point_dir(p)).map(|(s, _)| s))
            .collect::<Result<_>>()?,
    };
    Ok(OpenRun {
        plan,
        points,
        name,
        scenario_file: origin,
    })
}
