//! Which repetitions form one agent: labels, pooling and stages counted once.
//!
//! Every Train stage gets the label `<scenario>/<stage>` (the scenario's name from its run
//! directory, or the name given for that directory with `--label DIR=NAME`). Repetitions with
//! the same label are pooled into one agent only if they ran the same configuration — the
//! stage's entry in `run.ron` and the env (the seed is not part of either) — unless pooling
//! different ones is asked for. A stage reached twice (the same directory given twice, or a
//! stage the artifact cache linked into several runs) is counted once.

use crate::config;
use crate::data::StageRun;
use anyhow::{bail, Result};
use serde_json::Value;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// One agent of a report: a label and its repetitions.
#[derive(Debug, Clone)]
pub struct Agent {
    /// The label: `<scenario>/<stage>`.
    pub label: String,
    /// The scenario part of the label.
    pub scenario: String,
    /// The stage's name.
    pub stage: String,
    /// The repetitions, in input order.
    pub reps: Vec<StageRun>,
}

impl Agent {
    /// The repetitions' seeds, when every repetition's seed is known and no seed repeats.
    pub fn distinct_seeds(&self) -> Option<Vec<u64>> {
        let seeds: Option<Vec<u64>> = self.reps.iter().map(|r| r.provenance.seed).collect();
        let seeds = seeds?;
        let mut sorted = seeds.clone();
        sorted.sort_unstable();
        sorted.dedup();
        (sorted.len() == seeds.len()).then_some(seeds)
    }
}

/// How stages are labelled and pooled.
#[derive(Debug, Clone, Default)]
pub struct Labelling {
    /// Run directories whose scenario name is replaced in labels (`--label DIR=NAME`).
    pub names: Vec<(PathBuf, String)>,
    /// Pool repetitions with one label even when their configurations differ (with a warning).
    pub pool_different: bool,
    /// Report only these labels (`--agent LABEL`); empty: every agent.
    pub only: Vec<String>,
}

/// `path` made absolute and free of `..` and links where possible, for comparing paths.
fn canonical(path: &Path) -> PathBuf {
    std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf())
}

/// What a stage's configuration is compared on: its `run.ron` entry and the env.
fn compared(run: &StageRun) -> Value {
    let p = &run.provenance;
    serde_json::json!({ "stage": p.stage_config, "env": p.env_config })
}

/// The first difference between two repetitions' configurations, as `stages[i].field: a vs b`
/// or `env.field: a vs b`.
fn difference(a: &StageRun, b: &StageRun) -> Option<config::Difference> {
    let (ca, cb) = (compared(a), compared(b));
    let stage_path = match (a.provenance.stage_index, b.provenance.stage_index) {
        (Some(i), Some(j)) if i == j => format!("stages[{i}]"),
        (Some(i), Some(j)) => format!("stages[{i} vs {j}]"),
        _ => format!("stage `{}`", a.stage),
    };
    config::first_difference(&ca["stage"], &cb["stage"], &stage_path)
        .or_else(|| config::first_difference(&ca["env"], &cb["env"], "env"))
}

/// Groups Train stages into agents (in order of first appearance). Stages without a single
/// episode are left out, each with a warning, and a stage already seen (same directory, or
/// same `episodes.csv` bytes) is counted once, with one warning per stage reached again (after
/// the other warnings), however often it was. Errors when repetitions of one label ran
/// different configurations and `labelling.pool_different` is off, or when a `--label`
/// directory is not among the stages' run directories.
pub fn group(
    runs: Vec<StageRun>,
    labelling: &Labelling,
    warnings: &mut Vec<String>,
) -> Result<Vec<Agent>> {
    let inputs: Vec<PathBuf> = runs
        .iter()
        .map(|r| canonical(&r.provenance.run_dir))
        .collect();
    let names = scenario_names(labelling, &inputs)?;
    let mut agents: Vec<Agent> = Vec::new();
    let mut seen_dirs: HashMap<PathBuf, PathBuf> = HashMap::new();
    let mut seen_bytes: HashMap<u64, PathBuf> = HashMap::new();
    // Each stage reached again, with the stage directories that reached it again.
    let mut again: Vec<(PathBuf, Vec<PathBuf>)> = Vec::new();
    for (run, run_dir) in runs.into_iter().zip(inputs) {
        if run.episodes.is_empty() {
            warnings.push(format!(
                "{} has no episodes (none yet, or every row left out); left out",
                run.dir.join("episodes.csv").display()
            ));
            continue;
        }
        let dir = canonical(&run.dir);
        if let Some(first) = seen_dirs
            .get(&dir)
            .or_else(|| seen_bytes.get(&run.fingerprint))
        {
            match again.iter_mut().find(|(f, _)| f == first) {
                Some((_, dirs)) => dirs.push(run.dir),
                None => again.push((first.clone(), vec![run.dir])),
            }
            continue;
        }
        seen_dirs.insert(dir, run.dir.clone());
        seen_bytes.insert(run.fingerprint, run.dir.clone());

        let scenario = names
            .iter()
            .find(|(d, _)| *d == run_dir)
            .map_or(run.provenance.scenario.clone(), |(_, n)| n.to_string());
        let label = format!("{scenario}/{}", run.stage);
        match agents.iter_mut().find(|a| a.label == label) {
            None => agents.push(Agent {
                label,
                scenario,
                stage: run.stage.clone(),
                reps: vec![run],
            }),
            Some(agent) => add_repetition(agent, run, labelling.pool_different, warnings)?,
        }
    }
    warnings.extend(again.iter().map(|(first, dirs)| reached_again(first, dirs)));
    Ok(agents)
}

/// The warning about stage `first` reached again by the stage directories `again`.
fn reached_again(first: &Path, again: &[PathBuf]) -> String {
    let why = "the same directory given twice, or a stage reused from the artifact cache";
    match again {
        [one] => format!(
            "{} is the same stage as {} ({why}); counted once",
            one.display(),
            first.display()
        ),
        _ => format!(
            "{} repetitions are the same stage as {} (first {}, last {}; {why}); counted once",
            again.len(),
            first.display(),
            again[0].display(),
            again[again.len() - 1].display()
        ),
    }
}

/// The scenario names of `--label DIR=NAME`, each with its run directory made canonical.
/// Errors when a directory is not among `inputs` (the stages' canonical run directories) or a
/// name is empty or holds `/`.
fn scenario_names<'a>(
    labelling: &'a Labelling,
    inputs: &[PathBuf],
) -> Result<Vec<(PathBuf, &'a str)>> {
    let mut names = Vec::new();
    for (dir, name) in &labelling.names {
        let c = canonical(dir);
        if !inputs.contains(&c) {
            bail!(
                "--label {}={name}: {} is not one of the run directories given",
                dir.display(),
                dir.display()
            );
        }
        if name.is_empty() || name.contains('/') {
            bail!(
                "--label {}={name}: the name must be non-empty and without `/`",
                dir.display()
            );
        }
        names.push((c, name.as_str()));
    }
    Ok(names)
}

/// Adds `run` to `agent`'s repetitions. Errors when it ran another configuration than the
/// agent's first repetition, unless `pool_different` (then a warning says so); warns when it
/// ran the seed of a repetition the agent already has.
fn add_repetition(
    agent: &mut Agent,
    run: StageRun,
    pool_different: bool,
    warnings: &mut Vec<String>,
) -> Result<()> {
    let label = &agent.label;
    let first = &agent.reps[0];
    if let Some(d) = difference(first, &run) {
        let (a, b) = (
            first.provenance.run_dir.display(),
            run.provenance.run_dir.display(),
        );
        if !pool_different {
            bail!(
                "agent `{label}`: {a} and {b} ran different configurations (first difference: {d}); \
                 refusing to pool them into one curve. Label one of them apart with --label DIR=NAME, \
                 or pool them anyway with --pool-different"
            );
        }
        warnings.push(format!(
            "agent `{label}`: pooled {a} and {b} although their configurations differ (--pool-different; first difference: {d})"
        ));
    }
    let seed = run.provenance.seed;
    if let Some(twin) = agent
        .reps
        .iter()
        .find(|r| seed.is_some() && r.provenance.seed == seed)
    {
        warnings.push(format!(
            "agent `{label}`: {} and {} both ran seed {}: they are the same repetition run twice, not two independent ones, so the intervals are too narrow; pooled as given. Run the repetitions with different seeds (`--reps N` gives seed, seed+1, …), or report one of them",
            twin.dir.display(),
            run.dir.display(),
            seed.unwrap_or_default()
        ));
    }
    agent.reps.push(run);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{Episode, Provenance};

    fn run(run_dir: &str, scenario: &str, stage: &str, lr: f64, fingerprint: u64) -> StageRun {
        let cfg = config::parse(&format!(
            "Train(name: \"{stage}\", agent: Dqn(learning_rate: {lr}))"
        ))
        .unwrap();
        StageRun {
            stage: stage.into(),
            dir: PathBuf::from(format!("{run_dir}/{stage}")),
            episodes: vec![Episode {
                episode: 1.0,
                env_steps: 1.0,
                start_steps: 0.0,
                wall_time_s: 1.0,
                ret: 1.0,
                shaped_return: None,
                frames: None,
                env_time_s: None,
                shaper_time_s: None,
                agent_time_s: None,
            }],
            evals: vec![],
            shaping_log: None,
            provenance: Provenance {
                run_dir: run_dir.into(),
                scenario: scenario.into(),
                seed: Some(fingerprint),
                stage_index: Some(3),
                stage_config: Some(cfg),
                env_config: Some(config::parse("CartPole()").unwrap()),
                action_repeat: 1,
                ..Provenance::default()
            },
            fingerprint,
        }
    }

    #[test]
    fn labels_keep_scenarios_apart() {
        let mut w = Vec::new();
        let agents = group(
            vec![
                run("a", "lpsa", "ground", 1e-3, 1),
                run("b", "dqn", "ground", 1e-3, 2),
            ],
            &Labelling::default(),
            &mut w,
        )
        .unwrap();
        let labels: Vec<&str> = agents.iter().map(|a| a.label.as_str()).collect();
        assert_eq!(labels, ["lpsa/ground", "dqn/ground"]);
    }

    #[test]
    fn different_configurations_are_refused_unless_asked() {
        let runs = || {
            vec![
                run("a", "dqn", "ground", 4e-4, 1),
                run("b", "dqn", "ground", 1e-3, 2),
            ]
        };
        let mut w = Vec::new();
        let e = group(runs(), &Labelling::default(), &mut w)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("agent `dqn/ground`")
                && e.contains("a and b")
                && e.contains("stages[3].agent.learning_rate: 0.0004 vs 0.001"),
            "{e}"
        );
        let pooled = group(
            runs(),
            &Labelling {
                pool_different: true,
                ..Labelling::default()
            },
            &mut w,
        )
        .unwrap();
        assert_eq!(pooled.len(), 1);
        assert_eq!(pooled[0].reps.len(), 2);
        assert!(w[0].contains("--pool-different"), "{w:?}");
        // Equal configurations pool without a word.
        let mut w = Vec::new();
        let same = group(
            vec![
                run("a", "dqn", "ground", 1e-3, 1),
                run("b", "dqn", "ground", 1e-3, 2),
            ],
            &Labelling::default(),
            &mut w,
        )
        .unwrap();
        assert_eq!((same.len(), same[0].reps.len(), w.len()), (1, 2, 0));
        assert_eq!(same[0].distinct_seeds(), Some(vec![1, 2]));
    }

    #[test]
    fn a_stage_reached_twice_counts_once() {
        let mut w = Vec::new();
        let agents = group(
            vec![
                run("a", "dqn", "ground", 1e-3, 1),
                run("c", "dqn", "ground", 1e-3, 1),
            ],
            &Labelling::default(),
            &mut w,
        )
        .unwrap();
        assert_eq!(agents[0].reps.len(), 1);
        assert_eq!(
            w,
            ["c/ground is the same stage as a/ground (the same directory given twice, or a stage reused from the artifact cache); counted once"]
        );
    }

    #[test]
    fn a_stage_reached_again_and_again_is_one_warning() {
        let mut w = Vec::new();
        // a/ground twice (the same directory), c/ground and d/ground with its bytes, and
        // b/ground, another stage, between them.
        let agents = group(
            vec![
                run("a", "dqn", "ground", 1e-3, 1),
                run("a", "dqn", "ground", 1e-3, 1),
                run("c", "dqn", "ground", 1e-3, 1),
                run("b", "dqn", "ground", 1e-3, 2),
                run("d", "dqn", "ground", 1e-3, 1),
            ],
            &Labelling::default(),
            &mut w,
        )
        .unwrap();
        assert_eq!(agents.len(), 1);
        let dirs: Vec<_> = agents[0].reps.iter().map(|r| r.dir.clone()).collect();
        assert_eq!(dirs, [PathBuf::from("a/ground"), PathBuf::from("b/ground")]);
        assert_eq!(
            w,
            ["3 repetitions are the same stage as a/ground (first a/ground, last d/ground; the same directory given twice, or a stage reused from the artifact cache); counted once"]
        );
    }
}
