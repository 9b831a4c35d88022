//! A DQN run killed with SIGKILL at an arbitrary moment and resumed from its last checkpoint
//! continues bit-identically to a run that was never interrupted: same later losses (in the
//! `loss` column), returns and evaluations, and no lost or duplicated rows.

mod common;

use common::*;

#[test]
fn dqn_killed_and_resumed_matches_an_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full");
    let args = small_cartpole_dqn(&full, 40, 3);
    let o = rlrt(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{:?}", text(&o));

    let part = dir.path().join("part");
    let mut child = spawn_rlrt(&small_cartpole_dqn(&part, 40, 3), &dir.path().join("cache"));
    // Kill it once it has checkpointed at least twice, mid-way between checkpoints.
    let csv = part.join("train/episodes.csv");
    wait_for_rows(&csv, 7);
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
    // The TensorBoard events start anew from the cut tables: one file, the resumed one.
    let events: Vec<String> = std::fs::read_dir(part.join("train"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("tfevents"))
        .collect();
    assert_eq!(events, ["events.out.tfevents.000001.rlrt"]);
    let rows = csv_without_time(&csv);
    assert_eq!(rows.len(), 40);
    assert!(
        rows.iter().any(|r| !r[5].is_empty()),
        "the loss column is filled once learning starts"
    );
}
