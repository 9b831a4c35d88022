//! `scenarios/lpsa-smoke.ron` end to end through the real `rlrt` binary and plugin libraries:
//! collect → fit the VAE → train the abstract agent on latents → train the shaped ground agent.

mod common;

use common::*;

/// The numeric cells of column `name` of a CSV file.
fn column(path: &std::path::Path, name: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let i = header
        .iter()
        .position(|h| *h == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    lines
        .map(|l| l.split(',').nth(i).unwrap().parse().unwrap_or(f64::NAN))
        .collect()
}

/// Runs `scenarios/lpsa-smoke.ron` into `out` with the artifact cache at `cache`; asserts that it
/// succeeded and returns its stdout and stderr.
fn run_smoke(cache: &std::path::Path, out: &std::path::Path) -> (String, String) {
    let args = [
        "run",
        "scenarios/lpsa-smoke.ron",
        "--out",
        out.to_str().unwrap(),
    ];
    let o = rlrt_with_cache(&root(), cache, &args);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    (stdout, stderr)
}

#[test]
fn lpsa_smoke_scenario_runs_every_stage() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let (_, stderr) = run_smoke(&dir.path().join("cache"), &out);
    for f in [
        "frames/frames.rlds",
        "vae/vae.safetensors",
        "vae/reconstructions.png",
        "vae/loss.png",
        "abstract/checkpoint/agent",
        "ground/checkpoint/agent",
    ] {
        assert!(out.join(f).exists(), "{f} missing\n{stderr}");
    }
    assert_eq!(
        column(&out.join("vae/loss.csv"), "batch"),
        [1.0, 2.0, 3.0, 4.0, 5.0]
    );
    assert_eq!(
        column(&out.join("abstract/episodes.csv"), "return").len(),
        3
    );

    // The ground agent learned from r + F, and the shaper's own log agrees with the runner's.
    let ground = out.join("ground/episodes.csv");
    let (ret, shaped) = (column(&ground, "return"), column(&ground, "shaped_return"));
    let shaping = column(&out.join("ground/shaping.csv"), "shaping");
    assert_eq!((ret.len(), shaping.len()), (3, 3));
    assert_eq!(column(&out.join("ground/shaping.csv"), "return"), ret);
    for i in 0..3 {
        assert!(shaping[i] != 0.0, "episode {i} got no shaping");
        assert!(
            (shaped[i] - ret[i] - shaping[i]).abs() < 1e-6,
            "episode {i}: shaped return {} − return {} ≠ Σ F {}",
            shaped[i],
            ret[i],
            shaping[i]
        );
    }
    assert!(stderr.contains("LPSA shaper ready"), "{stderr}");
}

#[test]
fn a_second_lpsa_run_reuses_the_vae_and_the_abstract_agent() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let run = |name: &str| {
        let out = dir.path().join(name);
        let (stdout, _) = run_smoke(&cache, &out);
        (stdout, out)
    };
    let (first, _) = run("first");
    assert!(!first.contains("reused from the cache"), "{first}");
    let (second, out) = run("second");
    for stage in ["frames", "vae", "abstract"] {
        assert!(
            second
                .lines()
                .any(|l| l.starts_with(&format!("stage `{stage}`"))
                    && l.contains("reused from the cache")),
            "stage {stage} was not reused:\n{second}"
        );
    }
    // The reused artifacts are usable: the restored VAE checkpoint is in the new run directory.
    assert!(out.join("vae/vae.safetensors").exists());
}

#[test]
fn report_keeps_an_lpsa_and_a_dqn_ground_stage_apart_and_counts_a_cached_stage_once() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let lpsa = dir.path().join("lpsa");
    run_smoke(&cache, &lpsa);
    // The same pipeline with an unshaped `ground` stage, under another scenario name: its
    // frames, VAE and abstract agent come from the cache.
    let smoke = std::fs::read_to_string(root().join("scenarios/lpsa-smoke.ron")).unwrap();
    let shaper =
        "            shaper: Lpsa(abstraction: \"vae\", values: \"abstract\", omega: 2.5e-3),\n";
    assert!(smoke.contains(shaper));
    let scenario = dir.path().join("dqn-smoke.ron");
    std::fs::write(&scenario, smoke.replace(shaper, "")).unwrap();
    let dqn = dir.path().join("dqn");
    let o = rlrt_with_cache(
        &root(),
        &cache,
        &[
            "run",
            scenario.to_str().unwrap(),
            "--out",
            dqn.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{:?}", text(&o));

    let report = dir.path().join("report");
    let o = rlrt(&[
        "report",
        lpsa.to_str().unwrap(),
        dqn.to_str().unwrap(),
        "--out",
        report.to_str().unwrap(),
        "--no-strip",
    ]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(report.join("summary.json")).unwrap()).unwrap();
    let mut agents: Vec<(String, u64)> = summary["agents"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| {
            (
                a["name"].as_str().unwrap().to_string(),
                a["repetitions"].as_u64().unwrap(),
            )
        })
        .collect();
    agents.sort();
    // Two ground curves, never one; the abstract stage the dqn run took from the cache once.
    assert_eq!(
        agents,
        [
            ("dqn-smoke/ground".to_string(), 1),
            ("lpsa-smoke/abstract".to_string(), 1),
            ("lpsa-smoke/ground".to_string(), 1),
        ],
        "{stdout}\n{stderr}"
    );
    assert!(
        stderr.contains("counted once") || stderr.contains("once"),
        "{stderr}"
    );
}
