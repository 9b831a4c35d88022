//! World Models' population played on worker threads (`WorldModels(workers: N)`), through the
//! real binary on `scenarios/worldmodels-smoke.ron`: one worker and two give the same
//! `episodes.csv`, `generations.csv`, `eval.csv` and CMA-ES state, and a two-worker run killed
//! with SIGKILL in the middle of a generation and resumed gives them too.

mod common;

use common::*;
use std::path::Path;

/// `rlrt run scenarios/worldmodels-smoke.ron --out OUT` with `workers` workers, 6 generations
/// of 8 episodes, a checkpoint every 5 episodes and a greedy evaluation every 12 (both fall
/// inside generations). The covariance is diagonal so that a checkpoint is kilobytes, not the
/// 0.5 GB of the full matrix.
fn smoke(out: &Path, workers: usize) -> Vec<String> {
    let mut args = vec![
        "run".to_string(),
        root()
            .join("scenarios/worldmodels-smoke.ron")
            .display()
            .to_string(),
        "--out".into(),
        out.display().to_string(),
    ];
    for set in [
        format!("stages.controller.agent.workers={workers}"),
        "stages.controller.agent.covariance=Diagonal".into(),
        "stages.controller.budget=Episodes(48)".into(),
        "stages.controller.checkpoint_every=5".into(),
        "stages.controller.eval=Eval(every_episodes: 12, episodes: 2)".into(),
    ] {
        args.extend(["--set".to_string(), set]);
    }
    args
}

fn run(args: &[String], cache: &Path) {
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = rlrt_with_cache(&root(), cache, &args);
    assert!(o.status.success(), "{:?}", text(&o));
}

/// What must not depend on the workers: the controller stage's tables without their wall-clock
/// columns, and the final CMA-ES state.
fn outputs(run: &Path) -> Vec<(String, String)> {
    let stage = run.join("controller");
    let mut out = Vec::new();
    for table in ["episodes.csv", "generations.csv", "eval.csv"] {
        let rows = csv_without_time(&stage.join(table));
        out.push((table.to_string(), format!("{rows:?}")));
    }
    let cmaes = stage.join("checkpoint/agent/cmaes.json");
    out.push((
        "cmaes.json".into(),
        std::fs::read_to_string(&cmaes).unwrap_or_else(|e| panic!("{}: {e}", cmaes.display())),
    ));
    out
}

#[test]
fn one_and_two_workers_give_the_same_run_and_a_kill_mid_generation_resumes_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let one = dir.path().join("one");
    run(&smoke(&one, 1), &cache);
    let two = dir.path().join("two");
    run(&smoke(&two, 2), &cache);

    let expected = outputs(&one);
    let generations = csv_without_time(&one.join("controller/generations.csv"));
    assert_eq!(generations.len(), 6, "one row per generation");
    assert_eq!(
        csv_without_time(&one.join("controller/episodes.csv")).len(),
        48
    );
    for (a, b) in expected.iter().zip(outputs(&two)) {
        assert_eq!(a.1, b.1, "{} differs between 1 and 2 workers", a.0);
    }

    // Killed once it is past a checkpoint inside the third generation (episodes 16..24). A cache
    // of its own: the shared one holds this very stage, finished, from the run above.
    let part = dir.path().join("part");
    let mut child = spawn_rlrt(&smoke(&part, 2), &dir.path().join("cache-part"));
    wait_for_rows(&part.join("controller/episodes.csv"), 21);
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        !part.join("controller/status.json").exists(),
        "killed before finishing"
    );
    let o = rlrt(&["run", "--resume", part.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));
    for (a, b) in expected.iter().zip(outputs(&part)) {
        assert_eq!(a.1, b.1, "{} differs after the kill and resume", a.0);
    }
}
