//! `Collect(workers: N)`: episodes recorded on worker threads give the same dataset bytes as one
//! worker, through the real binary — on CartPole (many short episodes of random lengths, so
//! workers finish out of order) and on CarRacing cut into 150-step episodes (`max_episode_steps`) (the budget ends
//! inside an episode that a worker plays on past it).

mod common;

use common::*;
use std::path::Path;

/// A scenario with one Collect stage `frames` of `steps` frames on `env`, viewed through `view`.
fn collect_scenario(plugin: &str, env: &str, view: &str, steps: u64, workers: usize) -> String {
    format!(
        r#"Scenario(
    plugins: ["{plugin}"],
    seed: 3,
    env: {env},
    stages: [
        Collect(name: "frames", policy: Sticky(mean_hold: 3.0), steps: {steps}, view: [{view}],
                sequences: true, workers: {workers}),
    ],
)"#
    )
}

/// The dataset files and the stop text of the run of `scenario` into `out`.
fn dataset(scenario: &str, out: &Path) -> (Vec<u8>, Vec<u8>, String) {
    let (_dir, path) = scenario_file(scenario);
    run_ok(&path, out);
    let stage = out.join("frames");
    let read = |f: &str| std::fs::read(stage.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    let status: serde_json::Value =
        serde_json::from_slice(&read("status.json")).expect("status.json");
    (
        read("frames.rlds"),
        read("steps.rlds"),
        status["stopped"].as_str().unwrap().to_string(),
    )
}

/// The per-frame rows of `steps.rlds` (action, reward, ended), after its 64-byte header.
fn rows(steps: &[u8]) -> Vec<[f32; 3]> {
    steps[64..]
        .chunks_exact(12)
        .map(|r| {
            let f = |i: usize| f32::from_le_bytes(r[4 * i..4 * i + 4].try_into().unwrap());
            [f(0), f(1), f(2)]
        })
        .collect()
}

#[test]
fn cartpole_datasets_do_not_depend_on_the_workers() {
    let tmp = tempfile::tempdir().unwrap();
    let one = dataset(
        &collect_scenario("cartpole", "CartPole()", "", 600, 1),
        &tmp.path().join("one"),
    );
    let (frames, steps, stopped) = &one;
    assert_eq!(frames.len(), 64 + 600 * 4 * 4, "600 frames of 4 f32");
    let rows = rows(steps);
    assert_eq!(rows.len(), 600);
    let ends = rows.iter().filter(|r| r[2] == 1.0).count();
    assert!(
        ends >= 10,
        "random CartPole episodes are short: {ends} ended"
    );
    assert_eq!(
        stopped,
        &format!("collected 600 frames over {} episodes", ends + 1)
    );
    for workers in [2, 3] {
        let many = dataset(
            &collect_scenario("cartpole", "CartPole()", "", 600, workers),
            &tmp.path().join(format!("w{workers}")),
        );
        assert!(many == one, "workers: {workers} wrote another dataset");
    }
}

#[test]
fn carracing_datasets_cut_inside_an_episode_do_not_depend_on_the_workers() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = |workers| {
        collect_scenario(
            "carracing",
            "CarRacing(actions: Paper20, variant: Gymnasium, max_episode_steps: 150)",
            "Resize(32, 32)",
            400,
            workers,
        )
    };
    let one = dataset(&scenario(1), &tmp.path().join("one"));
    let ended: Vec<usize> = rows(&one.1)
        .iter()
        .enumerate()
        .filter(|(_, r)| r[2] == 1.0)
        .map(|(i, _)| i)
        .collect();
    assert_eq!(
        ended,
        [149, 299],
        "two 150-step episodes, then 100 frames of a third"
    );
    assert_eq!(one.0.len(), 64 + 400 * 32 * 32 * 3);
    let two = dataset(&scenario(2), &tmp.path().join("two"));
    assert!(two == one, "workers: 2 wrote another dataset");
}

#[test]
fn zero_workers_is_a_scenario_error() {
    let (_dir, path) = scenario_file(&collect_scenario("cartpole", "CartPole()", "", 10, 0));
    let o = rlrt(&["check", path.to_str().unwrap()]);
    assert_user_error(&o, &["`workers` must be at least 1"]);
}

/// Ctrl-C during a two-worker Collect: the run exits with 3 (interrupted) within seconds, leaves
/// no partial dataset, and records the stage as not completed (a resumed run collects it again).
#[test]
fn an_interrupted_collect_leaves_no_partial_dataset_and_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let (_dir, path) = scenario_file(&collect_scenario(
        "cartpole",
        "CartPole()",
        "",
        400_000_000,
        2,
    ));
    let out = tmp.path().join("run");
    let args: Vec<String> = [
        "run",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]
    .map(String::from)
    .to_vec();
    let mut child = spawn_rlrt(&args, &tmp.path().join("cache"));
    let frames = out.join("frames/frames.rlds");
    let started = std::time::Instant::now();
    while std::fs::metadata(&frames).map_or(0, |m| m.len()) < 1 << 16 {
        assert!(started.elapsed().as_secs() < 60, "no frames written");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let interrupted = std::time::Instant::now();
    let kill = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let code = child.wait().unwrap().code();
    assert_eq!(code, Some(3), "an interrupted run exits with 3");
    assert!(interrupted.elapsed().as_secs() < 10, "slow to stop");
    assert!(!frames.exists() && !out.join("frames/steps.rlds").exists());
    let status: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("frames/status.json")).unwrap()).unwrap();
    assert_eq!(status["completed"], false);
}
