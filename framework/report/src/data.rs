//! Reading run directories: which repetitions and Train stages they hold, and their
//! `episodes.csv` / `eval.csv` tables.
//!
//! A run directory (written by `rlrt run`) holds `run.ron` and `meta.json`; with one repetition
//! its stages are `RUN_DIR/<stage>/`, with several they are `RUN_DIR/rep-<k>/<stage>/`. A Train
//! stage is a stage directory with an `episodes.csv`.

use anyhow::{bail, Context, Result};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// One training episode (a row of `episodes.csv`).
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// Episode number (1-based, cumulative within the stage).
    pub episode: f64,
    /// Env steps done by the end of the episode (cumulative).
    pub env_steps: f64,
    /// Wall time by the end of the episode, seconds since the stage started (cumulative).
    pub wall_time_s: f64,
    /// The episode's (unshaped) return.
    pub ret: f64,
    /// Seconds spent stepping the env during the episode, when recorded.
    pub env_time_s: Option<f64>,
    /// Seconds spent in the shaper during the episode, when recorded.
    pub shaper_time_s: Option<f64>,
    /// Seconds spent in the agent (act, observe, learn) during the episode, when recorded.
    pub agent_time_s: Option<f64>,
}

/// One greedy evaluation (a row of `eval.csv`).
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// Training episodes done when the evaluation ran.
    pub episode: f64,
    /// Env steps done when the evaluation ran.
    pub env_steps: f64,
    /// Wall time when the evaluation ran, seconds.
    pub wall_time_s: f64,
    /// Mean return over the evaluation episodes.
    pub mean_return: f64,
}

/// The metrics of one Train stage in one repetition.
#[derive(Debug, Clone)]
pub struct StageRun {
    /// The stage's name (the agent's name in a report).
    pub stage: String,
    /// The stage directory.
    pub dir: PathBuf,
    /// `episodes.csv`, in order.
    pub episodes: Vec<Episode>,
    /// `eval.csv`, in order (empty when the stage has none).
    pub evals: Vec<Evaluation>,
}

/// A parsed CSV table: header and rows of optional numbers (an empty cell is `None`).
#[derive(Debug, Clone)]
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows, one cell per column.
    pub rows: Vec<Vec<Option<f64>>>,
}

impl Table {
    /// Index of column `name`, or an error naming `path` and the column.
    pub fn column(&self, path: &Path, name: &str) -> Result<usize> {
        self.header.iter().position(|h| h == name).with_context(|| {
            format!(
                "{} has no `{name}` column (columns: {})",
                path.display(),
                self.header.join(",")
            )
        })
    }
}

/// Reads a CSV file of numbers with a header line. Empty cells are `None`; anything else must
/// parse as a number. Errors name the file and the line.
pub fn read_table(path: &Path) -> Result<Table> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let Some(first) = lines.next() else {
        bail!("{} is empty: expected a header line", path.display())
    };
    let header: Vec<String> = first.split(',').map(|s| s.trim().to_string()).collect();
    let mut rows = Vec::new();
    for (i, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != header.len() {
            bail!(
                "{} line {}: {} cells, but the header has {} columns",
                path.display(),
                i + 2,
                cells.len(),
                header.len()
            );
        }
        let row = cells
            .iter()
            .enumerate()
            .map(|(c, cell)| {
                let cell = cell.trim();
                if cell.is_empty() {
                    Ok(None)
                } else {
                    cell.parse::<f64>().map(Some).with_context(|| {
                        format!(
                            "{} line {}: `{cell}` in column `{}` is not a number",
                            path.display(),
                            i + 2,
                            header[c]
                        )
                    })
                }
            })
            .collect::<Result<Vec<_>>>()?;
        rows.push(row);
    }
    Ok(Table { header, rows })
}

fn required(path: &Path, table: &Table, row: usize, col: usize) -> Result<f64> {
    table.rows[row][col].with_context(|| {
        format!(
            "{} line {}: column `{}` is empty",
            path.display(),
            row + 2,
            table.header[col]
        )
    })
}

/// Reads `episodes.csv`.
pub fn read_episodes(path: &Path) -> Result<Vec<Episode>> {
    let t = read_table(path)?;
    let [episode, env_steps, wall, ret] =
        ["episode", "env_steps", "wall_time_s", "return"].map(|c| t.column(path, c));
    let (episode, env_steps, wall, ret) = (episode?, env_steps?, wall?, ret?);
    let optional = |name: &str| t.header.iter().position(|h| h == name);
    let (env_t, shaper_t, agent_t) = (
        optional("env_time_s"),
        optional("shaper_time_s"),
        optional("agent_time_s"),
    );
    (0..t.rows.len())
        .map(|r| {
            Ok(Episode {
                episode: required(path, &t, r, episode)?,
                env_steps: required(path, &t, r, env_steps)?,
                wall_time_s: required(path, &t, r, wall)?,
                ret: required(path, &t, r, ret)?,
                env_time_s: env_t.and_then(|c| t.rows[r][c]),
                shaper_time_s: shaper_t.and_then(|c| t.rows[r][c]),
                agent_time_s: agent_t.and_then(|c| t.rows[r][c]),
            })
        })
        .collect()
}

/// Reads `eval.csv`.
pub fn read_evals(path: &Path) -> Result<Vec<Evaluation>> {
    let t = read_table(path)?;
    let [episode, env_steps, wall, mean] =
        ["episode", "env_steps", "wall_time_s", "mean_return"].map(|c| t.column(path, c));
    let (episode, env_steps, wall, mean) = (episode?, env_steps?, wall?, mean?);
    (0..t.rows.len())
        .map(|r| {
            Ok(Evaluation {
                episode: required(path, &t, r, episode)?,
                env_steps: required(path, &t, r, env_steps)?,
                wall_time_s: required(path, &t, r, wall)?,
                mean_return: required(path, &t, r, mean)?,
            })
        })
        .collect()
}

/// The repetition directories of a run directory: `rep-<k>` folders in order of k, or the run
/// directory itself when it has none.
pub fn repetition_dirs(run_dir: &Path) -> Result<Vec<PathBuf>> {
    let mut reps: Vec<(u64, PathBuf)> = Vec::new();
    for entry in
        std::fs::read_dir(run_dir).with_context(|| format!("listing {}", run_dir.display()))?
    {
        let entry = entry?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if let Some(k) = name
            .strip_prefix("rep-")
            .and_then(|k| k.parse::<u64>().ok())
        {
            if entry.path().is_dir() {
                reps.push((k, entry.path()));
            }
        }
    }
    reps.sort();
    Ok(if reps.is_empty() {
        vec![run_dir.to_path_buf()]
    } else {
        reps.into_iter().map(|(_, p)| p).collect()
    })
}

/// Reads every Train stage of every repetition of a run directory, checking first that it is
/// one (`run.ron` present), repetitions in order and, within one, stages in the scenario's
/// order. Errors name the path and what was expected there.
pub fn read_run_dir(run_dir: &Path) -> Result<Vec<StageRun>> {
    if !run_dir.is_dir() {
        bail!(
            "{} is not a run directory: it does not exist or is not a directory (expected a directory written by `rlrt run`)",
            run_dir.display()
        );
    }
    if !run_dir.join("run.ron").is_file() {
        bail!(
            "{} is not a run directory: it has no run.ron (expected a directory written by `rlrt run`, holding run.ron, meta.json and one folder per stage)",
            run_dir.display()
        );
    }
    // Stages in the scenario's order: where `name: "<stage>"` first appears in run.ron.
    let run_ron = std::fs::read_to_string(run_dir.join("run.ron"))
        .with_context(|| format!("reading {}", run_dir.join("run.ron").display()))?;
    let order = |dir: &PathBuf| {
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        (
            run_ron
                .find(&format!("name: \"{name}\""))
                .unwrap_or(usize::MAX),
            name,
        )
    };
    let mut runs = Vec::new();
    for rep in repetition_dirs(run_dir)? {
        let mut stages: Vec<PathBuf> = std::fs::read_dir(&rep)
            .with_context(|| format!("listing {}", rep.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.join("episodes.csv").is_file())
            .collect();
        stages.sort_by_cached_key(order);
        for dir in stages {
            let stage = dir
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let episodes = read_episodes(&dir.join("episodes.csv"))?;
            let eval_path = dir.join("eval.csv");
            let evals = if eval_path.is_file() {
                read_evals(&eval_path)?
            } else {
                Vec::new()
            };
            runs.push(StageRun {
                stage,
                dir,
                episodes,
                evals,
            });
        }
    }
    if runs.is_empty() {
        bail!(
            "{} has no training metrics: expected episodes.csv in {}/<stage>/ or {}/rep-<k>/<stage>/ (does the scenario have a Train stage, and has it run?)",
            run_dir.display(),
            run_dir.display(),
            run_dir.display()
        );
    }
    Ok(runs)
}

/// The Train stages of several run directories grouped by stage name (one group per agent, in
/// order of first appearance), each group's repetitions in input order. Stages without a single
/// episode are left out, with a warning for each.
pub fn group_by_stage(
    runs: Vec<StageRun>,
    warnings: &mut Vec<String>,
) -> Vec<(String, Vec<StageRun>)> {
    let mut order: Vec<String> = Vec::new();
    let mut groups: HashMap<String, Vec<StageRun>> = HashMap::new();
    for run in runs {
        if run.episodes.is_empty() {
            warnings.push(format!(
                "{} has no episodes yet; left out",
                run.dir.join("episodes.csv").display()
            ));
            continue;
        }
        if !groups.contains_key(&run.stage) {
            order.push(run.stage.clone());
        }
        groups.entry(run.stage.clone()).or_default().push(run);
    }
    order
        .into_iter()
        .map(|name| {
            let g = groups.remove(&name).unwrap_or_default();
            (name, g)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("rlrt-report-data-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn reads_episodes_with_missing_cells() {
        let d = tmp("episodes");
        let p = d.join("episodes.csv");
        std::fs::write(
            &p,
            "episode,env_steps,wall_time_s,return,length,shaped_return,loss,epsilon,mean_q,steps_per_s,env_time_s,shaper_time_s,agent_time_s\n\
             1,10,0.5,10,10,,,,,20,0.1,0,0.2\n\
             2,25,1.5,15,15,,0.3,,,15,,,\n",
        )
        .unwrap();
        let e = read_episodes(&p).unwrap();
        assert_eq!(e.len(), 2);
        assert_eq!(
            (e[1].episode, e[1].env_steps, e[1].wall_time_s, e[1].ret),
            (2.0, 25.0, 1.5, 15.0)
        );
        assert_eq!(e[0].env_time_s, Some(0.1));
        assert_eq!(e[1].env_time_s, None);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn bad_cells_name_file_line_and_column() {
        let d = tmp("bad");
        let p = d.join("episodes.csv");
        std::fs::write(&p, "episode,env_steps,wall_time_s,return\n1,2,3,x\n").unwrap();
        let e = format!("{:#}", read_episodes(&p).unwrap_err());
        assert!(
            e.contains("line 2") && e.contains("`return`") && e.contains("episodes.csv"),
            "{e}"
        );
        std::fs::write(&p, "episode,env_steps,wall_time_s\n1,2,3\n").unwrap();
        let e = format!("{:#}", read_episodes(&p).unwrap_err());
        assert!(e.contains("no `return` column"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn repetitions_are_ordered_numerically() {
        let d = tmp("reps");
        for k in [10, 2, 1] {
            std::fs::create_dir_all(d.join(format!("rep-{k}"))).unwrap();
        }
        let reps = repetition_dirs(&d).unwrap();
        let names: Vec<_> = reps
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["rep-1", "rep-2", "rep-10"]);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
