//! End-to-end tests of the `rlrt` binary with real plugin libraries.

mod common;

use common::*;

const GOOD: &str = r#"
Scenario(
    plugins: ["cartpole", "random"],
    seed: 5,
    env: CartPole(max_steps: 200),
    stages: [
        Train(name: "train", agent: Random(), budget: Episodes(30), checkpoint_every: 10,
              eval: Eval(every_episodes: 10, episodes: 3)),
    ],
)
"#;

#[test]
fn good_scenario_runs_and_writes_the_run_directory() {
    let (dir, path) = scenario_file(GOOD);
    let out = dir.path().join("run");
    let o = rlrt(&[
        "run",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("budget reached: 30 episodes"), "{stdout}");
    let episodes = std::fs::read_to_string(out.join("train/episodes.csv")).unwrap();
    let mut lines = episodes.lines();
    assert_eq!(
        lines.next().unwrap(),
        "episode,env_steps,wall_time_s,return,length,shaped_return,steps_per_s,env_time_s,shaper_time_s,agent_time_s,frames",
        "a random agent declares no columns of its own"
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 30);
    // A random policy on CartPole: every episode is short, and return equals length.
    for r in &rows {
        let c: Vec<&str> = r.split(',').collect();
        assert_eq!(c[3], c[4], "return == length for CartPole: {r}");
        let len: u64 = c[4].parse().unwrap();
        assert!((8..200).contains(&len), "{r}");
    }
    let eval = std::fs::read_to_string(out.join("train/eval.csv")).unwrap();
    assert_eq!(
        eval.lines().count(),
        4,
        "header + evaluations after episodes 10, 20, 30:\n{eval}"
    );
    assert!(eval.starts_with("episode,env_steps,wall_time_s,mean_return"));
    // run.ron is the resolved scenario: every default written out, and it parses again.
    let run_ron = std::fs::read_to_string(out.join("run.ron")).unwrap();
    assert!(
        run_ron.contains("max_steps: 200") && run_ron.contains("checkpoint_every: 10"),
        "{run_ron}"
    );
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["seed"], 5);
    assert_eq!(meta["plugins"].as_array().unwrap().len(), 2);
    // The binaries are named by the BLAKE3 of their files.
    let digest = |path: &str| {
        blake3::hash(&std::fs::read(path).unwrap())
            .to_hex()
            .to_string()
    };
    let exe = meta["executable"].as_str().unwrap();
    assert_eq!(meta["executable_blake3"], digest(exe), "{meta}");
    for p in meta["plugins"].as_array().unwrap() {
        assert_eq!(p["blake3"], digest(p["file"].as_str().unwrap()), "{p}");
    }
    assert!(out.join("train/checkpoint/agent/random.json").exists());
    let status: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("train/status.json")).unwrap()).unwrap();
    assert_eq!(status["completed"], true);
    // The plugin's tracing event reached the host's subscriber.
    assert!(stderr.contains("random agent created"), "{stderr}");
}

#[test]
fn same_seed_gives_the_same_numbers_and_another_seed_does_not() {
    let (dir, path) = scenario_file(GOOD);
    let p = path.to_str().unwrap();
    let run = |name: &str, seed: &str| {
        let out = dir.path().join(name);
        let o = rlrt(&["run", p, "--seed", seed, "--out", out.to_str().unwrap()]);
        assert!(o.status.success(), "{:?}", text(&o));
        csv_without_time(&out.join("train/episodes.csv"))
    };
    let (a, b, c) = (run("a", "1"), run("b", "1"), run("c", "2"));
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn resume_truncates_rows_after_the_checkpoint_and_continues_identically() {
    let (dir, path) = scenario_file(GOOD);
    let p = path.to_str().unwrap();
    let full = dir.path().join("full");
    assert!(rlrt(&["run", p, "--out", full.to_str().unwrap()])
        .status
        .success());

    // A run "killed" after episode 23: its last checkpoint is at episode 20, and three rows were
    // written after it.
    let part = dir.path().join("part");
    let o = rlrt(&[
        "run",
        p,
        "--out",
        part.to_str().unwrap(),
        "--set",
        "stages.train.budget=Episodes(20)",
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    std::fs::remove_file(part.join("train/status.json")).unwrap();
    let run_ron = std::fs::read_to_string(part.join("run.ron"))
        .unwrap()
        .replace("Episodes(20)", "Episodes(30)");
    std::fs::write(part.join("run.ron"), run_ron).unwrap();
    let csv = part.join("train/episodes.csv");
    let mut text_csv = std::fs::read_to_string(&csv).unwrap();
    text_csv +=
        "21,999,0.1,1,1,,,,,1,0,0,0\n22,999,0.1,1,1,,,,,1,0,0,0\n23,999,0.1,1,1,,,,,1,0,0,0\n";
    std::fs::write(&csv, text_csv).unwrap();

    let o = rlrt(&["run", "--resume", part.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert_eq!(
        csv_without_time(&csv),
        csv_without_time(&full.join("train/episodes.csv"))
    );
    assert_eq!(
        csv_without_time(&part.join("train/eval.csv")),
        csv_without_time(&full.join("train/eval.csv"))
    );
    // Resuming a finished run does nothing and says so.
    let o = rlrt(&["run", "--resume", part.to_str().unwrap()]);
    assert!(o.status.success());
    assert_eq!(csv_without_time(&csv).len(), 30);
}

#[test]
fn completed_stages_are_reused_from_the_cache_unless_fresh() {
    let (dir, path) = scenario_file(GOOD);
    let p = path.to_str().unwrap();
    let cache = dir.path().join("cache");
    let run = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut args = vec!["run", p, "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = rlrt_with_cache(&root(), &cache, &args);
        assert!(o.status.success(), "{:?}", text(&o));
        (text(&o), csv_without_time(&out.join("train/episodes.csv")))
    };
    let ((first, _), rows1) = run("one", &[]);
    assert!(!first.contains("reused from the cache"), "{first}");
    let ((second, _), rows2) = run("two", &[]);
    assert!(second.contains("reused from the cache"), "{second}");
    assert_eq!(rows1, rows2);
    let ((third, _), rows3) = run("three", &["--fresh"]);
    assert!(!third.contains("reused from the cache"), "{third}");
    assert_eq!(rows1, rows3, "recomputing gives the same numbers");
    let ((other, _), _) = run("four", &["--seed", "9"]);
    assert!(
        !other.contains("reused from the cache"),
        "another seed is another artifact: {other}"
    );
}

#[test]
fn typo_in_a_field_name_names_line_column_and_suggestion() {
    let (_d, path) = scenario_file(&GOOD.replace("max_steps: 200", "max_stpes: 200"));
    let o = rlrt(&["check", path.to_str().unwrap()]);
    assert_user_error(
        &o,
        &[
            "scenario.ron:5:",
            "field named `max_stpes`",
            "did you mean `max_steps`?",
        ],
    );
}

#[test]
fn typo_in_a_component_name_lists_alternatives_and_providers() {
    let (_d, path) = scenario_file(&GOOD.replace("CartPole(", "CartPol("));
    let o = rlrt(&["run", path.to_str().unwrap()]);
    assert_user_error(
        &o,
        &[
            "scenario.ron:5:",
            "unknown env `CartPol`",
            "did you mean `CartPole`?",
            "(plugin `cartpole`)",
        ],
    );
    let (_d, path) = scenario_file(&GOOD.replace("Episodes(30)", "Epsodes(30)"));
    assert_user_error(
        &rlrt(&["check", path.to_str().unwrap()]),
        &["scenario.ron:", "did you mean `Episodes`?"],
    );
}

#[test]
fn out_of_range_values_and_type_errors_are_positioned() {
    let (_d, path) = scenario_file(&GOOD.replace("max_steps: 200", "max_steps: 0"));
    assert_user_error(
        &rlrt(&["check", path.to_str().unwrap()]),
        &["scenario.ron:5:", "max_steps must be at least 1"],
    );
    let (_d, path) = scenario_file(&GOOD.replace("Episodes(30)", "Episodes(0)"));
    assert_user_error(
        &rlrt(&["check", path.to_str().unwrap()]),
        &["scenario.ron", "budget must be positive"],
    );
    let collect = GOOD.replace(
        "stages: [",
        "stages: [\n        Collect(name: \"frames\", steps: 0),",
    );
    let (_d, path) = scenario_file(&collect);
    assert_user_error(
        &rlrt(&["check", path.to_str().unwrap()]),
        &["stage `frames`: `steps` must be at least 1"],
    );
    let (_d, path) = scenario_file(&GOOD.replace("max_steps: 200", "max_steps: \"many\""));
    assert_user_error(
        &rlrt(&["check", path.to_str().unwrap()]),
        &["scenario.ron:5:"],
    );
}

#[test]
fn unknown_plugin_is_a_clear_error() {
    let (_d, path) = scenario_file(&GOOD.replace("\"cartpole\"", "\"cartpoel\""));
    assert_user_error(
        &rlrt(&["run", path.to_str().unwrap()]),
        &[
            "plugin `cartpoel` not found",
            "librlrt_cartpoel.so",
            "did you mean `cartpole`?",
            "RLRT_PLUGIN_PATH",
        ],
    );
}

#[test]
fn mismatched_plugin_declaration_is_refused_before_any_call() {
    let path = root().join("tests/fixtures/mismatch.ron");
    assert_user_error(
        &rlrt(&["check", path.to_str().unwrap()]),
        &[
            "librlrt_test_mismatch.so does not match this rlrt",
            "differs",
            "fix: rebuild the plugin",
        ],
    );
}

#[test]
fn panic_in_plugin_step_is_an_error_not_an_abort_and_keeps_written_rows() {
    let (dir, _) = scenario_file("");
    let out = dir.path().join("run");
    let path = root().join("tests/fixtures/panicky.ron");
    let o = rlrt(&[
        "run",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_user_error(
        &o,
        &[
            "`Panicky` panicked in `step`",
            "deliberate test panic at step 25",
            "rows already written are kept",
        ],
    );
    let (_, stderr) = text(&o);
    assert!(
        stderr.contains("panicky env reset"),
        "plugin tracing reaches the host:\n{stderr}"
    );
    let rows = std::fs::read_to_string(out.join("train/episodes.csv")).unwrap();
    assert_eq!(
        rows.lines().count(),
        3,
        "two finished episodes before the panic:\n{rows}"
    );
}

#[test]
fn plugins_lists_components_versions_and_files() {
    let o = rlrt(&["plugins"]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(out.contains("cartpole — rlrt-cartpole 0.1.0"), "{out}");
    assert!(out.contains("env         CartPole"), "{out}");
    assert!(out.contains("agent       Random"), "{out}");
    assert!(out.contains("wrapper     FrameStack"), "{out}");
    assert!(out.contains("test_mismatch — cannot be used"), "{out}");
}

#[test]
fn play_steps_fixed_actions_and_reports_json() {
    let dir = tempfile::tempdir().unwrap();
    let npy = dir.path().join("last.npy");
    let o = rlrt(&[
        "play",
        "CartPole(max_steps: 3)",
        "--seed",
        "4",
        "--actions",
        "1,0,1,1",
        "--obs-out",
        npy.to_str().unwrap(),
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["length"], 3);
    assert_eq!(v["return"], 3.0);
    assert_eq!(v["truncated"], true);
    assert_eq!(v["info"]["steps"], 3);
    let bytes = std::fs::read(&npy).unwrap();
    assert!(bytes.starts_with(b"\x93NUMPY") && bytes.len().is_multiple_of(16) && bytes.len() > 16);
    // Out-of-range actions are refused with the range.
    assert_user_error(
        &rlrt(&["play", "CartPole()", "--actions", "0,2"]),
        &["action 2 out of range", "2 actions"],
    );
    assert_user_error(
        &rlrt(&["play", "CartPol()", "--actions", "0"]),
        &["did you mean `CartPole`?"],
    );
}

#[test]
fn every_scenario_in_the_repository_passes_check() {
    let mut checked = 0;
    for entry in std::fs::read_dir(root().join("scenarios")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "ron") {
            let o = rlrt(&["check", path.to_str().unwrap()]);
            let (out, err) = text(&o);
            assert!(o.status.success(), "{}: {out}\n{err}", path.display());
            checked += 1;
        }
    }
    assert!(checked >= 1);
}

#[test]
fn help_explains_every_command() {
    let (out, _) = text(&rlrt(&["--help"]));
    for cmd in ["run", "check", "plugins", "play", "bench"] {
        assert!(out.contains(cmd), "{out}");
    }
    let (out, _) = text(&rlrt(&["run", "--help"]));
    assert!(
        out.contains("--resume") && out.contains("--set") && out.contains("Ctrl-C"),
        "{out}"
    );
}

#[test]
fn ctrl_c_checkpoints_and_resume_continues_without_lost_or_duplicated_rows() {
    let (dir, path) = scenario_file(&GOOD.replace("Episodes(30)", "Episodes(100000000)"));
    let out = dir.path().join("run");
    let cache = dir.path().join("cache");
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_rlrt"))
        .args([
            "run",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .env("RLRT_PLUGIN_PATH", plugin_dir())
        .env("RLRT_CACHE", &cache)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until episodes are being written, then interrupt.
    let csv = out.join("train/episodes.csv");
    let started = std::time::Instant::now();
    while std::fs::read_to_string(&csv).map_or(0, |t| t.lines().count()) < 50 {
        assert!(started.elapsed().as_secs() < 60, "no episodes written");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let kill = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let o = child.wait_with_output().unwrap();
    let (stdout, stderr) = text(&o);
    assert_eq!(
        o.status.code(),
        Some(3),
        "an interrupted run exits with 3\n{stdout}\n{stderr}"
    );
    assert!(stdout.contains("rlrt run --resume"), "{stdout}");
    let status: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("train/status.json")).unwrap()).unwrap();
    assert_eq!(status["completed"], false);
    assert_eq!(status["stopped"], "interrupted");
    let done = status["episodes"].as_u64().unwrap();
    assert_eq!(
        csv_without_time(&csv).len() as u64,
        done,
        "every finished episode has its row"
    );

    // Resume with a budget a few episodes further: rows 1..=done+5, each exactly once.
    let run_ron = std::fs::read_to_string(out.join("run.ron"))
        .unwrap()
        .replace("Episodes(100000000)", &format!("Episodes({})", done + 5));
    std::fs::write(out.join("run.ron"), run_ron).unwrap();
    let o = rlrt(&["run", "--resume", out.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));
    let episodes: Vec<u64> = csv_without_time(&csv)
        .iter()
        .map(|r| r[0].parse().unwrap())
        .collect();
    assert_eq!(episodes, (1..=done + 5).collect::<Vec<_>>());
}

#[test]
fn step_and_wall_time_budgets_stop_the_stage_and_say_why() {
    let (dir, path) = scenario_file(&GOOD.replace("Episodes(30)", "Steps(1000)"));
    let out = dir.path().join("steps");
    run_ok(&path, &out);
    let rows = csv_without_time(&out.join("train/episodes.csv"));
    assert_eq!(
        rows.last().unwrap()[1],
        "1000",
        "the last episode is cut at exactly 1000 env steps"
    );
    let status: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("train/status.json")).unwrap()).unwrap();
    assert_eq!(status["env_steps"], 1000);
    assert_eq!(status["stopped"], "budget reached: 1000 env steps");

    let (dir, path) = scenario_file(&GOOD.replace("Episodes(30)", "WallTime(0.5)"));
    let out = dir.path().join("time");
    run_ok(&path, &out);
    let status: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("train/status.json")).unwrap()).unwrap();
    let wall = status["wall_time_s"].as_f64().unwrap();
    assert!((0.5..5.0).contains(&wall), "stopped after {wall} s");
    assert_eq!(status["stopped"], "budget reached: 0.5 s of wall time");
}

/// Two agents where the second is capped at the wall time the first took, the second in an env
/// of its own.
const CAPPED: &str = r#"
Scenario(
    plugins: ["cartpole", "random"],
    seed: 5,
    env: CartPole(max_steps: 200),
    stages: [
        Train(name: "first", agent: Random(), budget: WallTime(0.4)),
        Train(name: "second", env: CartPole(max_steps: 7), agent: Random(), budget: WallTimeOf("first")),
    ],
)
"#;

#[test]
fn wall_time_of_caps_a_stage_at_an_earlier_stage_s_time_in_its_own_env() {
    let (dir, path) = scenario_file(CAPPED);
    let out = dir.path().join("run");
    run_ok(&path, &out);
    let status = |stage: &str| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(out.join(stage).join("status.json")).unwrap())
            .unwrap()
    };
    let (first, second) = (status("first"), status("second"));
    let cap = first["wall_time_s"].as_f64().unwrap();
    let took = second["wall_time_s"].as_f64().unwrap();
    assert!(
        cap >= 0.4 && took >= cap && took < cap + 1.0,
        "{cap} then {took}"
    );
    assert_eq!(
        second["stopped"],
        format!("budget reached: {cap} s of wall time")
    );
    // The second stage's own env: CartPole cut at 7 steps; the scenario's allows 200.
    let lengths = |stage: &str| -> Vec<u64> {
        csv_without_time(&out.join(stage).join("episodes.csv"))
            .iter()
            .map(|r| r[3].parse().unwrap()) // episode, env_steps, return, length, …
            .collect()
    };
    assert!(lengths("second").iter().all(|&l| l <= 7));
    assert!(lengths("first").iter().any(|&l| l > 7));

    let (_d, bad) =
        scenario_file(&CAPPED.replace("WallTimeOf(\"first\")", "WallTimeOf(\"later\")"));
    assert_user_error(
        &rlrt(&["check", bad.to_str().unwrap()]),
        &["WallTimeOf(\"later\") must name an earlier Train stage"],
    );
    let (_d, bad) = scenario_file(&CAPPED.replace("WallTime(0.4)", "WallTime(0)"));
    assert_user_error(
        &rlrt(&["check", bad.to_str().unwrap()]),
        &["WallTime must be a positive number of seconds, got 0"],
    );
}

#[test]
fn check_estimates_the_time_from_earlier_runs_in_runs() {
    let (dir, path) = scenario_file(&GOOD.replace("Episodes(30)", "Steps(2000)"));
    let o = rlrt_in(dir.path(), &["check", path.to_str().unwrap()]);
    let (stdout, _) = text(&o);
    assert!(o.status.success());
    assert!(
        stdout.contains("train") && stdout.contains("no earlier run of this kind of stage"),
        "{stdout}"
    );
    let o = rlrt_in(
        dir.path(),
        &["run", path.to_str().unwrap(), "--out", "runs/one"],
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let status: serde_json::Value = serde_json::from_slice(
        &std::fs::read(dir.path().join("runs/one/train/status.json")).unwrap(),
    )
    .unwrap();
    let per_decision = status["wall_time_s"].as_f64().unwrap() / 2000.0;
    // Twice the steps, three repetitions two at a time: two rounds of twice the measured time.
    let (_d, longer) = scenario_file(&GOOD.replace("Episodes(30)", "Steps(4000)"));
    let o = rlrt_in(
        dir.path(),
        &[
            "check",
            longer.to_str().unwrap(),
            "--reps",
            "3",
            "--jobs",
            "2",
        ],
    );
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stdout.contains("time estimate: 3 repetition(s), 2 at a time")
            && stdout.contains(&format!(
                "{:.1} ms/decision over 1 earlier stage(s): 4000 decisions",
                1e3 * per_decision
            )),
        "{stdout}"
    );
}

#[test]
fn a_malformed_thread_count_is_an_error_that_names_the_variable() {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_rlrt"))
        .args(["plugins"])
        .env("RLRT_THREADS", "two")
        .env("RLRT_PLUGIN_PATH", plugin_dir())
        .output()
        .unwrap();
    assert_user_error(&o, &["RLRT_THREADS=\"two\" is not a positive integer"]);
}

#[test]
fn meaningless_values_are_refused_with_the_fix() {
    let cases: [(&str, &str, &str); 5] = [
        (
            "Eval(every_episodes: 10, episodes: 3)",
            "Eval(every_episodes: 10, episodes: 0)",
            "Eval(episodes: 0) evaluates nothing",
        ),
        (
            "seed: 5,",
            "seed: 5, name: \"../../elsewhere/x\",",
            "must be a plain directory name",
        ),
        (
            "seed: 5,",
            "seed: 5, name: \"/elsewhere/x\",",
            "must be a plain directory name",
        ),
        (
            "seed: 5,",
            "seed: 18446744073709551615, repetitions: 3,",
            "runs past the largest seed",
        ),
        (
            "Episodes(30)",
            "WallTime(-1)",
            "WallTime must be a positive number of seconds",
        ),
    ];
    for (from, to, message) in cases {
        let (_d, path) = scenario_file(&GOOD.replace(from, to));
        assert_user_error(&rlrt(&["check", path.to_str().unwrap()]), &[message]);
    }
    // The same wrap through --seed and --reps.
    let (dir, path) = scenario_file(GOOD);
    let out = dir.path().join("wrap");
    assert_user_error(
        &rlrt(&[
            "run",
            path.to_str().unwrap(),
            "--seed",
            "18446744073709551615",
            "--reps",
            "3",
            "--out",
            out.to_str().unwrap(),
        ]),
        &["runs past the largest seed"],
    );
    assert!(!out.exists(), "nothing is written for a refused run");
    let sticky = "plugins: [\"carracing\", \"random\"],\n    env: CarRacing(max_episode_steps: 0),\n    stages: [Collect(name: \"f\", policy: Sticky(mean_hold: 0.0), steps: 10)],";
    let (_d, path) = scenario_file(&format!("Scenario(\n    {sticky}\n)"));
    assert_user_error(
        &rlrt(&["check", path.to_str().unwrap()]),
        &["max_episode_steps must be at least 1"],
    );
    let (_d, path) = scenario_file(&format!(
        "Scenario(\n    {}\n)",
        sticky.replace("max_episode_steps: 0", "max_episode_steps: 5")
    ));
    assert_user_error(
        &rlrt(&["check", path.to_str().unwrap()]),
        &["Sticky(mean_hold: 0) must be a number of steps, at least 1"],
    );
}

#[test]
fn a_device_or_a_huge_file_is_not_read_as_a_scenario() {
    assert_user_error(
        &rlrt(&["check", "/dev/zero"]),
        &["/dev/zero is not a regular file"],
    );
    let dir = tempfile::tempdir().unwrap();
    let big = dir.path().join("big.ron");
    std::fs::File::create(&big)
        .unwrap()
        .set_len(17 << 20)
        .unwrap();
    assert_user_error(
        &rlrt(&["check", big.to_str().unwrap()]),
        &["a scenario is at most 16777216"],
    );
}

#[test]
fn a_run_never_writes_into_a_folder_that_holds_other_files() {
    let (dir, path) = scenario_file(GOOD);
    let out = dir.path().join("d");
    std::fs::create_dir_all(out.join("train")).unwrap();
    std::fs::write(out.join("train/important.txt"), "x").unwrap();
    assert_user_error(
        &rlrt(&[
            "run",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]),
        &["already exists and is not empty", "choose another --out"],
    );
    assert_eq!(
        std::fs::read_to_string(out.join("train/important.txt")).unwrap(),
        "x"
    );
    assert!(!out.join("meta.json").exists());
    // An empty folder is fine.
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    run_ok(&path, &empty);
}

#[test]
fn a_damaged_run_ron_on_resume_is_blamed_on_run_ron_not_on_the_original_scenario() {
    let (dir, path) = scenario_file(GOOD);
    let out = dir.path().join("run");
    run_ok(&path, &out);
    std::fs::remove_file(out.join("train/status.json")).unwrap();
    let run_ron = out.join("run.ron");
    let damaged = std::fs::read_to_string(&run_ron)
        .unwrap()
        .replace("checkpoint_every: 10", "checkpoint_every: ten");
    std::fs::write(&run_ron, damaged).unwrap();
    let o = rlrt(&["run", "--resume", out.to_str().unwrap()]);
    let at = format!("{}:", run_ron.display());
    assert_user_error(&o, &[&at, "checkpoint_every"]);
    let (_, err) = text(&o);
    assert!(
        !err.contains(&format!("{}:", path.display())),
        "the original scenario is not blamed:\n{err}"
    );
}
