//! How long a scenario will take, from the speeds its kind of stages reached in earlier runs on
//! this machine.
//!
//! Earlier runs are the run directories under a folder (`runs/` by default): each `run.ron` is
//! parsed with the current plugins (runs that do not parse are skipped), and each of its stages
//! that completed (`status.json`) gives a speed for its kind:
//!
//! - `Train`: seconds per decision and decisions per episode, for the same env, view, agent
//!   component and shaper component (hyper-parameters aside);
//! - `Collect`: seconds per frame, for the same env, policy and view;
//! - `Fit`: seconds per unit of work (the model's `batches` or `steps`), for the same model
//!   configuration otherwise.
//!
//! A stage's estimate is its budget times that speed: `Steps(n)` × s/decision, `Episodes(n)` ×
//! decisions/episode × s/decision (early episodes are short, so this undercounts long runs),
//! `WallTime(s)` as given, `WallTimeOf(x)` as `x`'s estimate.

use crate::runner::StageStatus;
use crate::scenario::{self, Budget, Scenario, Stage};
use rlrt_core::Registry;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One stage's estimate.
#[derive(Debug, Clone)]
pub struct StageEstimate {
    /// Stage name.
    pub stage: String,
    /// Seconds for one repetition, when a speed is known.
    pub seconds: Option<f64>,
    /// Where the speed came from, in words.
    pub basis: String,
}

/// A scenario's estimate.
#[derive(Debug, Clone)]
pub struct Estimate {
    /// Per stage, in order.
    pub stages: Vec<StageEstimate>,
    /// Repetitions.
    pub repetitions: u64,
    /// Repetitions run at a time.
    pub jobs: u64,
}

impl Estimate {
    /// Seconds of one repetition over the stages with a known speed.
    pub fn per_repetition(&self) -> f64 {
        self.stages.iter().filter_map(|s| s.seconds).sum()
    }

    /// Wall-clock seconds of the whole run: repetitions in rounds of `jobs`, each round as long as
    /// one repetition (parallel repetitions share the cores, so this is a lower bound).
    pub fn total(&self) -> f64 {
        let rounds = self.repetitions.div_ceil(self.jobs.max(1));
        rounds as f64 * self.per_repetition()
    }

    /// Stages without a known speed.
    pub fn unknown(&self) -> Vec<&str> {
        self.stages
            .iter()
            .filter(|s| s.seconds.is_none())
            .map(|s| s.stage.as_str())
            .collect()
    }

    /// The estimate in a few lines, for a terminal.
    pub fn render(&self) -> String {
        let unknown = self.unknown();
        let head = format!(
            "time estimate: {} repetition(s), {} at a time:",
            self.repetitions, self.jobs
        );
        let mut out = if unknown.len() == self.stages.len() {
            format!("{head} unknown (no stage has an earlier run to measure its speed)\n")
        } else {
            format!(
                "{head} {} {} ({} per repetition)\n",
                if unknown.is_empty() {
                    "about"
                } else {
                    "at least"
                },
                duration(self.total()),
                duration(self.per_repetition())
            )
        };
        for s in &self.stages {
            out += &format!(
                "  {:<14} {:>10}  {}\n",
                s.stage,
                s.seconds.map_or("unknown".into(), duration),
                s.basis
            );
        }
        if !unknown.is_empty() {
            out += &format!(
                "  (no earlier run measured {}: not counted)\n",
                unknown.join(", ")
            );
        }
        out
    }
}

/// `1 h 05 min`, `12 min 03 s`, `4.2 s`.
pub fn duration(seconds: f64) -> String {
    // `+ 0.0` turns the −0.0 of an empty sum into 0.0.
    let seconds = seconds.max(0.0) + 0.0;
    let s = seconds.round() as u64;
    if seconds < 60.0 {
        format!("{seconds:.1} s")
    } else if s < 3600 {
        format!("{} min {:02} s", s / 60, s % 60)
    } else {
        format!("{} h {:02} min", s / 3600, (s % 3600) / 60)
    }
}

/// Summed measurements of one kind of stage.
#[derive(Debug, Default, Clone, Copy)]
struct Speed {
    seconds: f64,
    /// Decisions (Train), frames (Collect) or units of work (Fit).
    work: f64,
    episodes: f64,
    stages: u64,
}

impl Speed {
    fn add(&mut self, seconds: f64, work: f64, episodes: f64) {
        if seconds.is_finite() && seconds > 0.0 && work > 0.0 {
            self.seconds += seconds;
            self.work += work;
            self.episodes += episodes;
            self.stages += 1;
        }
    }
    /// Seconds per unit of work (of a kind with at least one measured stage, so `work > 0`).
    fn per_unit(&self) -> f64 {
        self.seconds / self.work
    }
}

/// What identifies a kind of stage for its speed (see the module docs).
fn speed_key(scenario: &Scenario, stage: &Stage) -> Option<String> {
    let env = |own| scenario::to_ron(scenario.env_of(own)).ok();
    Some(match stage {
        Stage::Train(t) => format!(
            "train|{}|{}|{}|{}",
            env(&t.env)?,
            scenario::to_ron(&t.view).ok()?,
            t.agent.name,
            t.shaper.as_ref().map_or("", |s| s.name)
        ),
        Stage::Collect(c) => format!(
            "collect|{}|{:?}|{}",
            env(&c.env)?,
            c.policy,
            scenario::to_ron(&c.view).ok()?
        ),
        Stage::Fit(f) => {
            let model = scenario::to_ron(&f.model).ok()?;
            format!("fit|{}|{}", f.model.name, without_work_line(&model))
        }
    })
}

/// The `batches: N` or `steps: N` of a model's RON: the units a fit's time is proportional to.
fn work_units(model_ron: &str) -> Option<f64> {
    model_ron.lines().find_map(|l| {
        let l = l.trim().trim_end_matches(',');
        let (k, v) = l.split_once(':')?;
        matches!(k.trim(), "batches" | "steps")
            .then(|| v.trim().replace('_', "").parse::<f64>().ok())
            .flatten()
    })
}

fn without_work_line(model_ron: &str) -> String {
    model_ron
        .lines()
        .filter(|l| {
            let k = l.trim().split(':').next().unwrap_or("").trim();
            k != "batches" && k != "steps"
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The work a completed stage did, in its kind's unit.
fn work_done(stage: &Stage, status: &StageStatus) -> Option<f64> {
    match stage {
        Stage::Train(_) | Stage::Collect(_) => Some(status.env_steps as f64),
        Stage::Fit(f) => work_units(&scenario::to_ron(&f.model).ok()?),
    }
}

/// Speeds measured by the completed stages of the runs under `runs_root`.
fn measured(runs_root: &Path, registry: &Registry) -> BTreeMap<String, Speed> {
    let mut speeds: BTreeMap<String, Speed> = BTreeMap::new();
    let Ok(entries) = std::fs::read_dir(runs_root) else {
        return speeds;
    };
    for run in entries.flatten().map(|e| e.path()) {
        let run_ron = run.join("run.ron");
        let Ok(text) = std::fs::read_to_string(&run_ron) else {
            continue;
        };
        let Ok(past) = scenario::parse(&run_ron, &text, registry) else {
            continue;
        };
        let mut rep_dirs: Vec<PathBuf> = std::fs::read_dir(&run)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.path())
            .filter(|p| {
                p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with("rep-"))
            })
            .collect();
        if rep_dirs.is_empty() {
            rep_dirs.push(run.clone());
        }
        for rep in rep_dirs {
            for stage in &past.stages {
                let path = rep.join(stage.name()).join("status.json");
                let Some(status) = std::fs::read(&path)
                    .ok()
                    .and_then(|b| serde_json::from_slice::<StageStatus>(&b).ok())
                    .filter(|s| s.completed)
                else {
                    continue;
                };
                let (Some(key), Some(work)) = (speed_key(&past, stage), work_done(stage, &status))
                else {
                    continue;
                };
                speeds.entry(key).or_default().add(
                    status.wall_time_s,
                    work,
                    status.episodes as f64,
                );
            }
        }
    }
    speeds
}

/// Estimates `scenario` from the runs under `runs_root`, with `jobs` repetitions at a time.
pub fn estimate(scenario: &Scenario, registry: &Registry, runs_root: &Path, jobs: u64) -> Estimate {
    let speeds = measured(runs_root, registry);
    let mut stages: Vec<StageEstimate> = Vec::new();
    for stage in &scenario.stages {
        // Only kinds that some completed stage measured (a stage with no time adds nothing).
        let speed = speed_key(scenario, stage)
            .and_then(|k| speeds.get(&k).copied())
            .filter(|sp| sp.stages > 0);
        let (seconds, basis) = match stage {
            Stage::Train(t) => match &t.budget {
                Budget::WallTime(s) => (Some(*s), "its wall-time budget".to_string()),
                Budget::WallTimeOf(other) => (
                    stages
                        .iter()
                        .find(|e| e.stage == *other)
                        .and_then(|e| e.seconds),
                    format!("the wall time of `{other}`"),
                ),
                Budget::Steps(n) => match speed {
                    Some(sp) => (
                        Some(*n as f64 * sp.per_unit()),
                        basis(stage, &sp, &format!("{n} decisions")),
                    ),
                    None => (None, UNMEASURED.into()),
                },
                Budget::Episodes(n) => match speed {
                    Some(sp) => {
                        let len = sp.work / sp.episodes.max(1.0);
                        (
                            Some(*n as f64 * len * sp.per_unit()),
                            basis(
                                stage,
                                &sp,
                                &format!("{n} episodes × {len:.0} decisions (their mean length)"),
                            ),
                        )
                    }
                    None => (None, UNMEASURED.into()),
                },
            },
            Stage::Collect(c) => match speed {
                Some(sp) => (
                    Some(c.steps as f64 * sp.per_unit()),
                    basis(stage, &sp, &format!("{} frames", c.steps)),
                ),
                None => (None, UNMEASURED.into()),
            },
            Stage::Fit(f) => {
                let units = scenario::to_ron(&f.model).ok().and_then(|m| work_units(&m));
                match (speed, units) {
                    (None, _) => (None, UNMEASURED.into()),
                    (Some(_), None) => (None, "the model gives no batches or steps".into()),
                    (Some(sp), Some(u)) => (
                        Some(u * sp.per_unit()),
                        basis(stage, &sp, &format!("{u} units")),
                    ),
                }
            }
        };
        stages.push(StageEstimate {
            stage: stage.name().to_string(),
            seconds,
            basis,
        });
    }
    Estimate {
        stages,
        repetitions: scenario.repetitions,
        jobs: jobs.clamp(1, scenario.repetitions.max(1)),
    }
}

/// The basis of an estimate of stage kind `stage` that no earlier run measured.
const UNMEASURED: &str = "no earlier run of this kind of stage";

/// `12.3 ms/decision over 2 earlier stage(s): 4000 decisions`.
fn basis(stage: &Stage, sp: &Speed, what: &str) -> String {
    let rate = match stage {
        Stage::Train(_) => format!("{:.1} ms/decision", 1e3 * sp.per_unit()),
        Stage::Collect(_) => format!("{:.2} ms/frame", 1e3 * sp.per_unit()),
        Stage::Fit(_) => format!("{:.3} s/unit", sp.per_unit()),
    };
    format!("{rate} over {} earlier stage(s): {what}", sp.stages)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn work_units_read_batches_or_steps() {
        assert_eq!(
            work_units("(\n    latent: 128,\n    batches: 5_000,\n)"),
            Some(5000.0)
        );
        assert_eq!(
            work_units("(\n    steps: 200,\n    batch: 16,\n)"),
            Some(200.0)
        );
        assert_eq!(work_units("(\n    latent: 128,\n)"), None);
        assert_eq!(
            without_work_line("(\n    latent: 128,\n    batches: 5000,\n)"),
            "(\n    latent: 128,\n)"
        );
    }

    #[test]
    fn totals_count_rounds_of_parallel_repetitions() {
        let e = Estimate {
            stages: vec![
                StageEstimate {
                    stage: "a".into(),
                    seconds: Some(10.0),
                    basis: String::new(),
                },
                StageEstimate {
                    stage: "b".into(),
                    seconds: None,
                    basis: String::new(),
                },
            ],
            repetitions: 5,
            jobs: 2,
        };
        assert_eq!(e.per_repetition(), 10.0);
        assert_eq!(e.total(), 30.0);
        assert_eq!(e.unknown(), ["b"]);
        assert_eq!(duration(4.24), "4.2 s");
        assert_eq!(duration(-0.0), "0.0 s");
        assert_eq!(duration(723.0), "12 min 03 s");
        assert_eq!(duration(3900.0), "1 h 05 min");
        assert!(
            e.render()
                .starts_with("time estimate: 5 repetition(s), 2 at a time: at least 30.0 s"),
            "{}",
            e.render()
        );
    }

    #[test]
    fn an_estimate_with_no_measured_stage_says_unknown_not_zero() {
        let e = Estimate {
            stages: vec![StageEstimate {
                stage: "a".into(),
                seconds: None,
                basis: String::new(),
            }],
            repetitions: 2,
            jobs: 1,
        };
        let text = e.render();
        assert!(
            text.starts_with("time estimate: 2 repetition(s), 1 at a time: unknown (no stage"),
            "{text}"
        );
        assert!(!text.contains("0.0 s"), "{text}");
    }
}
