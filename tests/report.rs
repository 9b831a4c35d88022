//! `rlrt report` through the real binary: a comparison of two agents × 3 repetitions on CartPole
//! (`scenarios/compare-cartpole.ron`), its figures and tables checked against the metrics files.

mod common;

use common::{assert_user_error, rlrt, text};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// One repetition's `episodes.csv` and `eval.csv`, parsed by the test itself.
struct Metrics {
    returns: Vec<f64>,
    env_steps: f64,
    wall_time_s: f64,
    env_time_s: f64,
    agent_time_s: f64,
    last_eval: Option<f64>,
}

fn columns(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

fn column(path: &Path, name: &str) -> Vec<f64> {
    let (header, rows) = columns(path);
    let i = header.iter().position(|h| h == name).unwrap();
    rows.iter().map(|r| r[i].parse().unwrap()).collect()
}

fn metrics(stage_dir: &Path) -> Metrics {
    let ep = stage_dir.join("episodes.csv");
    let eval = stage_dir.join("eval.csv");
    Metrics {
        returns: column(&ep, "return"),
        env_steps: *column(&ep, "env_steps").last().unwrap(),
        wall_time_s: *column(&ep, "wall_time_s").last().unwrap(),
        env_time_s: column(&ep, "env_time_s").iter().sum(),
        agent_time_s: column(&ep, "agent_time_s").iter().sum(),
        last_eval: eval
            .exists()
            .then(|| column(&eval, "mean_return").last().copied())
            .flatten(),
    }
}

fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn nums(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(num).collect()
}

/// Checks an estimate in summary.json against the per-repetition values recomputed here.
fn check_estimate(agent: &str, what: &str, got: &Value, want: &[f64]) {
    let per = nums(&got["per_repetition"]);
    assert_eq!(per.len(), want.len(), "{agent} {what}");
    for (g, w) in per.iter().zip(want) {
        assert!(close(*g, *w), "{agent} {what}: {per:?} vs {want:?}");
    }
    let (m, lo, hi) = (num(&got["mean"]), num(&got["lo"]), num(&got["hi"]));
    assert!(
        close(m, mean(want)),
        "{agent} {what} mean {m} vs {}",
        mean(want)
    );
    let (min, max) = want
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    // A bootstrap interval of the mean lies within the range of the values and holds the mean.
    assert!(
        min - 1e-9 <= lo && lo <= m + 1e-9 && m <= hi + 1e-9 && hi <= max + 1e-9,
        "{agent} {what}: [{lo}, {hi}] around {m}, values {want:?}"
    );
}

/// Decodes a PNG fully (checking it is valid) and returns (width, height, RGB pixels).
fn decode_png(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(file)
        .read_info()
        .unwrap_or_else(|e| panic!("{} is not a valid PNG: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader
        .next_frame(&mut buf)
        .unwrap_or_else(|e| panic!("{} is not a valid PNG: {e}", path.display()));
    assert_eq!(
        (info.color_type, info.bit_depth),
        (png::ColorType::Rgb, png::BitDepth::Eight),
        "{}",
        path.display()
    );
    let pixels = buf[..info.buffer_size()]
        .chunks_exact(3)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    (info.width, info.height, pixels)
}

/// Checks a figure: a valid PNG of the report's size, with each agent's colour drawn and text
/// (the glyphs of the title) on it.
fn check_figure(path: &Path, agents: usize) {
    assert!(path.is_file(), "{} missing", path.display());
    let (w, h, pixels) = decode_png(path);
    assert_eq!(
        (w, h),
        (rlrt_report::plot::WIDTH, rlrt_report::plot::HEIGHT),
        "{}",
        path.display()
    );
    for (i, c) in rlrt_report::plot::PALETTE[..agents].iter().enumerate() {
        let want = [c.0, c.1, c.2];
        let n = pixels.iter().filter(|p| **p == want).count();
        // Legend swatch and curve: lines are drawn without anti-aliasing, in the exact colour.
        assert!(
            n > 50,
            "{}: agent {i}'s colour {want:?} drawn on only {n} pixels",
            path.display()
        );
    }
    // The title sits alone in the top rows: dark pixels there are drawn glyphs.
    let title = pixels[..(w * 45) as usize]
        .iter()
        .filter(|p| p.iter().all(|&c| c < 60))
        .count();
    assert!(
        title > 1000,
        "{}: only {title} dark pixels in the title rows: is text drawn?",
        path.display()
    );
}

fn run_scenario(out: &Path, extra: &[&str]) {
    let mut args = vec![
        "run",
        "scenarios/compare-cartpole.ron",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = rlrt(&args);
    let (stdout, stderr) = text(&o);
    assert!(
        o.status.success(),
        "rlrt run failed\nstdout:\n{stdout}\nstderr:\n{stderr}"
    );
}

fn report(args: &[&str]) {
    let mut all = vec!["report"];
    all.extend_from_slice(args);
    let o = rlrt(&all);
    let (stdout, stderr) = text(&o);
    assert!(
        o.status.success(),
        "rlrt report failed\nstdout:\n{stdout}\nstderr:\n{stderr}"
    );
    assert!(stdout.contains("report: "), "{stdout}");
}

fn read_json(path: &Path) -> Value {
    serde_json::from_slice(
        &std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    )
    .unwrap()
}

/// The stage directories of `agent` in the report's input order.
fn sources(agent: &Value) -> Vec<PathBuf> {
    agent["sources"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| PathBuf::from(s.as_str().unwrap()))
        .collect()
}

/// Checks every agent's numbers in summary.json against `expected` (agent → its repetitions'
/// stage directories), recomputed from the CSV files.
fn check_summary(summary: &Value, expected: &[(&str, Vec<PathBuf>)]) {
    let agents = summary["agents"].as_array().unwrap();
    let names: Vec<&str> = agents.iter().map(|a| a["name"].as_str().unwrap()).collect();
    let want_names: Vec<&str> = expected.iter().map(|(n, _)| *n).collect();
    assert_eq!(names, want_names, "agents in the scenario's order");
    for (agent, (name, dirs)) in agents.iter().zip(expected) {
        assert_eq!(sources(agent), *dirs, "{name}: sources");
        let reps: Vec<Metrics> = dirs.iter().map(|d| metrics(d)).collect();
        assert_eq!(
            agent["repetitions"].as_u64().unwrap() as usize,
            reps.len(),
            "{name}"
        );
        let episodes: Vec<f64> = reps.iter().map(|r| r.returns.len() as f64).collect();
        assert_eq!(nums(&agent["episodes_per_repetition"]), episodes, "{name}");

        let auc: Vec<f64> = reps.iter().map(|r| mean(&r.returns)).collect();
        check_estimate(name, "auc", &agent["auc"], &auc);
        let finals: Vec<f64> = reps
            .iter()
            .map(|r| {
                let k = (r.returns.len() as f64 / 10.0).ceil().max(1.0) as usize;
                mean(&r.returns[r.returns.len() - k..])
            })
            .collect();
        check_estimate(name, "final_return", &agent["final_return"], &finals);
        let evals: Vec<f64> = reps.iter().map(|r| r.last_eval.unwrap()).collect();
        check_estimate(
            name,
            "final_eval_return",
            &agent["final_eval_return"],
            &evals,
        );

        let t = &agent["throughput"];
        let steps: f64 = reps.iter().map(|r| r.env_steps).sum();
        let wall: f64 = reps.iter().map(|r| r.wall_time_s).sum();
        assert!(close(num(&t["env_steps"]), steps), "{name}: {t}");
        assert!(close(num(&t["wall_time_s"]), wall), "{name}: {t}");
        assert!(close(num(&t["steps_per_s"]), steps / wall), "{name}: {t}");
        let component = |c: &str| {
            t["components"]
                .as_array()
                .unwrap()
                .iter()
                .find(|x| x["component"] == c)
                .unwrap_or_else(|| panic!("{name}: no `{c}` component in {t}"))
                .clone()
        };
        let env_time: f64 = reps.iter().map(|r| r.env_time_s).sum();
        let agent_time: f64 = reps.iter().map(|r| r.agent_time_s).sum();
        assert!(
            close(num(&component("env")["time_s"]), env_time),
            "{name}: {t}"
        );
        assert!(
            close(num(&component("env")["share"]), env_time / wall),
            "{name}: {t}"
        );
        assert!(
            close(num(&component("agent")["time_s"]), agent_time),
            "{name}: {t}"
        );
        let shares: f64 = ["env", "shaper", "agent", "other"]
            .iter()
            .map(|c| num(&component(c)["share"]))
            .sum();
        assert!(
            (shares - 1.0).abs() < 1e-6,
            "{name}: shares sum to {shares}"
        );
    }
}

#[test]
fn comparison_report_matches_the_metrics_files() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("compare");
    run_scenario(&run, &[]);
    report(&[run.to_str().unwrap()]);

    let out = run.join("report");
    for fig in [
        rlrt_report::FIG_EPISODES,
        rlrt_report::FIG_WALL_TIME,
        rlrt_report::FIG_EVAL,
    ] {
        check_figure(&out.join(fig), 2);
    }
    let summary = read_json(&out.join("summary.json"));
    let dirs = |stage: &str| -> Vec<PathBuf> {
        (0..3)
            .map(|k| run.join(format!("rep-{k}")).join(stage))
            .collect()
    };
    check_summary(
        &summary,
        &[("random", dirs("random")), ("dqn", dirs("dqn"))],
    );
    assert_eq!(summary["smooth"], 10);
    assert_eq!(summary["inputs"][0], run.to_str().unwrap());

    // The Markdown tables show the same numbers.
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    for agent in summary["agents"].as_array().unwrap() {
        let name = agent["name"].as_str().unwrap();
        let row = md
            .lines()
            .find(|l| l.starts_with(&format!("| {name} | 3 |")))
            .unwrap_or_else(|| panic!("no returns row for {name}:\n{md}"));
        for e in ["final_return", "auc", "final_eval_return"] {
            let e = &agent[e];
            let cell = format!(
                "{:.2} [{:.2}, {:.2}]",
                num(&e["mean"]),
                num(&e["lo"]),
                num(&e["hi"])
            );
            assert!(row.contains(&cell), "`{cell}` not in {row}");
        }
        let sps = format!("{:.1}", num(&agent["throughput"]["steps_per_s"]));
        assert!(
            md.lines()
                .any(|l| l.starts_with(&format!("| {name} |")) && l.contains(&sps)),
            "steps/s {sps} of {name} not in:\n{md}"
        );
    }
    for f in ["return_vs_episodes.png", "bootstrap", run.to_str().unwrap()] {
        assert!(md.contains(f), "summary.md lacks `{f}`:\n{md}");
    }

    // Deterministic: the same inputs and seed give the same summary.json, byte for byte.
    let again = tmp.path().join("again");
    report(&[run.to_str().unwrap(), "--out", again.to_str().unwrap()]);
    assert_eq!(
        std::fs::read(out.join("summary.json")).unwrap(),
        std::fs::read(again.join("summary.json")).unwrap()
    );

    // Another run directory (one repetition, so stages sit directly in it, and a shorter DQN
    // budget) pools with the first by stage name; --smooth and --out are honoured.
    let single = tmp.path().join("single");
    run_scenario(
        &single,
        &[
            "--reps",
            "1",
            "--seed",
            "10",
            "--set",
            "stages.dqn.budget=Episodes(20)",
        ],
    );
    let pooled = tmp.path().join("pooled");
    report(&[
        run.to_str().unwrap(),
        single.to_str().unwrap(),
        "--out",
        pooled.to_str().unwrap(),
        "--smooth",
        "3",
    ]);
    let summary = read_json(&pooled.join("summary.json"));
    let with_single = |stage: &str| {
        let mut d = dirs(stage);
        d.push(single.join(stage));
        d
    };
    check_summary(
        &summary,
        &[
            ("random", with_single("random")),
            ("dqn", with_single("dqn")),
        ],
    );
    assert_eq!(summary["smooth"], 3);
    let warnings = summary["warnings"].to_string();
    assert!(
        warnings.contains("dqn") && warnings.contains("stops at 20"),
        "the shorter repetition is reported: {warnings}"
    );
    for fig in [rlrt_report::FIG_EPISODES, rlrt_report::FIG_WALL_TIME] {
        check_figure(&pooled.join(fig), 2);
    }
}

#[test]
fn report_errors_name_the_path_and_what_is_expected() {
    let tmp = tempfile::tempdir().unwrap();
    let missing = tmp.path().join("nope");
    let o = rlrt(&["report", missing.to_str().unwrap()]);
    assert_user_error(
        &o,
        &[
            missing.to_str().unwrap(),
            "is not a run directory",
            "rlrt run",
        ],
    );

    // A directory without run.ron.
    let o = rlrt(&["report", tmp.path().to_str().unwrap()]);
    assert_user_error(&o, &[tmp.path().to_str().unwrap(), "no run.ron"]);

    // A run directory with no Train stage output.
    let empty = tmp.path().join("empty");
    std::fs::create_dir_all(empty.join("train")).unwrap();
    std::fs::write(empty.join("run.ron"), "Scenario()").unwrap();
    let o = rlrt(&["report", empty.to_str().unwrap()]);
    assert_user_error(&o, &[empty.to_str().unwrap(), "episodes.csv", "<stage>"]);

    // An episodes.csv with only its header: nothing to report.
    let header = "episode,env_steps,wall_time_s,return,length,shaped_return,loss,epsilon,mean_q,steps_per_s,env_time_s,shaper_time_s,agent_time_s\n";
    std::fs::write(empty.join("train/episodes.csv"), header).unwrap();
    let o = rlrt(&["report", empty.to_str().unwrap()]);
    assert_user_error(&o, &["no episodes to report", empty.to_str().unwrap()]);

    // A damaged row: the file, line and column are named.
    std::fs::write(
        empty.join("train/episodes.csv"),
        format!(
            "{header}1,10,0.1,10,10,,,,,100,0.01,0,0.01\n2,20,0.2,oops,10,,,,,100,0.01,0,0.01\n"
        ),
    )
    .unwrap();
    let o = rlrt(&["report", empty.to_str().unwrap()]);
    assert_user_error(&o, &["episodes.csv line 3", "`oops`", "`return`"]);

    // Flags are checked.
    let o = rlrt(&["report", empty.to_str().unwrap(), "--smooth", "0"]);
    let (_, err) = text(&o);
    assert!(!o.status.success() && err.contains("--smooth"), "{err}");
    assert!(
        !empty.join("report").join("summary.json").exists(),
        "no partial report"
    );
}
