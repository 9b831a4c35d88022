//! A DQN run killed with SIGKILL at an arbitrary moment and resumed from its last checkpoint
//! continues bit-identically to a run that was never interrupted: same later losses (in the
//! `loss` column), returns and evaluations, and no lost or duplicated rows.

mod common;

use common::*;

#[test]
fn dqn_killed_and_resumed_matches_an_uninterrupted_run() {
    let sets = [
        "--set",
        "stages.train.budget=Episodes(40)",
        "--set",
        "stages.train.checkpoint_every=3",
        "--set",
        "stages.train.eval=Eval(every_episodes: 10, episodes: 2)",
        "--set",
        "stages.train.agent.warmup_steps=300",
        "--set",
        "stages.train.agent.batch_size=32",
        "--set",
        "stages.train.agent.hidden=[32, 32]",
    ];
    let scenario = root().join("scenarios/cartpole-dqn.ron");
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full");
    let mut args = vec![
        "run",
        scenario.to_str().unwrap(),
        "--out",
        full.to_str().unwrap(),
    ];
    args.extend_from_slice(&sets);
    let o = rlrt(&args);
    assert!(o.status.success(), "{:?}", text(&o));

    let part = dir.path().join("part");
    let mut args = vec![
        "run".to_string(),
        scenario.display().to_string(),
        "--out".into(),
        part.display().to_string(),
    ];
    args.extend(sets.iter().map(|s| s.to_string()));
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_rlrt"))
        .args(&args)
        .env("RLRT_PLUGIN_PATH", plugin_dir())
        .env("RLRT_CACHE", dir.path().join("cache"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Kill it once it has checkpointed at least twice, mid-way between checkpoints.
    let csv = part.join("train/episodes.csv");
    let started = std::time::Instant::now();
    while std::fs::read_to_string(&csv).map_or(0, |t| t.lines().count()) < 8 {
        assert!(started.elapsed().as_secs() < 120, "no progress");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        !part.join("train/status.json").exists(),
        "killed before finishing"
    );

    let o = rlrt(&["run", "--resume", part.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));
    for table in ["episodes.csv", "eval.csv", "learn.csv"] {
        let (a, b) = (
            part.join("train").join(table),
            full.join("train").join(table),
        );
        if table == "learn.csv" && !b.exists() {
            continue;
        }
        assert_eq!(
            csv_without_time(&a),
            csv_without_time(&b),
            "{table} differs after resume"
        );
    }
    let rows = csv_without_time(&csv);
    assert_eq!(rows.len(), 40);
    assert!(
        rows.iter().any(|r| !r[5].is_empty()),
        "the loss column is filled once learning starts"
    );
}
