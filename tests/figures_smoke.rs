//! `scenarios/figure4-quick.ron` end to end through the real binary: every agent of Figure 4 as
//! its own stage over two repetitions, World Models capped at the wall time `lpsa` took and
//! acting without early termination, `frames` counting action repeats, and `rlrt report`
//! drawing one curve per agent and the shaped agent's strip.

mod common;

use common::*;
use serde_json::Value;
use std::path::Path;

fn json(path: &Path) -> Value {
    serde_json::from_slice(
        &std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    )
    .unwrap()
}

/// Column `name` of a CSV file, as numbers.
fn column(path: &Path, name: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let i = header.iter().position(|h| *h == name).unwrap();
    lines
        .map(|l| l.split(',').nth(i).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn figure4_quick_runs_every_agent_and_reports_one_curve_each() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = rlrt_with_cache(
        &root(),
        &dir.path().join("cache"),
        &[
            "run",
            "scenarios/figure4-quick.ron",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    assert!(
        stderr.contains("time estimate: 2 repetition(s)"),
        "{stderr}"
    );
    let agents = ["abstract", "lpsa", "dqn", "worldmodels"];
    for rep in ["rep-0", "rep-1"] {
        let rep = out.join(rep);
        for stage in [
            "frames",
            "vae",
            "abstract",
            "lpsa",
            "dqn",
            "wm-frames",
            "wm-vae",
            "wm-rnn",
            "worldmodels",
        ] {
            let status = json(&rep.join(stage).join("status.json"));
            assert_eq!(status["completed"], true, "{stage}: {status}");
        }
        // World Models stops at the first episode end after the wall time `lpsa` took.
        let cap = json(&rep.join("lpsa/status.json"))["wall_time_s"]
            .as_f64()
            .unwrap();
        let wm = json(&rep.join("worldmodels/status.json"));
        assert_eq!(
            wm["stopped"],
            format!("budget reached: {cap} s of wall time")
        );
        assert!(wm["wall_time_s"].as_f64().unwrap() >= cap);
        // Action repeat 3: three frames per decision, fewer only where an episode ended inside a
        // repeat; World Models has no action repeat.
        let lpsa = rep.join("lpsa/episodes.csv");
        for (frames, length) in column(&lpsa, "frames").iter().zip(column(&lpsa, "length")) {
            assert!(
                *frames <= 3.0 * length && *frames > 3.0 * (length - 1.0),
                "{frames} frames, {length} decisions"
            );
        }
        let wm = rep.join("worldmodels/episodes.csv");
        assert_eq!(column(&wm, "frames"), column(&wm, "length"));
        // Without early termination World Models' episodes run to the 300-frame limit unless
        // the car leaves the playfield; the Paper variant ends most random episodes earlier.
        assert!(column(&wm, "length").contains(&300.0));
    }

    let report = dir.path().join("report");
    let o = rlrt(&[
        "report",
        out.to_str().unwrap(),
        "--out",
        report.to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    let summary = json(&report.join("summary.json"));
    let mut names: Vec<String> = summary["agents"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["name"].as_str().unwrap().to_string())
        .collect();
    names.sort();
    let mut want: Vec<String> = agents
        .iter()
        .map(|a| format!("figure4-quick/{a}"))
        .collect();
    want.sort();
    assert_eq!(names, want);
    for a in summary["agents"].as_array().unwrap() {
        assert_eq!(a["repetitions"], 2, "{a}");
    }
    // The shaped agent's diagnostics: Σ F / |return| over training and a strip of one greedy
    // episode, replayed from the run's checkpoints.
    for f in [
        "shaping_ratio_figure4-quick_lpsa.png",
        "shaping_strip_figure4-quick_lpsa.png",
    ] {
        assert!(report.join(f).exists(), "{f} missing\n{stdout}\n{stderr}");
    }
    assert!(!report.join("shaping_strip_figure4-quick_dqn.png").exists());
}
