//! Issue 17 through the real binary: oversized DQN configs (case 5), truncated and foreign plugin
//! libraries (case 6), a damaged `replay.bin` (case 7), and the weak errors — a byte-order mark,
//! `--set =5`, a 0-byte `episodes.csv` after a full disk, cross-stage references in `check`.

mod common;

use common::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// `scenarios/cartpole-dqn.ron`, small: 8 000 steps, a checkpoint every 5 episodes.
const CD_SETS: [&str; 4] = [
    "--set",
    "stages.train.budget=Steps(8000)",
    "--set",
    "stages.train.checkpoint_every=5",
];

fn cartpole_dqn() -> String {
    root()
        .join("scenarios/cartpole-dqn.ron")
        .display()
        .to_string()
}

/// `rlrt ARGS` with `RLRT_PLUGIN_PATH` set to `path` (and the artifact cache in a fresh folder).
fn rlrt_with_plugin_path(path: &str, args: &[&str], envs: &[(&str, &Path)]) -> Output {
    let cache = tempfile::tempdir().unwrap();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_rlrt"));
    cmd.args(args)
        .current_dir(root())
        .env("RLRT_CACHE", cache.path())
        .env("RUST_LOG", "info")
        .env("RLRT_PLUGIN_PATH", path);
    for (k, v) in envs {
        cmd.env(k, v);
    }
    cmd.output().expect("rlrt runs")
}

#[test]
fn case_5_a_replay_buffer_or_network_larger_than_memory_is_an_error_that_says_what_fits() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = cartpole_dqn();
    let out = dir.path().join("replay");
    let o = rlrt(&[
        "run",
        &scenario,
        "--out",
        out.to_str().unwrap(),
        "--set",
        "stages.train.agent.replay_capacity=100000000000",
    ]);
    assert_user_error(
        &o,
        &[
            "a replay buffer of 100000000000 transitions",
            "is available (",
            "fits (half the memory available",
        ],
    );
    let out = dir.path().join("hidden");
    let o = rlrt(&[
        "run",
        &scenario,
        "--out",
        out.to_str().unwrap(),
        "--set",
        "stages.train.agent.hidden=[100000000]",
    ]);
    assert_user_error(&o, &["Dqn's networks", "is available (", "`hidden: ["]);
    // The width it names is a real one, far below the one asked for.
    let (_, err) = text(&o);
    let fits = err
        .split("`hidden: [")
        .nth(1)
        .and_then(|r| r.split(']').next())
        .unwrap()
        .to_string();
    let width: usize = fits.parse().unwrap();
    assert!((1000..100_000_000).contains(&width), "{err}");
}

/// Copies of a real plugin cut to 1 % and to 50 kB, in a folder searched before the real one.
fn truncated_copies() -> (tempfile::TempDir, Vec<PathBuf>) {
    let real = plugin_dir().join("librlrt_cartpole.so");
    let bytes = std::fs::read(&real).unwrap();
    let dirs = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for (sub, len) in [("one-percent", bytes.len() / 100), ("fifty-kb", 50_000)] {
        let d = dirs.path().join(sub);
        std::fs::create_dir_all(&d).unwrap();
        let f = d.join("librlrt_cartpole.so");
        std::fs::write(&f, &bytes[..len]).unwrap();
        files.push(f);
    }
    (dirs, files)
}

#[test]
fn case_6_a_truncated_plugin_on_the_search_path_is_reported_by_name_and_skipped() {
    let (_dirs, files) = truncated_copies();
    let search: Vec<String> = files
        .iter()
        .map(|f| f.parent().unwrap().display().to_string())
        .chain([plugin_dir().display().to_string()])
        .collect();
    let search = search.join(":");

    let o = rlrt_with_plugin_path(&search, &["plugins"], &[]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}\n{err}");
    for f in &files {
        assert!(
            out.contains(&format!(
                "cartpole — skipped {}: {} is not a usable library",
                f.display(),
                f.display()
            )),
            "{out}"
        );
    }
    assert!(out.contains("truncated?)"), "{out}");
    assert!(
        out.contains(&format!(
            "cartpole — rlrt-cartpole 0.1.0 ({})",
            plugin_dir().join("librlrt_cartpole.so").display()
        )),
        "the good copy after them is listed:\n{out}"
    );

    let scenario = root().join("scenarios/cartpole-random.ron");
    let o = rlrt_with_plugin_path(&search, &["check", scenario.to_str().unwrap()], &[]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}\n{err}");
    assert!(out.starts_with("ok: "), "{out}");
    for f in &files {
        assert!(
            err.contains("skipped a copy earlier on the search path")
                && err.contains(&f.display().to_string()),
            "the broken copy is named in a warning:\n{err}"
        );
    }

    // Named by its path, with no other copy to fall back on, the truncated file is the error.
    let named = std::fs::read_to_string(&scenario).unwrap().replace(
        "\"cartpole\"",
        &format!("{:?}", files[1].display().to_string()),
    );
    let (_d, named) = scenario_file(&named);
    let o = rlrt_with_plugin_path(&search, &["check", named.to_str().unwrap()], &[]);
    assert_user_error(
        &o,
        &[
            &format!("{} is not a usable library", files[1].display()),
            "fix: rebuild it",
        ],
    );
}

#[test]
fn case_6_a_foreign_library_named_in_a_scenario_is_refused_without_running_its_code() {
    let dir = tempfile::tempdir().unwrap();
    let mark = dir.path().join("initialiser-ran");
    let scenario = root().join("tests/fixtures/foreign.ron");
    let o = rlrt_with_plugin_path(
        &plugin_dir().display().to_string(),
        &["check", scenario.to_str().unwrap()],
        &[("RLRT_TEST_FOREIGN_MARK", &mark)],
    );
    assert_user_error(
        &o,
        &[
            "librlrt_test_foreign.so is not an rlrt plugin",
            "`.rlrt_plugin` manifest section",
            "refused before any of its code ran",
        ],
    );
    assert!(
        !mark.exists(),
        "the library's initialiser ran: {}",
        std::fs::read_to_string(&mark).unwrap_or_default()
    );
}

/// Every file named `name` under `dir`.
fn find_all(dir: &Path, name: &str) -> Vec<PathBuf> {
    let mut found = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            found.extend(find_all(&p, name));
        } else if p.file_name().is_some_and(|n| n == name) {
            found.push(p);
        }
    }
    found
}

/// A finished small CD run made unfinished again: `status.json` removed, the budget raised.
fn unfinished_dqn_run(dir: &Path) -> PathBuf {
    let run = dir.join("run");
    let mut args = vec!["run".to_string(), cartpole_dqn(), "--out".into()];
    args.push(run.display().to_string());
    args.extend(CD_SETS.iter().map(|s| s.to_string()));
    args.extend(
        [
            "--set",
            "stages.train.agent.warmup_steps=300",
            "--set",
            "stages.train.agent.batch_size=32",
            "--set",
            "stages.train.agent.hidden=[32, 32]",
            "--set",
            "stages.train.budget=Episodes(12)",
            "--set",
            "stages.train.eval=None",
        ]
        .map(String::from),
    );
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = rlrt(&args);
    assert!(o.status.success(), "{:?}", text(&o));
    std::fs::remove_file(run.join("train/status.json")).unwrap();
    let ron = std::fs::read_to_string(run.join("run.ron"))
        .unwrap()
        .replace("Episodes(12)", "Episodes(15)");
    std::fs::write(run.join("run.ron"), ron).unwrap();
    run
}

#[test]
fn case_7_random_bytes_in_replay_bin_are_refused_on_resume_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let run = unfinished_dqn_run(dir.path());
    let replays = find_all(&run.join("train"), "replay.bin");
    assert!(!replays.is_empty(), "the checkpoint has a replay.bin");
    // Keep the magic number and the header, make everything after it random (seeded).
    let mut state = 0x2545_f491_4f6c_dd1du64;
    for f in &replays {
        let mut bytes = std::fs::read(f).unwrap();
        for b in bytes.iter_mut().skip(8 + 8 * 14) {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            *b = state as u8;
        }
        std::fs::write(f, bytes).unwrap();
    }
    let o = rlrt(&["run", "--resume", run.to_str().unwrap()]);
    // The checkpoint's own checksums catch it first; the replay file's check (plugins/dqn's
    // tests) is what a load outside a run meets.
    assert_user_error(&o, &["replay.bin", "does not match the checksum"]);
    let (_, err) = text(&o);
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn a_truncated_state_json_is_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let run = unfinished_dqn_run(dir.path());
    for f in find_all(&run.join("train"), "state.json") {
        let bytes = std::fs::read(&f).unwrap();
        std::fs::write(&f, &bytes[..bytes.len() / 2]).unwrap();
    }
    let o = rlrt(&["run", "--resume", run.to_str().unwrap()]);
    assert_user_error(&o, &["state.json", "does not match the checksum"]);
}

const SMALL: &str = r#"
Scenario(
    plugins: ["cartpole", "random"],
    seed: 5,
    env: CartPole(max_steps: 200),
    stages: [
        Train(name: "train", agent: Random(), budget: Episodes(20), checkpoint_every: 10),
    ],
)
"#;

#[test]
fn a_zero_byte_episodes_csv_left_by_a_full_disk_is_an_error_that_names_the_file_and_the_fix() {
    let (dir, path) = scenario_file(SMALL);
    let run = dir.path().join("run");
    run_ok(&path, &run);
    std::fs::remove_file(run.join("train/status.json")).unwrap();
    let ron = std::fs::read_to_string(run.join("run.ron"))
        .unwrap()
        .replace("Episodes(20)", "Episodes(25)");
    std::fs::write(run.join("run.ron"), ron).unwrap();
    std::fs::write(run.join("train/episodes.csv"), "").unwrap();
    // The checkpoint recorded 20 rows: continuing would leave a table that starts at episode 21.
    let o = rlrt(&["run", "--resume", run.to_str().unwrap()]);
    assert_user_error(
        &o,
        &[
            "episodes.csv has 0 data rows but the checkpoint recorded 20",
            "remove the stage folder",
        ],
    );
}

#[test]
fn a_byte_order_mark_is_ignored_and_a_set_without_a_path_is_blamed_on_the_set() {
    let (_d, path) = scenario_file(&format!("\u{feff}{SMALL}"));
    let o = rlrt(&["check", path.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));

    let (_d, path) = scenario_file(SMALL);
    let o = rlrt(&["check", path.to_str().unwrap(), "--set", "=5"]);
    assert_user_error(
        &o,
        &["`--set =5`: the path before `=` is empty", "PATH=VALUE"],
    );
    let (_, err) = text(&o);
    assert!(!err.contains(" | "), "no line of the file is shown:\n{err}");

    // A value that does not parse is the --set's error, not a line of the file.
    let o = rlrt(&[
        "check",
        path.to_str().unwrap(),
        "--set",
        "stages.train.budget=Episodes(\"x\")",
    ]);
    assert_user_error(&o, &["`--set stages.train.budget=Episodes(\"x\")` (column"]);
}

const LPSA: &str = r#"
Scenario(
    plugins: ["carracing", "vae", "dqn", "lpsa"],
    env: CarRacing(actions: Paper20, variant: Paper),
    stages: [
        Collect(name: "frames", policy: Random, steps: 100, view: [Resize(64, 64)]),
        Fit(name: "vae", data: "frames", model: Vae(latent: 8, batch: 8, batches: 2)),
        Train(
            name: "abstract",
            view: [ActionRepeat(3), Resize(64, 64), Encode("vae"), FrameStack(4)],
            agent: Dqn(warmup_steps: 10),
            budget: Steps(100),
        ),
        Train(
            name: "ground",
            view: [ActionRepeat(3), Grayscale(), FrameStack(4)],
            agent: Dqn(warmup_steps: 10),
            shaper: Lpsa(abstraction: "vae", values: "abstract"),
            budget: Steps(100),
        ),
    ],
)
"#;

#[test]
fn check_refuses_cross_stage_references_to_missing_later_or_wrong_kind_stages() {
    let (_d, path) = scenario_file(LPSA);
    let p = path.to_str().unwrap();
    let o = rlrt(&["check", p]);
    assert!(o.status.success(), "{:?}", text(&o));
    let cases = [
        (
            "values: \"abstract\"",
            "values: \"abstrct\"",
            "stage `ground`: `Lpsa` field `values` must name an earlier Train stage; `abstrct` is no stage of this scenario (earlier Train stages: `abstract`)",
            "scenario.ron:14:9:",
        ),
        (
            "abstraction: \"vae\"",
            "abstraction: \"frames\"",
            "`Lpsa` field `abstraction` must name a Fit stage; `frames` is a Collect stage",
            "scenario.ron:14:9:",
        ),
        (
            "Encode(\"vae\")",
            "Encode(\"later\")",
            "stage `abstract`: `Encode` field `Encode` must name an earlier Fit stage; `later` is no stage",
            "scenario.ron:8:9:",
        ),
        (
            "data: \"frames\"",
            "data: \"abstract\"",
            "stage `vae`: `data` must name an earlier Collect stage; `abstract` is a later stage (stages run in order)",
            "scenario.ron:7:9:",
        ),
    ];
    for (from, to, message, position) in cases {
        let (_d, path) = scenario_file(&LPSA.replace(from, to));
        let o = rlrt(&["check", path.to_str().unwrap()]);
        assert_user_error(&o, &[message, position]);
    }
}

// Issue 27 through the real binary: lock files never followed through links (item 2), the
// checkpoint seal (item 3), sizes nobody checked (item 6), weak errors (items 7 and 9), the
// cache's manifest (item 4), an unusable cache (item 8) and run-directory creation races (5).

/// A finished SMALL run in `dir/run` and a file beside it that must never change.
fn run_and_victim(dir: &Path) -> (PathBuf, PathBuf) {
    let (_d, path) = scenario_file(SMALL);
    let run = dir.join("run");
    run_ok(&path, &run);
    let victim = dir.join("precious.txt");
    std::fs::write(&victim, "precious data\n").unwrap();
    (run, victim)
}

/// Replaces `link` (a lock file a run left behind) with a symbolic link to `target`.
fn plant_symlink(target: &Path, link: &Path) {
    let _ = std::fs::remove_file(link);
    std::os::unix::fs::symlink(target, link).unwrap();
}

#[test]
fn a_planted_writer_lock_symlink_is_refused_by_status_and_its_target_is_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let (run, victim) = run_and_victim(dir.path());
    let lock = run.join(".writer.lock");
    plant_symlink(&victim, &lock);
    let o = rlrt(&["status", run.to_str().unwrap()]);
    assert_user_error(
        &o,
        &[
            &format!("the lock file {} is a symbolic link", lock.display()),
            &victim.display().to_string(),
            "remove the link",
        ],
    );
    let o = rlrt(&["run", "--resume", run.to_str().unwrap()]);
    assert_user_error(&o, &[".writer.lock", "is a symbolic link"]);
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious data\n");
    // A dangling link is refused too, and its target is never created.
    let nowhere = dir.path().join("created-through-the-link");
    plant_symlink(&nowhere, &lock);
    let o = rlrt(&["run", "--resume", run.to_str().unwrap()]);
    assert_user_error(&o, &[".writer.lock", "is a symbolic link"]);
    assert!(!nowhere.exists(), "the lock was opened through the link");
}

#[test]
fn a_planted_run_lock_symlink_or_hard_link_is_refused_by_resume_and_its_target_is_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let (run, victim) = run_and_victim(dir.path());
    let lock = run.join(".run.lock");
    plant_symlink(&victim, &lock);
    let o = rlrt(&["run", "--resume", run.to_str().unwrap()]);
    assert_user_error(
        &o,
        &[
            &format!("the lock file {} is a symbolic link", lock.display()),
            "remove the link",
        ],
    );
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious data\n");
    std::fs::remove_file(&lock).unwrap();
    std::fs::hard_link(&victim, &lock).unwrap();
    let o = rlrt(&["run", "--resume", run.to_str().unwrap()]);
    assert_user_error(&o, &[".run.lock", "has 2 hard links", "rm "]);
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious data\n");
    // Once the planted file is gone, the run resumes (it is complete: nothing to do).
    std::fs::remove_file(&lock).unwrap();
    let o = rlrt(&["run", "--resume", run.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));
}

#[test]
fn an_unsealed_runner_json_is_refused_unless_accept_unverified_is_given() {
    let dir = tempfile::tempdir().unwrap();
    let run = unfinished_dqn_run(dir.path());
    let runner = run.join("train/checkpoint/runner.json");
    let sealed: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&runner).unwrap()).unwrap();
    assert!(sealed["blake3"].is_string(), "{sealed}");
    // The older form: the counters alone, no checksum.
    std::fs::write(
        &runner,
        serde_json::to_vec_pretty(&sealed["progress"]).unwrap(),
    )
    .unwrap();
    let o = rlrt(&["run", "--resume", run.to_str().unwrap()]);
    assert_user_error(
        &o,
        &[
            &format!("{} carries no checksum", runner.display()),
            "--accept-unverified",
        ],
    );
    assert!(
        !run.join("train/status.json").exists(),
        "the refused resume ran the stage"
    );
    let o = rlrt(&[
        "run",
        "--resume",
        run.to_str().unwrap(),
        "--accept-unverified",
    ]);
    let (_, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("resuming unverified"), "{err}");
    let rows = csv_without_time(&run.join("train/episodes.csv"));
    assert_eq!(rows.len(), 15, "the run continued to its 15 episodes");
    let o = rlrt(&[
        "run",
        "scenarios/cartpole-random.ron",
        "--accept-unverified",
        "--out",
        "/nonexistent/never",
    ]);
    assert_user_error(&o, &["--accept-unverified needs --resume RUN_DIR"]);
}

#[test]
fn thread_counts_repetitions_and_sweeps_beyond_their_caps_are_refused_at_once() {
    let (_d, path) = scenario_file(SMALL);
    let p = path.to_str().unwrap();
    let o = rlrt_with_plugin_path(
        &plugin_dir().display().to_string(),
        &["check", p],
        &[("RLRT_THREADS", Path::new("100000"))],
    );
    assert_user_error(&o, &["RLRT_THREADS=\"100000\"", "at most", "per core"]);
    let started = std::time::Instant::now();
    let max = u64::MAX.to_string();
    for reps in ["1000000000", max.as_str()] {
        let o = rlrt(&["run", p, "--reps", reps, "--out", "/nonexistent/never"]);
        assert_user_error(
            &o,
            &[&format!("--reps {reps}"), "at most 100000 repetitions"],
        );
        let o = rlrt(&["check", p, "--reps", reps]);
        assert_user_error(&o, &[&format!("--reps {reps}"), "at most 100000"]);
    }
    let values: Vec<String> = (1..=1000).map(|i| format!("Episodes({i})")).collect();
    let axis = format!("stages.train.budget={}", values.join(","));
    let seeds: Vec<String> = (0..1000).map(|i| i.to_string()).collect();
    let other = format!("stages.train.checkpoint_every={}", seeds[1..].join(","));
    let o = rlrt(&[
        "run",
        p,
        "--sweep",
        &axis,
        "--sweep",
        &other,
        "--out",
        "/nonexistent/never",
    ]);
    assert_user_error(
        &o,
        &[
            "more than 10000 points",
            "1000 value(s) of stages.train.budget",
        ],
    );
    let o = rlrt(&[
        "run",
        p,
        "--sweep",
        &axis,
        "--reps",
        "1000",
        "--out",
        "/nonexistent/never",
    ]);
    assert_user_error(&o, &["1000000 tasks", "at most 100000"]);
    assert!(
        started.elapsed() < std::time::Duration::from_secs(60),
        "the refusals took {:?}",
        started.elapsed()
    );
}

#[test]
fn check_of_a_proc_file_reads_at_most_the_scenario_limit() {
    let o = rlrt(&["check", "/proc/self/pagemap"]);
    assert_user_error(
        &o,
        &["/proc/self/pagemap", "holds more than 16777216 bytes"],
    );
}

const FRAMES_AND_VAE: &str = r#"
Scenario(
    plugins: ["carracing", "vae"],
    env: CarRacing(actions: Paper20, variant: Paper),
    stages: [
        Collect(name: "frames", policy: Random, steps: 20, view: [Resize(64, 64)]),
        Fit(name: "vae", data: "frames", model: Vae(latent: 8, batch: 8, batches: 2)),
    ],
)
"#;

#[test]
fn a_huge_vae_latent_or_resize_is_a_memory_error_not_an_allocation_abort() {
    let dir = tempfile::tempdir().unwrap();
    let (_d, path) = scenario_file(&FRAMES_AND_VAE.replace("latent: 8", "latent: 100000000"));
    let out = dir.path().join("vae");
    let o = rlrt(&[
        "run",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_user_error(
        &o,
        &[
            "Vae(latent: 100000000)'s layers needs at least",
            "is available (",
            "fits; lower `latent`",
        ],
    );
    let (_d, path) =
        scenario_file(&FRAMES_AND_VAE.replace("Resize(64, 64)", "Resize(1000000, 1000000)"));
    let out = dir.path().join("resize");
    let o = rlrt(&[
        "run",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_user_error(
        &o,
        &[
            "Resize(1000000, 1000000)",
            "needs at least",
            "is available (",
            "give Resize a smaller size",
        ],
    );
}

#[test]
fn weak_errors_a_stage_name_with_a_newline_a_label_with_one_task_alone_and_render_txt() {
    let (_d, path) = scenario_file(&SMALL.replace("name: \"train\"", "name: \"tr\\nain\""));
    let o = rlrt(&["check", path.to_str().unwrap()]);
    assert_user_error(&o, &["stage name \"tr\\nain\"", "control character"]);
    let (_d, path) = scenario_file(SMALL);
    let o = rlrt(&["report", "runs/x", "--label", "runs/x=a\nb"]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("control character"), "{err}");
    let o = rlrt(&[
        "run",
        path.to_str().unwrap(),
        "--task",
        "0",
        "--out",
        "/nonexistent/never",
    ]);
    assert_user_error(&o, &["--task 0 needs --resume RUN_DIR"]);
    let dir = tempfile::tempdir().unwrap();
    let gif = dir.path().join("a.txt");
    let o = rlrt(&[
        "render",
        path.to_str().unwrap(),
        "--out",
        gif.to_str().unwrap(),
    ]);
    assert_user_error(&o, &["must end in `.gif`", "a.gif"]);
    assert!(!gif.exists());
}

#[test]
fn status_names_a_damaged_or_missing_task_json_and_a_damaged_status_json() {
    let dir = tempfile::tempdir().unwrap();
    let run = unfinished_dqn_run(dir.path());
    let status = |needles: &[&str]| {
        let o = rlrt(&["status", run.to_str().unwrap()]);
        let (out, err) = text(&o);
        assert!(o.status.success(), "{err}");
        for n in needles {
            assert!(out.contains(n), "status lacks `{n}`:\n{out}");
        }
        assert!(!out.contains("not started"), "{out}");
    };
    let record = run.join("task.json");
    std::fs::write(&record, "{\"task\": 0, \"lab").unwrap();
    status(&[
        "failed",
        "task.json is damaged",
        "12/15 episodes",
        "resume to continue",
    ]);
    std::fs::remove_file(&record).unwrap();
    status(&["failed", "task.json is missing", "12/15 episodes"]);
    std::fs::write(run.join("train/status.json"), "{\"stage\": \"tr").unwrap();
    status(&[
        "failed",
        "status.json is damaged",
        "resume to run stage `train` again",
    ]);
}

#[test]
fn report_names_the_seed_when_two_runs_of_the_same_seed_are_pooled() {
    let dir = tempfile::tempdir().unwrap();
    let (_d, path) = scenario_file(SMALL);
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    run_ok(&path, &a);
    run_ok(&path, &b);
    let out = dir.path().join("report");
    let o = rlrt(&[
        "report",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-strip",
    ]);
    let (stdout, err) = text(&o);
    assert!(o.status.success(), "{stdout}\n{err}");
    assert!(
        err.contains("both ran seed 5") && err.contains("not two independent ones"),
        "{err}"
    );
}

#[test]
fn a_cache_entry_edited_through_a_run_directory_is_detected_and_rebuilt() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let (_d, path) = scenario_file(SMALL);
    let p = path.to_str().unwrap();
    let run = |name: &str| {
        let out = dir.path().join(name);
        let o = rlrt_with_cache(&root(), &cache, &["run", p, "--out", out.to_str().unwrap()]);
        let (_, err) = text(&o);
        assert!(o.status.success(), "{err}");
        (out.join("train/episodes.csv"), err)
    };
    let (first, _) = run("a");
    let original = csv_without_time(&first);
    let (second, err) = run("b");
    assert!(err.contains("reused from the cache"), "{err}");
    // Edit b's table in place: b's file is a hard link into the cache entry.
    use std::io::Write;
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(&second)
        .unwrap();
    f.write_all(b"999,1,0.0,1.0\n").unwrap();
    drop(f);
    let (third, err) = run("c");
    assert!(
        err.contains("is not reused")
            && err.contains("episodes.csv was changed after it was stored"),
        "{err}"
    );
    assert!(!err.contains("reused from the cache"), "{err}");
    assert_eq!(csv_without_time(&third), original, "c recomputed the stage");
    let log = std::fs::read_to_string(cache.join("cache.log")).unwrap();
    assert_eq!(log.matches(" poisoned ").count(), 1, "{log}");
    assert_eq!(log.matches(" built ").count(), 2, "{log}");
    // The rebuilt entry is reused again.
    let (_, err) = run("d");
    assert!(err.contains("reused from the cache"), "{err}");
}

#[test]
fn a_cache_that_is_a_file_costs_the_sharing_not_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let not_a_folder = dir.path().join("cache-file");
    std::fs::write(&not_a_folder, "not a folder").unwrap();
    let (_d, path) = scenario_file(SMALL);
    let out = dir.path().join("run");
    let o = rlrt_with_cache(
        &root(),
        &not_a_folder,
        &[
            "run",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let (_, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("cannot be used") && err.contains("computing the stage without it"),
        "{err}"
    );
    assert!(out.join("train/status.json").exists());
    assert_eq!(
        std::fs::read_to_string(&not_a_folder).unwrap(),
        "not a folder"
    );
}

#[test]
fn two_runs_racing_into_one_out_leave_one_whole_run_and_tell_the_other_so() {
    let (_d, path) = scenario_file(SMALL);
    for attempt in 0..6 {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("race");
        let children: Vec<_> = ["1", "2"]
            .iter()
            .map(|seed| {
                Command::new(env!("CARGO_BIN_EXE_rlrt"))
                    .args(["run", path.to_str().unwrap(), "--seed", seed, "--out"])
                    .arg(&out)
                    .env("RLRT_CACHE", dir.path().join("cache"))
                    .env("RLRT_PLUGIN_PATH", plugin_dir())
                    .stdout(std::process::Stdio::piped())
                    .stderr(std::process::Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        let outputs: Vec<Output> = children
            .into_iter()
            .map(|c| c.wait_with_output().unwrap())
            .collect();
        let winners: Vec<usize> = (0..2).filter(|&i| outputs[i].status.success()).collect();
        assert_eq!(
            winners.len(),
            1,
            "attempt {attempt}: {:?}",
            outputs.iter().map(text).collect::<Vec<_>>()
        );
        let (winner, loser) = (winners[0], 1 - winners[0]);
        assert_user_error(&outputs[loser], &["already holds a run"]);
        let seed = winner + 1;
        let ron = std::fs::read_to_string(out.join("run.ron")).unwrap();
        assert!(
            ron.contains(&format!("seed: {seed},")),
            "attempt {attempt}: run.ron is not the winner's (seed {seed}):\n{ron}"
        );
        let meta: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("meta.json")).unwrap()).unwrap();
        assert_eq!(meta["seed"], seed as u64, "attempt {attempt}");
        let leftovers: Vec<_> = std::fs::read_dir(&out)
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
            .collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
    }
}

/// Every file under `dir` (lock files included): its path, length, modification time and bytes.
fn snapshot(dir: &Path) -> Vec<(PathBuf, u64, std::time::SystemTime, Vec<u8>)> {
    let mut files = Vec::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(d) = pending.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let meta = std::fs::symlink_metadata(e.path()).unwrap();
            if meta.is_dir() {
                pending.push(e.path());
            } else {
                let bytes = std::fs::read(e.path()).unwrap_or_default();
                files.push((e.path(), meta.len(), meta.modified().unwrap(), bytes));
            }
        }
    }
    files.sort_by(|a, b| a.0.cmp(&b.0));
    files
}

#[test]
fn status_writes_nothing_so_it_works_on_a_read_only_file_system() {
    let dir = tempfile::tempdir().unwrap();
    let (_d, path) = scenario_file(SMALL);
    let run = dir.path().join("run");
    run_ok(&path, &run);
    let locks: Vec<PathBuf> = snapshot(&run)
        .into_iter()
        .map(|f| f.0)
        .filter(|p| p.to_string_lossy().ends_with(".lock"))
        .collect();
    assert!(!locks.is_empty(), "the run left no lock file to probe");
    let before = snapshot(&run);
    let o = rlrt(&["status", run.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}{err}");
    assert!(out.contains("done"), "{out}");
    assert!(
        before == snapshot(&run),
        "rlrt status changed, created or removed a file in the run directory"
    );
}

/// `rlrt ARGS` unable to write more than 512 bytes to any file (`ulimit -f 1`, with SIGXFSZ
/// ignored so a write past it fails as on a full disk).
fn rlrt_with_a_full_disk(args: &[&str]) -> Output {
    let cache = tempfile::tempdir().unwrap();
    Command::new("sh")
        .arg("-c")
        .arg("trap '' XFSZ; ulimit -f 1; exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_rlrt"))
        .args(args)
        .current_dir(root())
        .env("RLRT_CACHE", cache.path())
        .env("RLRT_PLUGIN_PATH", plugin_dir())
        .output()
        .expect("sh runs")
}

#[test]
fn a_start_that_a_full_disk_stops_leaves_nothing_that_blocks_a_retry() {
    let dir = tempfile::tempdir().unwrap();
    let (_d, path) = scenario_file(SMALL);
    let run = dir.path().join("run");
    let (scenario, out) = (path.to_str().unwrap(), run.to_str().unwrap());
    let o = rlrt_with_a_full_disk(&["run", scenario, "--out", out]);
    assert_user_error(
        &o,
        &[
            &format!("creating the run in {out} failed; nothing of it was kept"),
            "run the same command again",
        ],
    );
    let left: Vec<String> = std::fs::read_dir(&run)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        left.iter().all(|n| n == ".run.lock"),
        "left behind: {left:?}"
    );
    let o = rlrt(&["run", "--resume", out]);
    assert_user_error(&o, &["is not a run directory (no readable run.ron)"]);
    run_ok(&path, &run);
    assert!(run.join("run.ron").exists() && run.join("meta.json").exists());
}

#[test]
fn render_of_an_env_without_pictures_says_so_without_advising_the_default() {
    let dir = tempfile::tempdir().unwrap();
    let gif = dir.path().join("cartpole.gif");
    let scenario = root().join("scenarios/cartpole-random.ron");
    let o = rlrt(&[
        "render",
        scenario.to_str().unwrap(),
        "--out",
        gif.to_str().unwrap(),
    ]);
    assert_user_error(&o, &["gives no picture to record", "such as CarRacing"]);
    let (_, err) = text(&o);
    assert!(!err.contains("--picture human"), "{err}");
}

#[test]
fn an_lpsa_frame_stack_the_abstract_agent_does_not_take_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = root().join("scenarios/lpsa-smoke.ron");
    let out = dir.path().join("run");
    let o = rlrt(&[
        "run",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--set",
        "stages.ground.shaper.frame_stack=3",
    ]);
    assert_user_error(
        &o,
        &[
            "Lpsa(frame_stack: 3) stacks 3 latent vectors",
            "set `frame_stack` to the n of the abstract agent's stage's `FrameStack(n)` view",
        ],
    );
}
