//! Reading run directories: which repetitions and Train stages they hold, with what seed and
//! configuration, and their `episodes.csv` / `eval.csv` tables.
//!
//! A run directory (written by `rlrt run`) holds `run.ron` and `meta.json`; with one repetition
//! its stages are `RUN_DIR/<stage>/`, with several they are `RUN_DIR/rep-<k>/<stage>/`, and
//! repetition k ran with seed `seed + k` (`seed` from `run.ron`). A Train stage is a stage
//! directory with an `episodes.csv`. Rows with a non-finite number (`inf`, `NaN`) in a column
//! the report uses are left out, with a warning naming the file and line.

use crate::config;
use anyhow::{bail, Context, Result};
use serde_json::Value;
use std::hash::Hasher;
use std::path::{Path, PathBuf};

/// Rows named one by one in a warning about left-out rows; the rest are counted.
const NAMED_ROWS: usize = 5;

/// One training episode (a row of `episodes.csv`).
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// Episode number (1-based, cumulative within the stage).
    pub episode: f64,
    /// Env steps (agent decisions) done by the end of the episode (cumulative).
    pub env_steps: f64,
    /// Env steps done when the episode started: `env_steps − length` where `length` is
    /// recorded, else the previous line's `env_steps` (0 for the first line).
    pub start_steps: f64,
    /// Wall time by the end of the episode, seconds since the stage started (cumulative).
    pub wall_time_s: f64,
    /// The episode's (unshaped) return.
    pub ret: f64,
    /// The episode's return with the shaping rewards, when the stage has a shaper.
    pub shaped_return: Option<f64>,
    /// Env frames of the episode (decisions × action repeat), when recorded.
    pub frames: Option<f64>,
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

/// Where a Train stage came from: its run directory, scenario, seed and configuration.
#[derive(Debug, Clone, Default)]
pub struct Provenance {
    /// The run directory, as given.
    pub run_dir: PathBuf,
    /// The scenario's name: `name` in `run.ron`, else the file stem of `scenario_file` in
    /// `meta.json`, else the run directory's name.
    pub scenario: String,
    /// The repetition's seed, when `run.ron` (or `meta.json`) records the run's seed.
    pub seed: Option<u64>,
    /// The stage's position in `run.ron`'s `stages`.
    pub stage_index: Option<usize>,
    /// The stage's entry in `run.ron` (see [`config`]); `None` when `run.ron` lacks it.
    pub stage_config: Option<Value>,
    /// The scenario's `env` entry.
    pub env_config: Option<Value>,
    /// Env frames per decision from the stage's view (`ActionRepeat(n)`; 1 without one).
    pub action_repeat: u64,
    /// Decisions of uniformly random actions before the agent learns (see
    /// [`config::warmup`]).
    pub warmup: u64,
    /// Where [`Provenance::warmup`] came from.
    pub warmup_source: config::WarmupSource,
    /// The stage named by the stage's `seed_from` in `run.ron`, when it has one.
    pub seed_from: Option<String>,
    /// The whole scenario of `run.ron` (for deciding whether two stages share random streams).
    pub scenario_config: Option<Value>,
}

/// The metrics of one Train stage in one repetition.
#[derive(Debug, Clone)]
pub struct StageRun {
    /// The stage's name.
    pub stage: String,
    /// The stage directory.
    pub dir: PathBuf,
    /// `episodes.csv`, in order, without rows left out for non-finite values.
    pub episodes: Vec<Episode>,
    /// `eval.csv`, in order (empty when the stage has none).
    pub evals: Vec<Evaluation>,
    /// `shaping.csv`'s `episode` and `shaping` (Σ F) columns, when the stage has one.
    pub shaping_log: Option<Vec<(f64, f64)>>,
    /// Where it came from.
    pub provenance: Provenance,
    /// A hash of `episodes.csv`'s bytes: a stage reused from the artifact cache (hard-linked
    /// or copied) has the same one as the stage it was stored from.
    pub fingerprint: u64,
}

/// A parsed CSV table: header and rows of optional numbers (an empty cell is `None`).
#[derive(Debug, Clone)]
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows, one cell per column.
    pub rows: Vec<Vec<Option<f64>>>,
    /// The line of the file each row starts on (the header is line 1).
    pub lines: Vec<u64>,
    /// A hash of the file's bytes.
    pub fingerprint: u64,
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

    /// Index of column `name`, when the table has it.
    pub fn optional(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }
}

/// Reads a CSV file of numbers with a header line. Empty cells are `None`; anything else must
/// parse as a number (`inf` and `NaN` do). Errors name the file and the line.
pub fn read_table(path: &Path) -> Result<Table> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    hasher.write(&bytes);
    let mut reader = csv::ReaderBuilder::new()
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(bytes.as_slice());
    let header: Vec<String> = reader
        .headers()
        .with_context(|| format!("reading {}", path.display()))?
        .iter()
        .map(String::from)
        .collect();
    if header.is_empty() {
        bail!("{} is empty: expected a header line", path.display())
    }
    let (mut rows, mut lines) = (Vec::new(), Vec::new());
    for record in reader.records() {
        let record = record.with_context(|| format!("reading {}", path.display()))?;
        let line = record.position().map_or(0, |p| p.line());
        if record.len() != header.len() {
            bail!(
                "{} line {line}: {} cells, but the header has {} columns",
                path.display(),
                record.len(),
                header.len()
            );
        }
        let row = record
            .iter()
            .enumerate()
            .map(|(c, cell)| {
                if cell.is_empty() {
                    Ok(None)
                } else {
                    cell.parse::<f64>().map(Some).with_context(|| {
                        format!(
                            "{} line {line}: `{cell}` in column `{}` is not a number",
                            path.display(),
                            header[c]
                        )
                    })
                }
            })
            .collect::<Result<Vec<_>>>()?;
        rows.push(row);
        lines.push(line);
    }
    Ok(Table {
        header,
        rows,
        lines,
        fingerprint: hasher.finish(),
    })
}

/// The rows of a table left out for non-finite values, for one warning per file.
struct LeftOut<'a> {
    path: &'a Path,
    rows: Vec<String>,
}

impl<'a> LeftOut<'a> {
    fn new(path: &'a Path) -> Self {
        LeftOut {
            path,
            rows: Vec::new(),
        }
    }

    /// The finite value of a required cell; `None` (and the row noted) when it is not finite;
    /// an error when it is empty.
    fn required(&mut self, t: &Table, row: usize, col: usize) -> Result<Option<f64>> {
        let v = t.rows[row][col].with_context(|| {
            format!(
                "{} line {}: column `{}` is empty",
                self.path.display(),
                t.lines[row],
                t.header[col]
            )
        })?;
        if v.is_finite() {
            Ok(Some(v))
        } else {
            self.rows
                .push(format!("line {} (`{}` = {v})", t.lines[row], t.header[col]));
            Ok(None)
        }
    }

    fn warn(self, warnings: &mut Vec<String>) {
        if self.rows.is_empty() {
            return;
        }
        let more = self.rows.len().saturating_sub(NAMED_ROWS);
        let mut named = self.rows[..self.rows.len().min(NAMED_ROWS)].join(", ");
        if more > 0 {
            named += &format!(" and {more} more");
        }
        warnings.push(format!(
            "{}: {} row(s) with a non-finite value left out: {named}",
            self.path.display(),
            self.rows.len()
        ));
    }
}

/// A finite optional cell (a non-finite one reads as missing).
fn finite(t: &Table, row: usize, col: Option<usize>) -> Option<f64> {
    col.and_then(|c| t.rows[row][c]).filter(|v| v.is_finite())
}

/// Reads `episodes.csv`, leaving out rows whose episode, env steps, wall time or return is not
/// finite (with a warning in `warnings`); returns the episodes and the file's fingerprint.
pub fn read_episodes(path: &Path, warnings: &mut Vec<String>) -> Result<(Vec<Episode>, u64)> {
    let t = read_table(path)?;
    let [episode, env_steps, wall, ret] =
        ["episode", "env_steps", "wall_time_s", "return"].map(|c| t.column(path, c));
    let required = [episode?, env_steps?, wall?, ret?];
    let optional = [
        "shaped_return",
        "frames",
        "env_time_s",
        "shaper_time_s",
        "agent_time_s",
    ]
    .map(|c| t.optional(c));
    let length = t.optional("length");
    let mut left_out = LeftOut::new(path);
    let mut episodes = Vec::with_capacity(t.rows.len());
    'rows: for r in 0..t.rows.len() {
        let previous = if r == 0 {
            Some(0.0)
        } else {
            finite(&t, r - 1, Some(required[1]))
        };
        let mut v = [0.0; 4];
        for (slot, &col) in v.iter_mut().zip(&required) {
            match left_out.required(&t, r, col)? {
                Some(x) => *slot = x,
                None => continue 'rows,
            }
        }
        let [shaped_return, frames, env_time_s, shaper_time_s, agent_time_s] =
            optional.map(|c| finite(&t, r, c));
        let start_steps = finite(&t, r, length)
            .map(|l| v[1] - l)
            .or(previous)
            .unwrap_or(v[1]);
        episodes.push(Episode {
            episode: v[0],
            env_steps: v[1],
            start_steps,
            wall_time_s: v[2],
            ret: v[3],
            shaped_return,
            frames,
            env_time_s,
            shaper_time_s,
            agent_time_s,
        });
    }
    left_out.warn(warnings);
    Ok((episodes, t.fingerprint))
}

/// Reads `eval.csv`, leaving out rows with a non-finite number (with a warning).
pub fn read_evals(path: &Path, warnings: &mut Vec<String>) -> Result<Vec<Evaluation>> {
    let t = read_table(path)?;
    let [episode, env_steps, wall, mean] =
        ["episode", "env_steps", "wall_time_s", "mean_return"].map(|c| t.column(path, c));
    let cols = [episode?, env_steps?, wall?, mean?];
    let mut left_out = LeftOut::new(path);
    let mut evals = Vec::with_capacity(t.rows.len());
    'rows: for r in 0..t.rows.len() {
        let mut v = [0.0; 4];
        for (slot, &col) in v.iter_mut().zip(&cols) {
            match left_out.required(&t, r, col)? {
                Some(x) => *slot = x,
                None => continue 'rows,
            }
        }
        evals.push(Evaluation {
            episode: v[0],
            env_steps: v[1],
            wall_time_s: v[2],
            mean_return: v[3],
        });
    }
    left_out.warn(warnings);
    Ok(evals)
}

/// Reads the `episode` and `shaping` (Σ F) columns of a `shaping.csv`; rows with an empty or
/// non-finite cell in either are left out.
pub fn read_shaping_log(path: &Path) -> Result<Vec<(f64, f64)>> {
    let t = read_table(path)?;
    let (episode, shaping) = (t.column(path, "episode")?, t.column(path, "shaping")?);
    Ok(t.rows
        .iter()
        .filter_map(|r| Some((r[episode]?, r[shaping]?)))
        .filter(|(e, f)| e.is_finite() && f.is_finite())
        .collect())
}

/// The repetition directories of a run directory with their index k: `rep-<k>` folders in order
/// of k, or the run directory itself (and `None`) when it has none.
pub fn repetition_dirs(run_dir: &Path) -> Result<Vec<(Option<u64>, PathBuf)>> {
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
        vec![(None, run_dir.to_path_buf())]
    } else {
        reps.into_iter().map(|(k, p)| (Some(k), p)).collect()
    })
}

/// The scenario's name for labels: `name` in `run.ron`, else the stem of `meta.json`'s
/// `scenario_file`, else the run directory's name.
fn scenario_name(run_dir: &Path, scenario: &Value, meta: Option<&Value>) -> String {
    config::scenario_name(scenario)
        .or_else(|| {
            let file = meta?.get("scenario_file")?.as_str()?;
            Some(Path::new(file).file_stem()?.to_string_lossy().into_owned())
        })
        .or_else(|| {
            let dir = std::fs::canonicalize(run_dir).ok()?;
            Some(dir.file_name()?.to_string_lossy().into_owned())
        })
        .unwrap_or_else(|| "run".into())
}

/// Reads every Train stage of every repetition of a run directory, checking first that it is
/// one (`run.ron` present), repetitions in order and, within one, stages in the scenario's
/// order. Errors name the path and what was expected there; rows left out go to `warnings`.
pub fn read_run_dir(run_dir: &Path, warnings: &mut Vec<String>) -> Result<Vec<StageRun>> {
    if !run_dir.is_dir() {
        bail!(
            "{} is not a run directory: it does not exist or is not a directory (expected a directory written by `rlrt run`)",
            run_dir.display()
        );
    }
    let run_ron = run_dir.join("run.ron");
    if !run_ron.is_file() {
        bail!(
            "{} is not a run directory: it has no run.ron (expected a directory written by `rlrt run`, holding run.ron, meta.json and one folder per stage)",
            run_dir.display()
        );
    }
    let scenario = config::read(&run_ron)?;
    let meta: Option<Value> = std::fs::read(run_dir.join("meta.json"))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok());
    let name = scenario_name(run_dir, &scenario, meta.as_ref());
    let base_seed = config::seed(&scenario).or_else(|| meta.as_ref()?.get("seed")?.as_u64());
    let mut runs = Vec::new();
    for (k, rep) in repetition_dirs(run_dir)? {
        for (index, stage, dir) in train_stage_dirs(&rep, &scenario)? {
            let provenance = Provenance {
                run_dir: run_dir.to_path_buf(),
                scenario: name.clone(),
                seed: base_seed.map(|s| s + k.unwrap_or(0)),
                ..stage_provenance(&scenario, &stage, index)
            };
            runs.push(read_stage(stage, dir, provenance, warnings)?);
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

/// The Train stages of repetition directory `rep` (those with an `episodes.csv`): each stage's
/// position in `scenario` (`usize::MAX` when it has none), name and directory, in the
/// scenario's order.
fn train_stage_dirs(rep: &Path, scenario: &Value) -> Result<Vec<(usize, String, PathBuf)>> {
    let mut stages: Vec<(usize, String, PathBuf)> = std::fs::read_dir(rep)
        .with_context(|| format!("listing {}", rep.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("episodes.csv").is_file())
        .map(|p| {
            let stage = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let index = config::stage(scenario, &stage).map_or(usize::MAX, |(i, _)| i);
            (index, stage, p)
        })
        .collect();
    stages.sort();
    Ok(stages)
}

/// What `scenario` says of its stage `stage` at position `index` (`usize::MAX`: none): its
/// entry, warm-up, `seed_from` and action repeat, and the env. The run directory, scenario
/// name and seed are left to the caller.
fn stage_provenance(scenario: &Value, stage: &str, index: usize) -> Provenance {
    let stage_config = config::stage(scenario, stage).map(|(_, s)| s.clone());
    let (warmup, warmup_source) = stage_config
        .as_ref()
        .map_or((0, config::WarmupSource::None), config::warmup);
    Provenance {
        warmup,
        warmup_source,
        seed_from: stage_config.as_ref().and_then(config::seed_from),
        scenario_config: Some(scenario.clone()),
        stage_index: (index != usize::MAX).then_some(index),
        action_repeat: stage_config.as_ref().map_or(1, config::action_repeat),
        stage_config,
        env_config: config::env(scenario).cloned(),
        ..Provenance::default()
    }
}

/// Reads the tables of Train stage `stage` in `dir` (`episodes.csv`, and `eval.csv` and
/// `shaping.csv` where present); rows left out go to `warnings`.
fn read_stage(
    stage: String,
    dir: PathBuf,
    provenance: Provenance,
    warnings: &mut Vec<String>,
) -> Result<StageRun> {
    let (episodes, fingerprint) = read_episodes(&dir.join("episodes.csv"), warnings)?;
    let eval_path = dir.join("eval.csv");
    let evals = if eval_path.is_file() {
        read_evals(&eval_path, warnings)?
    } else {
        Vec::new()
    };
    let shaping_path = dir.join("shaping.csv");
    let shaping_log = if shaping_path.is_file() {
        Some(read_shaping_log(&shaping_path)?)
    } else {
        None
    };
    Ok(StageRun {
        stage,
        dir,
        episodes,
        evals,
        shaping_log,
        provenance,
        fingerprint,
    })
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

    const HEADER: &str = "episode,env_steps,wall_time_s,return,length,shaped_return,loss,epsilon,mean_q,steps_per_s,env_time_s,shaper_time_s,agent_time_s";

    #[test]
    fn reads_episodes_with_missing_cells() {
        let d = tmp("episodes");
        let p = d.join("episodes.csv");
        std::fs::write(
            &p,
            format!("{HEADER}\n1,10,0.5,10,10,,,,,20,0.1,0,0.2\n2,25,1.5,15,15,,0.3,,,15,,,\n"),
        )
        .unwrap();
        let mut w = Vec::new();
        let (e, _) = read_episodes(&p, &mut w).unwrap();
        assert_eq!(e.len(), 2);
        assert_eq!(
            (e[1].episode, e[1].env_steps, e[1].wall_time_s, e[1].ret),
            (2.0, 25.0, 1.5, 15.0)
        );
        assert_eq!(e[0].env_time_s, Some(0.1));
        // Start of an episode: env_steps − length (10 − 10, 25 − 15).
        assert_eq!((e[0].start_steps, e[1].start_steps), (0.0, 10.0));
        assert_eq!(e[1].env_time_s, None);
        assert_eq!((e[0].frames, e[0].shaped_return), (None, None));
        assert!(w.is_empty(), "{w:?}");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn non_finite_rows_are_left_out_with_a_warning() {
        let d = tmp("inf");
        let p = d.join("episodes.csv");
        std::fs::write(
            &p,
            format!(
                "{HEADER},frames\n1,10,0.5,10,10,12,,,,20,0.1,0,0.2,30\n2,20,1.0,inf,10,,,,,20,0.1,0,0.2,30\n3,30,1.5,NaN,10,,,,,20,0.1,0,0.2,30\n4,40,2.0,7,10,inf,,,,20,0.1,0,0.2,30\n"
            ),
        )
        .unwrap();
        let mut w = Vec::new();
        let (e, _) = read_episodes(&p, &mut w).unwrap();
        assert_eq!(e.iter().map(|e| e.ret).collect::<Vec<_>>(), vec![10.0, 7.0]);
        assert_eq!((e[0].frames, e[0].shaped_return), (Some(30.0), Some(12.0)));
        assert_eq!(
            e[1].shaped_return, None,
            "a non-finite optional cell is missing"
        );
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].contains("episodes.csv")
                && w[0].contains("line 3 (`return` = inf)")
                && w[0].contains("line 4 (`return` = NaN)"),
            "{w:?}"
        );
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn bad_cells_name_file_line_and_column() {
        let d = tmp("bad");
        let p = d.join("episodes.csv");
        let mut w = Vec::new();
        std::fs::write(&p, "episode,env_steps,wall_time_s,return\n1,2,3,x\n").unwrap();
        let e = format!("{:#}", read_episodes(&p, &mut w).unwrap_err());
        assert!(
            e.contains("line 2") && e.contains("`return`") && e.contains("episodes.csv"),
            "{e}"
        );
        std::fs::write(&p, "episode,env_steps,wall_time_s\n1,2,3\n").unwrap();
        let e = format!("{:#}", read_episodes(&p, &mut w).unwrap_err());
        assert!(e.contains("no `return` column"), "{e}");
        std::fs::write(&p, "episode,env_steps,wall_time_s,return\n1,2,3\n").unwrap();
        let e = format!("{:#}", read_episodes(&p, &mut w).unwrap_err());
        assert!(e.contains("line 2: 3 cells, but the header has 4"), "{e}");
        std::fs::write(&p, "").unwrap();
        let e = format!("{:#}", read_episodes(&p, &mut w).unwrap_err());
        assert!(e.contains("is empty"), "{e}");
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
            .map(|(k, p)| (*k, p.file_name().unwrap().to_string_lossy().into_owned()))
            .collect();
        assert_eq!(
            names,
            [
                (Some(1), "rep-1".to_string()),
                (Some(2), "rep-2".into()),
                (Some(10), "rep-10".into())
            ]
        );
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn run_dirs_give_seeds_scenario_names_and_configs() {
        let d = tmp("run");
        std::fs::write(
            d.join("run.ron"),
            "(seed: 5, env: CartPole(), stages: [Train(name: \"t\", view: [ActionRepeat(2), ActionRepeat(3)], agent: Random())])",
        )
        .unwrap();
        std::fs::write(
            d.join("meta.json"),
            r#"{"scenario_file": "/x/compare.ron"}"#,
        )
        .unwrap();
        for k in [0, 1] {
            let s = d.join(format!("rep-{k}/t"));
            std::fs::create_dir_all(&s).unwrap();
            std::fs::write(
                s.join("episodes.csv"),
                format!("{HEADER}\n1,10,0.5,{k},10,,,,,20,0.1,0,0.2\n"),
            )
            .unwrap();
        }
        let mut w = Vec::new();
        let runs = read_run_dir(&d, &mut w).unwrap();
        assert_eq!(runs.len(), 2);
        let p = &runs[1].provenance;
        assert_eq!(
            (p.scenario.as_str(), p.seed, p.stage_index, p.action_repeat),
            ("compare", Some(6), Some(0), 6)
        );
        assert!(p.stage_config.is_some() && p.env_config.is_some());
        assert_ne!(runs[0].fingerprint, runs[1].fingerprint);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
