//! A stage's checkpoint on resume: a rotation that a kill interrupted is recovered (not a silent
//! restart from episode 0), a damaged or edited checkpoint is refused with the file named and no
//! data lost, the final evaluation is not written twice, and planted symlinks are not followed.

mod common;

use common::*;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The run of these tests: 55 episodes of a small CartPole DQN, an evaluation every 10 and a
/// final one at 55, checkpoints only when interrupted or done.
fn args(out: &Path) -> Vec<String> {
    small_cartpole_dqn(out, 55, 1000)
}

/// The whole run, uninterrupted.
fn full_run(out: &Path) {
    let a = args(out);
    let o = rlrt(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{:?}", text(&o));
}

/// The run stopped by Ctrl-C after at least 8 episodes: the stage checkpoints and is unfinished.
fn interrupted_run(out: &Path, cache: &Path) -> PathBuf {
    let child = spawn_rlrt(&args(out), cache);
    wait_for_rows(&out.join("train/episodes.csv"), 8);
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = { child }.wait().unwrap();
    assert_eq!(status.code(), Some(3), "an interrupted run exits 3");
    let stage = out.join("train");
    assert!(stage.join("checkpoint/runner.json").exists());
    let status = std::fs::read_to_string(stage.join("status.json")).unwrap();
    assert!(status.contains("\"completed\": false"), "{status}");
    stage
}

fn resume(out: &Path) -> std::process::Output {
    rlrt(&["run", "--resume", out.to_str().unwrap()])
}

fn assert_same_tables(a: &Path, b: &Path) {
    for table in ["episodes.csv", "eval.csv", "learn.csv"] {
        let (x, y) = (a.join("train").join(table), b.join("train").join(table));
        if table == "learn.csv" && !y.exists() {
            continue;
        }
        assert_eq!(
            csv_without_time(&x),
            csv_without_time(&y),
            "{table} differs from the uninterrupted run"
        );
    }
}

#[test]
fn an_interrupted_rotation_is_recovered_not_restarted() {
    let tmp = tempfile::tempdir().unwrap();
    let full = tmp.path().join("full");
    full_run(&full);

    // Killed after `checkpoint/` became `checkpoint.old/`, before `checkpoint.tmp/` was renamed.
    let part = tmp.path().join("part");
    let stage = interrupted_run(&part, &tmp.path().join("cache1"));
    std::fs::rename(stage.join("checkpoint"), stage.join("checkpoint.tmp")).unwrap();
    let before = std::fs::read_to_string(stage.join("episodes.csv")).unwrap();
    let o = resume(&part);
    let (_, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("continuing from"), "{err}");
    let after = std::fs::read_to_string(stage.join("episodes.csv")).unwrap();
    assert!(
        after.starts_with(&before),
        "the rows written before the kill are kept as they were (a restart rewrites them)"
    );
    assert_same_tables(&part, &full);

    // Killed while writing a new `checkpoint.tmp/`, the old one already moved aside.
    let part = tmp.path().join("part2");
    let stage = interrupted_run(&part, &tmp.path().join("cache2"));
    std::fs::rename(stage.join("checkpoint"), stage.join("checkpoint.old")).unwrap();
    std::fs::create_dir_all(stage.join("checkpoint.tmp/agent")).unwrap();
    let before = std::fs::read_to_string(stage.join("episodes.csv")).unwrap();
    let o = resume(&part);
    let (_, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("checkpoint.old"), "{err}");
    let after = std::fs::read_to_string(stage.join("episodes.csv")).unwrap();
    assert!(after.starts_with(&before));
    assert_same_tables(&part, &full);
}

/// `cp -r from to`.
fn copy_dir(from: &Path, to: &Path) {
    let ok = Command::new("cp")
        .arg("-r")
        .arg(from)
        .arg(to)
        .status()
        .unwrap();
    assert!(ok.success());
}

#[test]
fn every_kill_point_of_the_rotation_leaves_a_checkpoint_that_resume_uses() {
    let tmp = tempfile::tempdir().unwrap();
    let full = tmp.path().join("full");
    full_run(&full);
    // The states a kill leaves, in the order `save` passes through them (the case after the
    // first rename is the test above): a partial new checkpoint beside the current one; a
    // complete new one beside it; the new one in place with the old one not yet removed.
    type Plant = fn(&Path);
    let states: [(&str, Plant); 3] = [
        ("while writing checkpoint.tmp", |stage| {
            copy_dir(&stage.join("checkpoint"), &stage.join("checkpoint.tmp"));
            std::fs::remove_file(stage.join("checkpoint.tmp/runner.json")).unwrap();
        }),
        ("before the first rename", |stage| {
            copy_dir(&stage.join("checkpoint"), &stage.join("checkpoint.tmp"));
        }),
        ("before checkpoint.old is removed", |stage| {
            copy_dir(&stage.join("checkpoint"), &stage.join("checkpoint.old"));
        }),
    ];
    for (i, (when, plant)) in states.into_iter().enumerate() {
        let part = tmp.path().join(format!("part{i}"));
        let stage = interrupted_run(&part, &tmp.path().join(format!("cache{i}")));
        plant(&stage);
        let before = std::fs::read_to_string(stage.join("episodes.csv")).unwrap();
        let o = resume(&part);
        assert!(o.status.success(), "killed {when}: {:?}", text(&o));
        let after = std::fs::read_to_string(stage.join("episodes.csv")).unwrap();
        assert!(after.starts_with(&before), "killed {when}: rows rewritten");
        assert_same_tables(&part, &full);
        assert!(
            !stage.join("checkpoint.tmp").exists() && !stage.join("checkpoint.old").exists(),
            "killed {when}: the next checkpoint leaves no leftovers"
        );
    }
}

#[test]
fn a_damaged_or_edited_checkpoint_is_refused_and_nothing_is_lost() {
    let tmp = tempfile::tempdir().unwrap();
    let part = tmp.path().join("part");
    let stage = interrupted_run(&part, &tmp.path().join("cache"));
    let rows = std::fs::read_to_string(stage.join("episodes.csv")).unwrap();
    let ckpt = stage.join("checkpoint");

    // Four flipped bytes in the agent's networks.
    let nets = std::fs::read_dir(ckpt.join("agent"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "safetensors"))
        .expect("the DQN agent saves safetensors");
    let original = std::fs::read(&nets).unwrap();
    let mut flipped = original.clone();
    let mid = flipped.len() / 2;
    for b in &mut flipped[mid..mid + 4] {
        *b ^= 0xff;
    }
    std::fs::write(&nets, &flipped).unwrap();
    let o = resume(&part);
    assert_user_error(&o, &["does not match the checksum", nets.to_str().unwrap()]);
    std::fs::write(&nets, &original).unwrap();

    // An edited counter in runner.json.
    let runner = ckpt.join("runner.json");
    let sealed = std::fs::read_to_string(&runner).unwrap();
    let edited = sealed.replacen("\"episodes\": ", "\"episodes\": 1", 1);
    assert_ne!(edited, sealed, "the counter is in runner.json:\n{sealed}");
    std::fs::write(&runner, &edited).unwrap();
    let o = resume(&part);
    assert_user_error(
        &o,
        &["does not match its checksum", runner.to_str().unwrap()],
    );

    // runner.json gone, the agent's state still there.
    std::fs::remove_file(&runner).unwrap();
    let o = resume(&part);
    assert_user_error(&o, &["has no runner.json", "to restart the stage"]);
    assert_eq!(
        std::fs::read_to_string(stage.join("episodes.csv")).unwrap(),
        rows,
        "no refused resume touched the rows"
    );
}

#[test]
fn a_kill_after_the_final_checkpoint_does_not_repeat_the_final_evaluation() {
    let tmp = tempfile::tempdir().unwrap();
    let full = tmp.path().join("full");
    full_run(&full);
    let eval = std::fs::read_to_string(full.join("train/eval.csv")).unwrap();
    assert_eq!(
        eval.lines().count(),
        7,
        "evaluations at 10, 20, …, 50 and 55:\n{eval}"
    );
    // The final checkpoint is written, status.json is not.
    std::fs::remove_file(full.join("train/status.json")).unwrap();
    let o = resume(&full);
    assert!(o.status.success(), "{:?}", text(&o));
    assert_eq!(
        std::fs::read_to_string(full.join("train/eval.csv")).unwrap(),
        eval,
        "eval.csv unchanged by the resume"
    );
    assert!(full.join("train/status.json").exists());
}

#[test]
fn planted_symlinks_are_not_followed() {
    let tmp = tempfile::tempdir().unwrap();
    let part = tmp.path().join("part");
    let stage = interrupted_run(&part, &tmp.path().join("cache"));
    let victim = tmp.path().join("victim.txt");
    std::fs::write(&victim, "precious").unwrap();
    std::os::unix::fs::symlink(&victim, stage.join("status.tmp")).unwrap();
    let o = resume(&part);
    assert!(o.status.success(), "{:?}", text(&o));
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
    assert!(!std::fs::symlink_metadata(stage.join("status.json"))
        .unwrap()
        .file_type()
        .is_symlink());

    // A table that is a symlink is refused, its target left alone.
    let table = stage.join("episodes.csv");
    let copy = tmp.path().join("episodes-copy.csv");
    std::fs::rename(&table, &copy).unwrap();
    let kept = std::fs::read_to_string(&copy).unwrap();
    std::os::unix::fs::symlink(&copy, &table).unwrap();
    std::fs::remove_file(stage.join("status.json")).unwrap();
    let o = resume(&part);
    assert_user_error(&o, &["is a symlink", table.to_str().unwrap()]);
    assert_eq!(std::fs::read_to_string(&copy).unwrap(), kept);

    // A stage folder that is a symlink is refused.
    let part = tmp.path().join("part2");
    let stage = interrupted_run(&part, &tmp.path().join("cache2"));
    let elsewhere = tmp.path().join("elsewhere");
    std::fs::rename(&stage, &elsewhere).unwrap();
    std::os::unix::fs::symlink(&elsewhere, &stage).unwrap();
    let o = resume(&part);
    assert_user_error(&o, &["is a symlink", stage.to_str().unwrap()]);
}
