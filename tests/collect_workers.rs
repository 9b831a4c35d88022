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
