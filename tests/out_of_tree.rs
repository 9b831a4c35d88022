//! An out-of-tree plugin — the book tutorial's gridworld, a crate with its own workspace that
//! depends on rlrt-core by path — builds with plain `cargo build` and runs under `rlrt`.

mod common;

use common::*;
use std::process::Command;

#[test]
fn out_of_tree_plugin_builds_loads_and_runs_with_a_shaper() {
    let crate_dir = root().join("book/tutorial/gridworld");
    // The same dependency versions as the host: start from the workspace's lock file.
    std::fs::copy(root().join("Cargo.lock"), crate_dir.join("Cargo.lock")).unwrap();
    let target = root().join("target/out-of-tree");
    let mut build = Command::new(env!("CARGO"));
    build
        .arg("build")
        .arg("--target-dir")
        .arg(&target)
        .current_dir(&crate_dir);
    let profile_dir = if cfg!(debug_assertions) {
        "debug"
    } else {
        "release"
    };
    if !cfg!(debug_assertions) {
        build.arg("--release");
    }
    let status = build.status().expect("cargo runs");
    assert!(status.success(), "building the out-of-tree plugin failed");
    let plugin_dir = target.join(profile_dir);
    assert!(plugin_dir.join("libgridworld.so").exists());

    let dir = tempfile::tempdir().unwrap();
    let scenario = std::fs::read_to_string(crate_dir.join("gridworld.ron"))
        .unwrap()
        .replace(
            "[\"target/debug\", \"target/release\"]",
            &format!("[{:?}]", plugin_dir.display().to_string()),
        );
    let path = dir.path().join("gridworld.ron");
    std::fs::write(&path, scenario).unwrap();
    let out = dir.path().join("run");
    let o = rlrt(&[
        "run",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    let rows = csv_without_time(&out.join("train/episodes.csv"));
    assert_eq!(rows.len(), 20);
    for r in &rows {
        // Columns without time: episode, env_steps, return, length, shaped_return, ...
        let (ret, shaped): (f64, f64) = (r[2].parse().unwrap(), r[4].parse().unwrap());
        // Potential-based shaping from the start (Φ = −0.8) adds about +0.8 when the goal is reached.
        assert!(shaped != ret, "the shaper changed the reward: {r:?}");
    }
    let listed = text(&rlrt(&["plugins", "--path", plugin_dir.to_str().unwrap()])).0;
    assert!(
        listed.contains("GridWorld") && listed.contains("GoalDistance"),
        "{listed}"
    );
}

#[test]
fn new_plugin_scaffolds_build_and_load_for_every_kind() {
    let dir = tempfile::tempdir().unwrap();
    let target = root().join("target/out-of-tree");
    for (kind, name, component) in [
        ("env", "my_env", "Chain"),
        ("agent", "my_agent", "Constant"),
        ("abstraction", "my_abstraction", "ChannelMeans"),
        ("shaper", "my_shaper", "StepPenalty"),
    ] {
        let crate_dir = dir.path().join(name);
        let o = rlrt(&[
            "new-plugin",
            name,
            "--kind",
            kind,
            "--dir",
            crate_dir.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{:?}", text(&o));
        let mut build = Command::new(env!("CARGO"));
        build
            .arg("build")
            .arg("--target-dir")
            .arg(&target)
            .current_dir(&crate_dir);
        if !cfg!(debug_assertions) {
            build.arg("--release");
        }
        assert!(
            build.status().unwrap().success(),
            "the {kind} scaffold builds"
        );
        let lib_dir = target.join(if cfg!(debug_assertions) {
            "debug"
        } else {
            "release"
        });
        let (listed, _) = text(&rlrt(&["plugins", "--path", lib_dir.to_str().unwrap()]));
        assert!(
            listed.contains(&format!("{name} — {name} 0.1.0")) && listed.contains(component),
            "{listed}"
        );
    }
    // The chain env runs under the stock random agent.
    let lib_dir = target.join(if cfg!(debug_assertions) {
        "debug"
    } else {
        "release"
    });
    let scenario = format!(
        "Scenario(plugins: [\"my_env\", \"random\"], plugin_paths: [{:?}], env: Chain(length: 4), \
         stages: [Train(name: \"t\", agent: Random(), budget: Episodes(3))])",
        lib_dir.display().to_string()
    );
    let path = dir.path().join("chain.ron");
    std::fs::write(&path, scenario).unwrap();
    let o = rlrt(&[
        "run",
        path.to_str().unwrap(),
        "--out",
        dir.path().join("run").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    // Bad names and existing directories are refused.
    assert_user_error(
        &rlrt(&["new-plugin", "Bad-Name", "--kind", "env", "--dir", "/tmp/x"]),
        &["lower-case"],
    );
    assert_user_error(
        &rlrt(&[
            "new-plugin",
            "ok",
            "--kind",
            "env",
            "--dir",
            dir.path().to_str().unwrap(),
        ]),
        &["already exists"],
    );
}
