//! Common random numbers, pinned: two arms that draw the same streams (`seed_from`, or ω = 0
//! against no shaper) produce identical tables apart from their time columns, and identical
//! networks; stages with `shared: true` are the same in every repetition. Runs
//! `tests/fixtures/crn.ron` through the real binary.

mod common;

use common::*;
use std::path::Path;

/// The columns whose values are wall-clock measurements, which no two runs share.
const TIME_COLUMNS: [&str; 5] = [
    "wall_time_s",
    "steps_per_s",
    "env_time_s",
    "shaper_time_s",
    "agent_time_s",
];

/// `episodes.csv` of `stage_dir` as (column, cells) pairs, without the time columns and without
/// `shaped_return` (which only a shaped arm has).
fn table(stage_dir: &Path) -> Vec<(String, Vec<String>)> {
    let path = stage_dir.join("episodes.csv");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    // Every cell of these tables is a number or empty: no quoting to handle.
    let mut lines = text.lines().map(|l| l.split(',').collect::<Vec<_>>());
    let header = lines.next().unwrap_or_default();
    let rows: Vec<Vec<&str>> = lines.collect();
    header
        .iter()
        .enumerate()
        .filter(|(_, h)| !TIME_COLUMNS.contains(h) && **h != "shaped_return")
        .map(|(i, h)| {
            (
                h.to_string(),
                rows.iter().map(|row| row[i].to_string()).collect(),
            )
        })
        .collect()
}

/// The bytes of a stage's trained networks.
fn networks(stage_dir: &Path) -> Vec<u8> {
    let path = stage_dir.join("checkpoint/agent/networks.safetensors");
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn arms_on_one_stream_are_identical_and_shared_stages_are_built_once() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let cache = dir.path().join("cache");
    let o = rlrt_with_cache(
        &root(),
        &cache,
        &[
            "run",
            "tests/fixtures/crn.ron",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");

    for rep in ["rep-0", "rep-1"] {
        let rep = out.join(rep);
        let (lpsa, dqn, own) = (rep.join("lpsa"), rep.join("dqn"), rep.join("dqn-own"));
        // LPSA at ω = 0 and the DQN that draws its streams: the same episodes, losses, ε and
        // Q-values, and the same trained networks, byte for byte.
        let shaped = table(&lpsa);
        assert!(shaped.iter().any(|(h, _)| h == "loss"), "{shaped:?}");
        assert_eq!(shaped, table(&dqn), "{}", rep.display());
        assert_eq!(networks(&lpsa), networks(&dqn), "{}", rep.display());
        // A DQN on its own stream is another run: the comparison above can fail.
        assert_ne!(networks(&dqn), networks(&own), "{}", rep.display());
        assert_ne!(table(&dqn), table(&own), "{}", rep.display());
    }

    // The shared abstraction is one and the same in both repetitions …
    for f in [
        "frames/frames.rlds",
        "vae/vae.safetensors",
        "abstract/checkpoint/agent/networks.safetensors",
    ] {
        let (a, b) = (out.join("rep-0").join(f), out.join("rep-1").join(f));
        assert_eq!(
            std::fs::read(&a).unwrap(),
            std::fs::read(&b).unwrap(),
            "{f}"
        );
    }
    // … and was built once: the other repetition reused it from the cache.
    let reused = stderr.matches("reused from the cache").count();
    assert!(
        reused >= 3,
        "expected the shared stages reused once each:\n{stderr}"
    );
    // The repetitions' own arms still differ.
    assert_ne!(
        networks(&out.join("rep-0/lpsa")),
        networks(&out.join("rep-1/lpsa"))
    );
}

/// `rlrt check` of `scenario` written to a temporary file.
fn check(scenario: &str) -> std::process::Output {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.ron");
    std::fs::write(&path, scenario).unwrap();
    rlrt(&["check", path.to_str().unwrap()])
}

const HEAD: &str = r#"Scenario(plugins: ["cartpole", "random"], env: CartPole(), stages: ["#;

#[test]
fn seed_from_must_name_another_stage_of_the_same_kind() {
    let o = check(&format!(
        r#"{HEAD} Train(name: "a", agent: Random(), budget: Episodes(1)),
                  Train(name: "b", seed_from: "nope", agent: Random(), budget: Episodes(1))])"#
    ));
    assert_user_error(
        &o,
        &["s.ron:", "`seed_from: \"nope\"` names no stage", "`a`, `b`"],
    );
    let o = check(&format!(
        r#"{HEAD} Train(name: "a", seed_from: "a", agent: Random(), budget: Episodes(1))])"#
    ));
    assert_user_error(&o, &["names the stage itself"]);
    let o = check(&format!(
        r#"{HEAD} Collect(name: "c", steps: 5),
                  Train(name: "a", seed_from: "c", agent: Random(), budget: Episodes(1))])"#
    ));
    assert_user_error(
        &o,
        &["must name another Train stage", "`c` is a Collect stage"],
    );
}

#[test]
fn a_shared_stage_may_read_only_shared_stages() {
    let o = check(&format!(
        r#"{HEAD} Collect(name: "c", steps: 5),
                  Train(name: "a", agent: Random(), budget: Episodes(1)),
                  Train(name: "b", shared: true, agent: Random(), budget: WallTimeOf("a"))])"#
    ));
    assert_user_error(
        &o,
        &[
            "`b` is `shared: true` but reads stage `a`",
            "add `shared: true` to `a`",
        ],
    );
    let o = check(&format!(
        r#"{HEAD} Collect(name: "c", shared: true, steps: 5),
                  Train(name: "a", shared: true, agent: Random(), budget: Episodes(1)),
                  Train(name: "b", shared: true, seed_from: "a", agent: Random(), budget: WallTimeOf("a"))])"#
    ));
    assert!(o.status.success(), "{:?}", text(&o));
}

/// The `--set`s that shrink `scenarios/omega-study.ron` (and its no-termination twin) to a
/// smoke run.
const OMEGA_STUDY_SMOKE: [&str; 12] = [
    "repetitions=2",
    "env.max_episode_steps=120",
    "stages.frames.steps=300",
    "stages.vae.model.batches=3",
    "stages.vae.model.batch=16",
    "stages.vae.model.latent=16",
    "stages.abstract.agent.warmup_steps=20",
    "stages.abstract.budget=Steps(60)",
    "stages.ground.agent.warmup_steps=40",
    "stages.ground.agent.batch_size=8",
    "stages.ground.budget=Steps(70)",
    "stages.ground.eval=Eval(episodes: 1)",
];

#[test]
fn the_omega_study_at_smoke_size_shares_one_abstraction_and_the_streams_of_each_seed() {
    omega_study_at_smoke_size("scenarios/omega-study.ron");
}

#[test]
fn the_omega_study_on_the_no_termination_variant_runs_at_smoke_size_too() {
    omega_study_at_smoke_size("scenarios/omega-study-notermination.ron");
}

/// Runs the ω study `scenario` at smoke size, swept over ω = 0 and 0.25, and checks that every
/// seed and point share one abstraction and each seed's streams.
fn omega_study_at_smoke_size(scenario: &str) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let mut args = vec![
        "run".to_string(),
        scenario.into(),
        "--out".into(),
        out.to_str().unwrap().into(),
        "--sweep".into(),
        "stages.ground.shaper.omega=0,0.25".into(),
    ];
    for s in OMEGA_STUDY_SMOKE {
        args.extend(["--set".to_string(), s.to_string()]);
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = rlrt_with_cache(&root(), &dir.path().join("cache"), &args);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    let vae = |point: &str, rep: &str| {
        std::fs::read(out.join(point).join(rep).join("vae/vae.safetensors")).unwrap()
    };
    // One abstraction for every seed and every point.
    let first = vae("omega=0", "rep-0");
    for (point, rep) in [
        ("omega=0", "rep-1"),
        ("omega=0.25", "rep-0"),
        ("omega=0.25", "rep-1"),
    ] {
        assert!(first == vae(point, rep), "{point}/{rep}");
    }
    for rep in ["rep-0", "rep-1"] {
        let (unshaped, shaped) = (
            out.join("omega=0").join(rep).join("ground"),
            out.join("omega=0.25").join(rep).join("ground"),
        );
        // The same warm-up on both points of one seed: its uniform actions come from the shared
        // stream, and the first episode (at most 120 frames = 40 decisions at action repeat 3)
        // ends inside the 40-decision warm-up, so its return is equal.
        let (a, b) = (table(&unshaped), table(&shaped));
        let first_return = |t: &[(String, Vec<String>)]| {
            t.iter().find(|(h, _)| h == "return").unwrap().1[0].clone()
        };
        assert_eq!(first_return(&a), first_return(&b), "{rep}");
        // … and the shaping made a difference afterwards.
        assert_ne!(networks(&unshaped), networks(&shaped), "{rep}");
    }
}

#[test]
fn the_omega_study_pilot_runs_at_smoke_size() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = rlrt(&[
        "run",
        "scenarios/omega-study-pilot.ron",
        "--out",
        out.to_str().unwrap(),
        "--sweep",
        "env.off_track_reward=-100,0",
        "--set",
        "env.max_episode_steps=60",
        "--set",
        "stages.dqn.agent.warmup_steps=10",
        "--set",
        "stages.dqn.agent.batch_size=4",
        "--set",
        "stages.dqn.budget=Steps(24)",
        "--set",
        "stages.dqn.eval=Eval(episodes: 1)",
    ]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    for point in ["off_track_reward=-100", "off_track_reward=0"] {
        let t = table(&out.join(point).join("dqn"));
        let steps = &t.iter().find(|(h, _)| h == "env_steps").unwrap().1;
        assert_eq!(
            steps.last().map(String::as_str),
            Some("24"),
            "{point}: {t:?}"
        );
    }
}
