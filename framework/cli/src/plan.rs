//! The tasks of a run directory: one per sweep point × repetition, numbered as Slurm array
//! tasks, each with its folder and label.
//!
//! Without a sweep, repetition k of a run with several lives in `RUN_DIR/rep-<k>/` (the run
//! directory itself with one) and is task k. With a sweep, `RUN_DIR/sweep.json` lists the points;
//! point p is a run directory of its own, `RUN_DIR/<label>/` (its `run.ron` is the scenario with
//! the point's overrides), and its repetition k is task `p × repetitions + k`, labelled
//! `<label>/rep-<k>`. Every point runs the same seeds, so points differ only in what was swept.

use crate::sweep::{Axis, Point};
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The file in a run directory that lists its sweep points.
pub const SWEEP_FILE: &str = "sweep.json";

/// `sweep.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SweepFile {
    /// The swept paths and values, as given.
    pub axes: Vec<Axis>,
    /// The points, in task order.
    pub points: Vec<Point>,
}

/// The layout of a run directory.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The run directory.
    pub dir: PathBuf,
    /// The sweep, when the run has one.
    pub sweep: Option<SweepFile>,
    /// Repetitions per point.
    pub reps: u64,
    /// The seed of repetition 0.
    pub seed: u64,
}

/// One array task: a repetition of a point.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// The array task id.
    pub id: usize,
    /// The sweep point's index (0 without a sweep).
    pub point: usize,
    /// The repetition.
    pub rep: u64,
    /// The repetition's seed.
    pub seed: u64,
    /// Where the repetition writes its stages.
    pub dir: PathBuf,
    /// `rep-3` or `omega=0.025/rep-3`.
    pub label: String,
}

impl Plan {
    /// Reads `sweep.json` of `dir`, if any, for a run of `reps` repetitions from `seed`.
    pub fn read(dir: &Path, reps: u64, seed: u64) -> Result<Plan> {
        let path = dir.join(SWEEP_FILE);
        let sweep = if path.exists() {
            let text =
                std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
            Some(serde_json::from_slice(&text).with_context(|| {
                format!(
                    "{} is damaged (expected the sweep points `rlrt run --sweep` wrote)",
                    path.display()
                )
            })?)
        } else {
            None
        };
        Ok(Plan {
            dir: dir.to_path_buf(),
            sweep,
            reps,
            seed,
        })
    }

    /// The number of sweep points (1 without a sweep).
    pub fn points(&self) -> usize {
        self.sweep.as_ref().map_or(1, |s| s.points.len())
    }

    /// The run directory of point `p`: its label's folder, or the run directory itself.
    pub fn point_dir(&self, p: usize) -> PathBuf {
        match &self.sweep {
            Some(s) => self.dir.join(&s.points[p].label),
            None => self.dir.clone(),
        }
    }

    /// Every task, in id order.
    pub fn tasks(&self) -> Vec<Task> {
        let mut tasks = Vec::new();
        for p in 0..self.points() {
            for k in 0..self.reps {
                let point_dir = self.point_dir(p);
                let dir = if self.reps > 1 {
                    point_dir.join(format!("rep-{k}"))
                } else {
                    point_dir
                };
                let rep = format!("rep-{k}");
                let label = match &self.sweep {
                    Some(s) => format!("{}/{rep}", s.points[p].label),
                    None => rep,
                };
                tasks.push(Task {
                    id: tasks.len(),
                    point: p,
                    rep: k,
                    seed: self.seed + k,
                    dir,
                    label,
                });
            }
        }
        tasks
    }
}

/// The inputs of `rlrt report` with the labels of sweep points (`--label DIR=NAME` pairs).
pub type ReportInputs = (Vec<PathBuf>, Vec<(PathBuf, String)>);

/// Run directories for `rlrt report`: a sweep's run directory stands for its points' folders,
/// each labelled by its point (`--label <point dir>=<label>`); other directories stay as given.
pub fn report_inputs(dirs: Vec<PathBuf>) -> Result<ReportInputs> {
    let (mut inputs, mut labels) = (Vec::new(), Vec::new());
    for dir in dirs {
        let plan = Plan::read(&dir, 1, 0)?;
        match plan.sweep {
            Some(s) => {
                for p in s.points {
                    let d = dir.join(&p.label);
                    labels.push((d.clone(), p.label));
                    inputs.push(d);
                }
            }
            None => inputs.push(dir),
        }
    }
    Ok((inputs, labels))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tasks_are_point_major_with_labels_and_folders() {
        let axes = vec![crate::sweep::parse_axis("a.omega=1,2").unwrap()];
        let points = crate::sweep::grid(&axes).unwrap();
        let plan = Plan {
            dir: "r".into(),
            sweep: Some(SweepFile { axes, points }),
            reps: 3,
            seed: 10,
        };
        let t = plan.tasks();
        assert_eq!(t.len(), 6);
        assert_eq!(t[4].label, "omega=2/rep-1");
        assert_eq!((t[4].point, t[4].rep, t[4].seed), (1, 1, 11));
        assert_eq!(t[4].dir, Path::new("r/omega=2/rep-1"));
        let single = Plan {
            dir: "r".into(),
            sweep: None,
            reps: 1,
            seed: 0,
        };
        assert_eq!(single.tasks()[0].dir, Path::new("r"));
    }
}
