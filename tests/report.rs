//! `rlrt report` through the real binary: a comparison of two agents × 3 repetitions on CartPole
//! (`scenarios/compare-cartpole.ron`), its figures and tables checked against the metrics files;
//! and hand-made run directories (`tests/fixtures/report-*`): labels that keep an LPSA and a DQN
//! `ground` stage apart, pooling refused for different configurations, stages counted once,
//! non-finite values left out, and the statistics recomputed here from first principles.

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
    /// The sum of the `frames` column, when episodes.csv has one.
    frames: Option<f64>,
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
    optional_column(path, name).unwrap_or_else(|| panic!("{}: no `{name}`", path.display()))
}

fn optional_column(path: &Path, name: &str) -> Option<Vec<f64>> {
    let (header, rows) = columns(path);
    let i = header.iter().position(|h| h == name)?;
    Some(rows.iter().map(|r| r[i].parse().unwrap()).collect())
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
        frames: optional_column(&ep, "frames").map(|f| f.iter().sum()),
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

/// The exact two-sided sign-flip p-value of paired differences, by enumerating all 2ⁿ sign
/// vectors: the share whose |Σ ±dᵢ| is at least the observed |Σ dᵢ|.
fn sign_flip_p(d: &[f64]) -> f64 {
    let observed = d.iter().sum::<f64>().abs();
    let n = d.len();
    let hits = (0..1u32 << n)
        .filter(|mask| {
            let s: f64 = (0..n)
                .map(|i| if mask >> i & 1 == 1 { -d[i] } else { d[i] })
                .sum();
            s.abs() >= observed - 1e-9 * (1.0 + observed)
        })
        .count();
    hits as f64 / (1u32 << n) as f64
}

/// The exact two-sided label-permutation p-value of |mean(x) − mean(y)|, by enumerating every
/// way to choose which len(x) of the pooled values are "x".
fn label_permutation_p(x: &[f64], y: &[f64]) -> (f64, u64) {
    let pooled: Vec<f64> = x.iter().chain(y).copied().collect();
    let stat = |xs: &[f64], ys: &[f64]| (mean(xs) - mean(ys)).abs();
    let observed = stat(x, y);
    let n = pooled.len();
    let (mut hits, mut total) = (0u64, 0u64);
    for mask in 0..1u32 << n {
        if mask.count_ones() as usize != x.len() {
            continue;
        }
        let (mut xs, mut ys) = (Vec::new(), Vec::new());
        for (i, v) in pooled.iter().enumerate() {
            if mask >> i & 1 == 1 {
                xs.push(*v)
            } else {
                ys.push(*v)
            }
        }
        total += 1;
        if stat(&xs, &ys) >= observed - 1e-9 * (1.0 + observed) {
            hits += 1;
        }
    }
    (hits as f64 / total as f64, total)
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

/// Checks a figure: a valid PNG of the report's size, with the colours of the first `agents`
/// agents drawn and text (the glyphs of the title) on it.
fn check_figure(path: &Path, agents: usize) {
    check_figure_colours(path, &(0..agents).collect::<Vec<_>>());
}

/// Checks a figure like [`check_figure`], with the colours of the agents at `indices` (their
/// places in the report's agents: one colour per agent on every figure).
fn check_figure_colours(path: &Path, indices: &[usize]) {
    assert!(path.is_file(), "{} missing", path.display());
    let (w, h, pixels) = decode_png(path);
    assert_eq!(
        (w, h),
        (rlrt_report::plot::WIDTH, rlrt_report::plot::HEIGHT),
        "{}",
        path.display()
    );
    for &i in indices {
        let c = rlrt_report::plot::agent_color(i);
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

/// Pixels of a figure drawn in the colour of the agent at `index`.
fn colour_pixels(path: &Path, index: usize) -> usize {
    let c = rlrt_report::plot::agent_color(index);
    let (_, _, pixels) = decode_png(path);
    pixels.iter().filter(|p| **p == [c.0, c.1, c.2]).count()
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
/// stage directories), recomputed from the CSV files (no stage has an ActionRepeat).
fn check_summary(summary: &Value, expected: &[(&str, Vec<PathBuf>)]) {
    assert_eq!(summary["window"]["kind"], "after_warmup");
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
        check_returns(name, agent, &reps, dirs);
        check_throughput(name, &agent["throughput"], &reps);
    }
}

/// Checks an agent's AUC, final, early (window) and final evaluation returns against its
/// repetitions' metrics `reps` (read from `dirs`).
fn check_returns(name: &str, agent: &Value, reps: &[Metrics], dirs: &[PathBuf]) {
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
    // The window: the episodes starting in the 4 000 decisions after the stage's warm-up
    // (warmup_steps in run.ron; none for Random), each start being env_steps − length.
    let w = &agent["window"];
    let warmup = w["warmup_decisions"].as_u64().unwrap() as f64;
    assert_eq!(num(&w["from_decision"]), warmup, "{name}");
    assert_eq!(num(&w["to_decision"]), warmup + 4000.0, "{name}");
    let earlies: Vec<f64> = dirs
        .iter()
        .map(|d| window_mean(&d.join("episodes.csv"), warmup, warmup + 4000.0))
        .collect();
    check_estimate(name, "early_return", &agent["early_return"], &earlies);
    let evals: Vec<f64> = reps.iter().map(|r| r.last_eval.unwrap()).collect();
    check_estimate(
        name,
        "final_eval_return",
        &agent["final_eval_return"],
        &evals,
    );
}

/// The mean return of the episodes of `episodes_csv` that start in decisions `[from, to)`,
/// each start being env_steps − length.
fn window_mean(episodes_csv: &Path, from: f64, to: f64) -> f64 {
    let (steps, lengths, rets) = (
        column(episodes_csv, "env_steps"),
        column(episodes_csv, "length"),
        column(episodes_csv, "return"),
    );
    let inside: Vec<f64> = (0..rets.len())
        .filter(|&i| {
            let start = steps[i] - lengths[i];
            start >= from && start < to
        })
        .map(|i| rets[i])
        .collect();
    mean(&inside)
}

/// Checks an agent's throughput `t` (steps, frames and the time split by component) against
/// its repetitions' metrics `reps`.
fn check_throughput(name: &str, t: &Value, reps: &[Metrics]) {
    let steps: f64 = reps.iter().map(|r| r.env_steps).sum();
    let wall: f64 = reps.iter().map(|r| r.wall_time_s).sum();
    assert!(close(num(&t["env_steps"]), steps), "{name}: {t}");
    assert!(close(num(&t["wall_time_s"]), wall), "{name}: {t}");
    assert!(close(num(&t["steps_per_s"]), steps / wall), "{name}: {t}");
    assert!(
        close(num(&t["decisions_per_s"]), steps / wall),
        "{name}: {t}"
    );
    // CartPole has no ActionRepeat: a frame per decision, from the `frames` column where
    // episodes.csv has one.
    let frames: f64 = reps.iter().map(|r| r.frames.unwrap_or(r.env_steps)).sum();
    assert!(close(num(&t["frames"]), frames), "{name}: {t}");
    assert!(close(num(&t["frames_per_s"]), frames / wall), "{name}: {t}");
    let source = t["frames_source"].as_str().unwrap();
    if reps.iter().all(|r| r.frames.is_some()) {
        assert_eq!(source, "frames column", "{name}");
    } else if reps.iter().all(|r| r.frames.is_none()) {
        assert_eq!(
            source, "decisions × 1 (no ActionRepeat in run.ron)",
            "{name}"
        );
    }
    check_components(name, t, reps, wall);
}

/// Checks the time split of an agent's throughput `t` by component (env and agent time from
/// the metrics `reps`, shares of the wall time `wall` summing to one).
fn check_components(name: &str, t: &Value, reps: &[Metrics], wall: f64) {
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
    check_summary(
        &summary,
        &[
            ("compare-cartpole/random", rep_dirs(&run, "random")),
            ("compare-cartpole/dqn", rep_dirs(&run, "dqn")),
        ],
    );
    assert_eq!(summary["smooth"], 10);
    assert_eq!(summary["inputs"][0], run.to_str().unwrap());
    for agent in summary["agents"].as_array().unwrap() {
        assert_eq!(agent["scenario"], "compare-cartpole");
        assert_eq!(
            nums(&agent["seeds"]),
            vec![0.0, 1.0, 2.0],
            "rep-k ran seed k"
        );
    }
    check_paired_comparison(&summary);
    check_markdown(&out, &summary, &run);

    // Deterministic: the same inputs and seed give the same summary.json, byte for byte.
    let again = tmp.path().join("again");
    report(&[run.to_str().unwrap(), "--out", again.to_str().unwrap()]);
    assert_eq!(
        std::fs::read(out.join("summary.json")).unwrap(),
        std::fs::read(again.join("summary.json")).unwrap()
    );
    check_pooling_of_another_configuration(tmp.path(), &run);
}

/// The `stage` directories of the three repetitions of the compare-cartpole run in `run`.
fn rep_dirs(run: &Path, stage: &str) -> Vec<PathBuf> {
    (0..3)
        .map(|k| run.join(format!("rep-{k}")).join(stage))
        .collect()
}

/// Checks the comparison of compare-cartpole's two agents: both ran seeds 0, 1, 2, so it is
/// paired, its p-values exact over the 2³ sign vectors.
fn check_paired_comparison(summary: &Value) {
    let c = &summary["comparisons"][0];
    assert_eq!(
        (c["a"].as_str(), c["b"].as_str()),
        (
            Some("compare-cartpole/random"),
            Some("compare-cartpole/dqn")
        )
    );
    assert_eq!(
        (c["paired"].as_bool(), c["exact"].as_bool()),
        (Some(true), Some(true))
    );
    assert_eq!(c["permutations"], 8);
    for what in ["early_return", "auc", "final_return"] {
        let (a, b) = (
            nums(&summary["agents"][0][what]["per_repetition"]),
            nums(&summary["agents"][1][what]["per_repetition"]),
        );
        let d: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x - y).collect();
        let got = &c[what];
        assert_eq!(nums(&got["per_seed"]), d, "{what}");
        assert!(close(num(&got["difference"]), mean(&d)), "{what}: {got}");
        assert_eq!(num(&got["p_value"]), sign_flip_p(&d), "{what}: {got}");
    }
}

/// Checks that compare-cartpole's summary.md in `out` shows the numbers of `summary`, the
/// figures, the method and the input `run`.
fn check_markdown(out: &Path, summary: &Value, run: &Path) {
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
}

/// Checks a report of the compare-cartpole run `run` with another run directory under `tmp`
/// (one repetition, so stages sit directly in it, and a shorter DQN budget): its DQN ran
/// another configuration, so pooling it with the first is refused, naming the label, both
/// directories and the difference; with --pool-different it is pooled, with a warning.
fn check_pooling_of_another_configuration(tmp: &Path, run: &Path) {
    let single = tmp.join("single");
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
    let pooled = tmp.join("pooled");
    let o = rlrt(&[
        "report",
        run.to_str().unwrap(),
        single.to_str().unwrap(),
        "--out",
        pooled.to_str().unwrap(),
    ]);
    assert_user_error(
        &o,
        &[
            "agent `compare-cartpole/dqn`",
            run.to_str().unwrap(),
            single.to_str().unwrap(),
            "stages[1].budget: Episodes(40) vs Episodes(20)",
            "--pool-different",
        ],
    );
    // With --pool-different the repetitions pool by label, with a warning; --smooth and --out
    // are honoured.
    report(&[
        run.to_str().unwrap(),
        single.to_str().unwrap(),
        "--out",
        pooled.to_str().unwrap(),
        "--smooth",
        "3",
        "--pool-different",
    ]);
    let summary = read_json(&pooled.join("summary.json"));
    let with_single = |stage: &str| {
        let mut d = rep_dirs(run, stage);
        d.push(single.join(stage));
        d
    };
    check_summary(
        &summary,
        &[
            ("compare-cartpole/random", with_single("random")),
            ("compare-cartpole/dqn", with_single("dqn")),
        ],
    );
    assert_eq!(summary["smooth"], 3);
    assert_eq!(
        nums(&summary["agents"][1]["seeds"]),
        vec![0.0, 1.0, 2.0, 10.0]
    );
    let warnings = summary["warnings"].to_string();
    assert!(
        warnings.contains("dqn")
            && warnings.contains(
                "repetitions ran 20 to 40 episodes; the curves run to each repetition's end"
            ),
        "the shorter repetition is reported: {warnings}"
    );
    assert!(
        warnings.contains("--pool-different") && warnings.contains("stages[1].budget"),
        "the pooled difference is reported: {warnings}"
    );
    // Seeds 0, 1, 2, 10 for both: still paired.
    assert_eq!(summary["comparisons"][0]["paired"], true);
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

/// A hand-made run directory under `tests/fixtures/`.
fn fixture(path: &str) -> PathBuf {
    common::root().join("tests/fixtures").join(path)
}

/// Copies the tree `from` to `to`.
fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let dst = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &dst);
        } else {
            std::fs::copy(e.path(), dst).unwrap();
        }
    }
}

/// Runs `rlrt report ARGS`, expecting success; returns stdout and stderr.
fn report_ok(args: &[&str]) -> (String, String) {
    let mut all = vec!["report"];
    all.extend_from_slice(args);
    let o = rlrt(&all);
    let (stdout, stderr) = text(&o);
    assert!(
        o.status.success(),
        "rlrt report failed\nstdout:\n{stdout}\nstderr:\n{stderr}"
    );
    (stdout, stderr)
}

fn agent<'a>(summary: &'a Value, name: &str) -> &'a Value {
    summary["agents"]
        .as_array()
        .unwrap()
        .iter()
        .find(|a| a["name"] == name)
        .unwrap_or_else(|| panic!("no agent `{name}` in {}", summary["agents"]))
}

fn names(summary: &Value) -> Vec<String> {
    summary["agents"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["name"].as_str().unwrap().to_string())
        .collect()
}

#[test]
fn an_lpsa_and_a_dqn_ground_stage_are_two_curves() {
    // An lpsa-style run (stages frames, vae, abstract, ground shaped by LPSA; episodes.csv
    // without the `frames` column) and a dqn-style run (its own `ground`, with `frames`); both
    // ground stages have the same agent configuration.
    let (lpsa, dqn) = (fixture("report-labels/lpsa"), fixture("report-labels/dqn"));
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("report");
    report_ok(&[
        lpsa.to_str().unwrap(),
        dqn.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(
        names(&summary),
        ["lpsa/abstract", "lpsa/ground", "dqn/ground"],
        "two distinct ground curves, never one"
    );
    for (name, dir) in [
        ("lpsa/abstract", lpsa.join("abstract")),
        ("lpsa/ground", lpsa.join("ground")),
        ("dqn/ground", dqn.join("ground")),
    ] {
        let a = agent(&summary, name);
        assert_eq!(sources(a), vec![dir.clone()], "{name}");
        assert_eq!(a["repetitions"], 1, "{name}");
        assert_eq!(nums(&a["seeds"]), vec![0.0], "{name}");
        let m = metrics(&dir);
        check_estimate(name, "auc", &a["auc"], &[mean(&m.returns)]);
    }
    assert_eq!(agent(&summary, "dqn/ground")["scenario"], "dqn");
    assert_eq!(agent(&summary, "lpsa/ground")["stage"], "ground");
    check_figure(&out.join(rlrt_report::FIG_EPISODES), 3);
    check_figure(&out.join(rlrt_report::FIG_WALL_TIME), 3);

    check_frames_sources(&summary, &lpsa, &dqn);
    check_shaping_diagnostics(&summary, &lpsa, &out);
    let figures = summary["figures"].to_string();
    assert!(
        figures.contains("shaping_ratio_lpsa_ground.png"),
        "{figures}"
    );
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    for needle in [
        "## Shaping",
        "[shaping_ratio_lpsa_ground.png](shaping_ratio_lpsa_ground.png)",
        "| lpsa/ground − dqn/ground |",
        "decisions × 3 (ActionRepeat in run.ron)",
        "Frames/s",
        "Decisions/s",
    ] {
        assert!(md.contains(needle), "summary.md lacks `{needle}`:\n{md}");
    }
    // Three agents, three pairs; one seed each, so paired with a single sign flip (p = 1).
    let pairs: Vec<(String, String)> = summary["comparisons"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["a"].as_str().unwrap().into(),
                c["b"].as_str().unwrap().into(),
            )
        })
        .collect();
    assert_eq!(pairs.len(), 3, "{pairs:?}");
    assert_eq!(summary["comparisons"][2]["final_return"]["p_value"], 1.0);
}

/// Checks the throughput in frames and decisions of `dqn/ground` (run `dqn`) and
/// `lpsa/ground` (run `lpsa`).
fn check_frames_sources(summary: &Value, lpsa: &Path, dqn: &Path) {
    // Throughput in frames and decisions: from the column for dqn, from ActionRepeat(3) in
    // run.ron for the older lpsa run.
    let t = &agent(summary, "dqn/ground")["throughput"];
    let ep = dqn.join("ground/episodes.csv");
    let frames: f64 = column(&ep, "frames").iter().sum();
    let (steps, wall) = (
        *column(&ep, "env_steps").last().unwrap(),
        *column(&ep, "wall_time_s").last().unwrap(),
    );
    assert_eq!(t["frames_source"], "frames column");
    assert!(
        close(num(&t["frames"]), frames) && frames != 3.0 * steps,
        "{t}"
    );
    assert!(close(num(&t["frames_per_s"]), frames / wall), "{t}");
    assert!(close(num(&t["decisions_per_s"]), steps / wall), "{t}");
    let t = &agent(summary, "lpsa/ground")["throughput"];
    let ep = lpsa.join("ground/episodes.csv");
    let steps = *column(&ep, "env_steps").last().unwrap();
    assert_eq!(
        t["frames_source"],
        "decisions × 3 (ActionRepeat in run.ron)"
    );
    assert!(close(num(&t["frames"]), 3.0 * steps), "{t}");
    let shares: f64 = t["components"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| num(&c["share"]))
        .sum();
    assert!((shares - 1.0).abs() < 1e-6, "the time split is kept: {t}");
}

/// Checks the shaped stage's diagnostics of `lpsa/ground` (run `lpsa`) against its
/// episodes.csv, and its shaping figure in `out`.
fn check_shaping_diagnostics(summary: &Value, lpsa: &Path, out: &Path) {
    // The shaped stage's diagnostics: Σ F / |return| per episode, Σ F = shaped_return − return.
    let ep = lpsa.join("ground/episodes.csv");
    let shaped = agent(summary, "lpsa/ground");
    let rets = column(&ep, "return");
    let f: Vec<f64> = column(&ep, "shaped_return")
        .iter()
        .zip(&rets)
        .map(|(s, r)| s - r)
        .collect();
    let ratios: Vec<f64> = f.iter().zip(&rets).map(|(f, r)| f / r.abs()).collect();
    let sh = &shaped["shaping"];
    assert_eq!(sh["figure"], "shaping_ratio_lpsa_ground.png");
    assert!(close(num(&sh["ratio"]["mean"]), mean(&ratios)), "{sh}");
    assert!(
        close(num(&sh["final_ratio"]["mean"]), *ratios.last().unwrap()),
        "{sh}"
    );
    assert!(close(num(&sh["mean_shaping"]["mean"]), mean(&f)), "{sh}");
    assert_eq!(sh["episodes_without_ratio"], 0);
    assert!(
        agent(summary, "dqn/ground")["shaping"].is_null(),
        "not shaped"
    );
    // lpsa/ground is the second agent: its shaping figure is drawn in the second colour, as on
    // the other figures, and the first agent's colour is not on it.
    check_figure_colours(&out.join("shaping_ratio_lpsa_ground.png"), &[1]);
    assert_eq!(
        colour_pixels(&out.join("shaping_ratio_lpsa_ground.png"), 0),
        0
    );
}

#[test]
fn one_label_with_two_configurations_is_refused_unless_asked() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    copy_tree(&fixture("report-labels/dqn"), &a);
    copy_tree(&fixture("report-labels/dqn"), &b);
    // Another learning rate, another seed and other numbers (so the stage is not the same one).
    let ron = b.join("run.ron");
    let scenario = std::fs::read_to_string(&ron).unwrap();
    std::fs::write(
        &ron,
        scenario
            .replace("learning_rate: 0.0004", "learning_rate: 1e-3")
            .replace("seed: 0", "seed: 1"),
    )
    .unwrap();
    let ep = b.join("ground/episodes.csv");
    let csv = std::fs::read_to_string(&ep)
        .unwrap()
        .replace(",-60,", ",-61,");
    std::fs::write(&ep, csv).unwrap();
    let out = tmp.path().join("out");
    let (a_s, b_s, out_s) = (
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        out.to_str().unwrap(),
    );

    let o = rlrt(&["report", a_s, b_s, "--out", out_s]);
    assert_user_error(
        &o,
        &[
            "agent `dqn/ground`",
            a_s,
            b_s,
            "stages[2].agent.learning_rate: 0.0004 vs 0.001",
            "--label",
            "--pool-different",
        ],
    );
    assert!(!out.join("summary.json").exists(), "no report");

    // --pool-different pools them, with a warning naming the difference.
    let (_, stderr) = report_ok(&[a_s, b_s, "--out", out_s, "--pool-different"]);
    assert!(
        stderr.contains("warning: agent `dqn/ground`: pooled")
            && stderr.contains("learning_rate: 0.0004 vs 0.001"),
        "{stderr}"
    );
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(names(&summary), ["dqn/ground"]);
    assert_eq!(
        nums(&agent(&summary, "dqn/ground")["seeds"]),
        vec![0.0, 1.0]
    );

    // --label DIR=NAME keeps them apart instead.
    let label = format!("{b_s}=dqn-fast");
    report_ok(&[a_s, b_s, "--out", out_s, "--label", &label]);
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(names(&summary), ["dqn/ground", "dqn-fast/ground"]);
    assert_eq!(agent(&summary, "dqn-fast/ground")["scenario"], "dqn-fast");
    // Seeds 0 and 1: not the same set, so the comparison is unpaired.
    assert_eq!(summary["comparisons"][0]["paired"], false);
    assert_eq!(summary["comparisons"][0]["test"], "label permutation");

    let missing = tmp.path().join("elsewhere");
    let label = format!("{}=x", missing.display());
    let o = rlrt(&["report", a_s, "--out", out_s, "--label", &label]);
    assert_user_error(&o, &["--label", "is not one of the run directories given"]);
    let o = rlrt(&["report", a_s, "--out", out_s, "--label", "no-equals-sign"]);
    let (_, err) = text(&o);
    assert!(!o.status.success() && err.contains("DIR=NAME"), "{err}");
}

#[test]
fn a_stage_reached_twice_is_counted_once() {
    let tmp = tempfile::tempdir().unwrap();
    let dqn = fixture("report-labels/dqn");
    let out = tmp.path().join("out");
    // The same directory twice.
    let (_, stderr) = report_ok(&[
        dqn.to_str().unwrap(),
        dqn.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        stderr.contains("is the same stage as") && stderr.contains("counted once"),
        "{stderr}"
    );
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(agent(&summary, "dqn/ground")["repetitions"], 1);

    // A run whose ground stage the artifact cache linked from the first (hard links, as
    // `rlrt run` restores a cached stage), under another directory name.
    let linked = tmp.path().join("dqn-again");
    copy_tree(&dqn, &linked);
    let ep = linked.join("ground/episodes.csv");
    std::fs::remove_file(&ep).unwrap();
    std::fs::hard_link(dqn.join("ground/episodes.csv"), &ep).unwrap();
    let (_, stderr) = report_ok(&[
        dqn.to_str().unwrap(),
        linked.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        stderr.contains(&format!(
            "{} is the same stage as {}",
            linked.join("ground").display(),
            dqn.join("ground").display()
        )),
        "{stderr}"
    );
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(names(&summary), ["dqn/ground"]);
    assert_eq!(agent(&summary, "dqn/ground")["repetitions"], 1);
    let steps = *column(&dqn.join("ground/episodes.csv"), "env_steps")
        .last()
        .unwrap();
    assert_eq!(
        num(&agent(&summary, "dqn/ground")["throughput"]["env_steps"]),
        steps,
        "the throughput counts the stage once"
    );
}

/// Per-repetition early (first `k` episodes), AUC (all) and final (last 10 %, at least one)
/// returns of the `train` stage of a fixture's repetitions, computed here.
fn hand_numbers(run: &Path, k: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (mut early, mut auc, mut fin) = (Vec::new(), Vec::new(), Vec::new());
    for rep in 0.. {
        let ep = run.join(format!("rep-{rep}/train/episodes.csv"));
        if !ep.exists() {
            break;
        }
        let r = column(&ep, "return");
        let last = ((r.len() as f64) / 10.0).ceil().max(1.0) as usize;
        early.push(mean(&r[..k]));
        auc.push(mean(&r));
        fin.push(mean(&r[r.len() - last..]));
    }
    (early, auc, fin)
}

/// The three agents of the hand-made data set of `tests/fixtures/report-stats`, 5 episodes per
/// repetition: alpha and beta ran seeds 0–3 (paired), gamma seeds 10–12 (unpaired with both).
fn stats_runs() -> [PathBuf; 3] {
    ["alpha", "beta", "gamma"].map(|name| fixture(&format!("report-stats/{name}")))
}

/// Reports the three agents of the hand-made data set into `out` with `--early 2 --band sd`;
/// gives summary.json and stdout.
fn stats_report(out: &Path) -> (Value, String) {
    let [alpha, beta, gamma] = stats_runs();
    let (stdout, _) = report_ok(&[
        alpha.to_str().unwrap(),
        beta.to_str().unwrap(),
        gamma.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--early",
        "2",
        "--band",
        "sd",
    ]);
    (read_json(&out.join("summary.json")), stdout)
}

/// [`hand_numbers`] of the three agents of the hand-made data set, early return over the
/// first 2 episodes.
fn stats_numbers() -> [(Vec<f64>, Vec<f64>, Vec<f64>); 3] {
    stats_runs().map(|run| hand_numbers(&run, 2))
}

/// The per-repetition values of `what` (`early_return`, `auc` or `final_return`) among
/// [`hand_numbers`]' three.
fn metric(n: &(Vec<f64>, Vec<f64>, Vec<f64>), what: &str) -> Vec<f64> {
    match what {
        "early_return" => n.0.clone(),
        "auc" => n.1.clone(),
        _ => n.2.clone(),
    }
}

#[test]
fn statistics_match_a_hand_made_data_set() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let (summary, stdout) = stats_report(&out);
    assert_eq!(
        names(&summary),
        ["alpha/train", "beta/train", "gamma/train"]
    );
    assert_eq!(summary["early_episodes"], 2);
    assert_eq!(summary["band"], "sd");
    assert!(summary["band_method"]
        .as_str()
        .unwrap()
        .contains("standard deviation"));

    let numbers = stats_numbers();
    // The fixture's numbers, written out: alpha's early returns are 11, 21, 6, 1.
    assert_eq!(numbers[0].0, vec![11.0, 21.0, 6.0, 1.0]);
    assert_eq!(numbers[2].2, vec![1.0, 3.0, 5.0]);
    for (name, (early, auc, fin)) in ["alpha/train", "beta/train", "gamma/train"]
        .iter()
        .zip(&numbers)
    {
        let a = agent(&summary, name);
        check_estimate(name, "early_return", &a["early_return"], early);
        check_estimate(name, "auc", &a["auc"], auc);
        check_estimate(name, "final_return", &a["final_return"], fin);
    }
    assert_eq!(
        nums(&agent(&summary, "gamma/train")["seeds"]),
        vec![10.0, 11.0, 12.0]
    );

    // Every figure says its smoothing and band (the subtitle), drawn for the three agents.
    check_figure(&out.join(rlrt_report::FIG_EPISODES), 3);
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        md.contains("## Comparisons")
            && md.contains("| alpha/train − beta/train | paired by seed (4) |"),
        "{md}"
    );
    assert!(md.contains("mean ± one sample standard deviation"), "{md}");
    assert!(
        stdout.contains("alpha/train − beta/train (paired)"),
        "{stdout}"
    );
}

#[test]
fn a_paired_comparison_of_the_hand_made_data_set_is_exact_over_the_sign_flips() {
    let tmp = tempfile::tempdir().unwrap();
    let (summary, _) = stats_report(&tmp.path().join("out"));
    let numbers = stats_numbers();
    // alpha − beta, paired by seed: per-seed differences, their mean, the exact sign-flip
    // p-value over all 2⁴ = 16 sign vectors.
    let c = comparison(&summary, "alpha/train", "beta/train");
    assert_eq!(
        (c["paired"].as_bool(), c["exact"].as_bool()),
        (Some(true), Some(true))
    );
    assert_eq!(c["permutations"], 16);
    assert_eq!(nums(&c["seeds"]), vec![0.0, 1.0, 2.0, 3.0]);
    for (what, want_p) in [
        ("early_return", 2.0 / 16.0),
        ("final_return", 4.0 / 16.0),
        ("auc", 8.0 / 16.0),
    ] {
        let d: Vec<f64> = metric(&numbers[0], what)
            .iter()
            .zip(metric(&numbers[1], what))
            .map(|(a, b)| a - b)
            .collect();
        let got = &c[what];
        let per_seed = nums(&got["per_seed"]);
        assert!(
            per_seed.iter().zip(&d).all(|(g, w)| close(*g, *w)),
            "{what}: {per_seed:?} vs {d:?}"
        );
        assert!(close(num(&got["difference"]), mean(&d)), "{what}: {got}");
        assert_eq!(
            sign_flip_p(&d),
            want_p,
            "{what}: the hand-made data set's p-value"
        );
        assert_eq!(num(&got["p_value"]), want_p, "{what}: {got}");
        let (lo, hi) = (num(&got["lo"]), num(&got["hi"]));
        let (min, max) = d
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        assert!(
            min - 1e-9 <= lo && lo <= mean(&d) && mean(&d) <= hi && hi <= max + 1e-9,
            "{what}: {got}"
        );
    }
    // The early differences are 1, 2, 3, 4, as the fixture was made.
    assert_eq!(
        nums(&c["early_return"]["per_seed"]),
        vec![1.0, 2.0, 3.0, 4.0]
    );
}

#[test]
fn unpaired_comparisons_of_the_hand_made_data_set_are_exact_over_the_label_splits() {
    let tmp = tempfile::tempdir().unwrap();
    let (summary, _) = stats_report(&tmp.path().join("out"));
    let numbers = stats_numbers();
    // alpha − gamma and beta − gamma, unpaired: the difference of the means and the exact
    // label-permutation p-value over all C(7, 4) = 35 splits.
    for (i, a, b) in [
        (0, "alpha/train", "gamma/train"),
        (1, "beta/train", "gamma/train"),
    ] {
        let c = comparison(&summary, a, b);
        assert_eq!(
            (c["paired"].as_bool(), c["exact"].as_bool()),
            (Some(false), Some(true))
        );
        assert_eq!(c["permutations"], 35);
        assert!(c["seeds"].is_null());
        for what in ["early_return", "auc", "final_return"] {
            let (x, y) = (metric(&numbers[i], what), metric(&numbers[2], what));
            let got = &c[what];
            assert!(
                close(num(&got["difference"]), mean(&x) - mean(&y)),
                "{a} {what}: {got}"
            );
            let (p, total) = label_permutation_p(&x, &y);
            assert_eq!(total, 35);
            assert!(
                close(num(&got["p_value"]), p),
                "{a} − {b} {what}: {got} vs p = {p}"
            );
            assert!(got["per_seed"].is_null());
        }
    }
    // alpha's early returns are 11, 21, 6, 1 and gamma's 1, 3, 5 (sum 48): a split with sum s on
    // alpha's side of 4 has mean difference (7s − 192) / 12, at least the observed 39/4 − 3 = 6.75
    // in absolute value when s ≥ 39 or s ≤ 15. Gamma's side sums to at most 9 for {1, 1, 3},
    // {1, 1, 5}, {1, 1, 6} and {1, 3, 5} (twice, either 1); alpha's to at most 15 for
    // {1, 1, 3, 5}, {1, 1, 3, 6}, {1, 1, 5, 6} and {1, 3, 5, 6} (twice): 10 of the 35 splits.
    assert_eq!(
        num(&comparison(&summary, "alpha/train", "gamma/train")["early_return"]["p_value"]),
        10.0 / 35.0
    );
}

#[test]
fn the_default_window_of_agents_without_a_warm_up_starts_at_decision_zero() {
    let [alpha, _, gamma] = stats_runs();
    let tmp = tempfile::tempdir().unwrap();
    let again = tmp.path().join("again");
    report_ok(&[
        alpha.to_str().unwrap(),
        gamma.to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
    ]);
    let s = read_json(&again.join("summary.json"));
    // The default window is in decisions after the warm-up: Random agents have none, so it is
    // the episodes starting in decisions 0–4 000: all five of 10 decisions each.
    assert!(s["early_episodes"].is_null());
    assert_eq!(s["window"]["kind"], "after_warmup");
    assert_eq!(
        s["window"]["words"],
        "episodes starting in decisions 0–4 000"
    );
    assert_eq!(s["band"], "boot95");
    check_estimate(
        "alpha",
        "early_return",
        &agent(&s, "alpha/train")["early_return"],
        &hand_numbers(&alpha, 5).0,
    );
}

#[test]
fn non_finite_values_are_left_out_with_a_warning() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("dqn");
    copy_tree(&fixture("report-labels/dqn"), &run);
    let ep = run.join("ground/episodes.csv");
    let csv = std::fs::read_to_string(&ep).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    // Line 3 (episode 2) gets an infinite return, line 5 (episode 4) a NaN one.
    let mut edited: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    edited[2] = edited[2].replacen(",-55,", ",inf,", 1);
    edited[4] = edited[4].replacen(",-50,", ",NaN,", 1);
    std::fs::write(&ep, edited.join("\n") + "\n").unwrap();
    let out = tmp.path().join("out");
    let (_, stderr) = report_ok(&[run.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(
        stderr.contains(&format!("warning: {}", ep.display()))
            && stderr.contains("line 3 (`return` = inf)")
            && stderr.contains("line 5 (`return` = NaN)"),
        "{stderr}"
    );
    let summary = read_json(&out.join("summary.json"));
    let a = agent(&summary, "dqn/ground");
    assert_eq!(nums(&a["episodes_per_repetition"]), vec![4.0]);
    let finite: Vec<f64> = [-60.0, -58.0, -52.0, -48.0].to_vec();
    check_estimate("dqn/ground", "auc", &a["auc"], &[mean(&finite)]);
    assert!(summary["warnings"]
        .to_string()
        .contains("line 3 (`return` = inf)"));
    check_figure(&out.join(rlrt_report::FIG_EPISODES), 1);

    // Every return NaN: nothing remains, and the report fails saying why.
    let header = lines[0];
    let all_nan: Vec<String> = std::iter::once(header.to_string())
        .chain(lines[1..].iter().map(|l| {
            let mut cells: Vec<&str> = l.split(',').collect();
            cells[3] = "NaN";
            cells.join(",")
        }))
        .collect();
    std::fs::write(&ep, all_nan.join("\n") + "\n").unwrap();
    let empty_out = tmp.path().join("none");
    let o = rlrt(&[
        "report",
        run.to_str().unwrap(),
        "--out",
        empty_out.to_str().unwrap(),
    ]);
    assert_user_error(
        &o,
        &[
            "no episodes to report",
            "non-finite value (NaN or inf)",
            "line 2 (`return` = NaN)",
        ],
    );
    assert!(!empty_out.join("summary.json").exists());
}

#[test]
fn report_help_explains_every_flag() {
    let o = rlrt(&["report", "--help"]);
    let (stdout, _) = text(&o);
    assert!(o.status.success(), "{stdout}");
    for flag in [
        "--out",
        "--smooth",
        "--bootstrap",
        "--seed",
        "--early <K>",
        "--window-decisions <W>",
        "--early-decisions <A..B>",
        "--sesoi <D>",
        "--baseline <LABEL>",
        "boot95",
        "--band",
        "ci95",
        "sd",
        "--label <DIR=NAME>",
        "--pool-different",
        "shaping_ratio_<label>.png",
        "<scenario>/<stage>",
    ] {
        assert!(
            stdout.contains(flag),
            "`rlrt report --help` lacks `{flag}`:\n{stdout}"
        );
    }
}

#[test]
fn agent_selects_labels_and_an_unknown_one_is_an_error_that_lists_them() {
    let (lpsa, dqn) = (fixture("report-labels/lpsa"), fixture("report-labels/dqn"));
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("report");
    let (lpsa, dqn, out_s) = (
        lpsa.to_str().unwrap(),
        dqn.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    report_ok(&[
        lpsa,
        dqn,
        "--out",
        out_s,
        "--agent",
        "dqn/ground",
        "--agent",
        "lpsa/ground",
    ]);
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(names(&summary), ["lpsa/ground", "dqn/ground"]);
    assert_user_error(
        &rlrt(&["report", lpsa, dqn, "--out", out_s, "--agent", "lpsa/grund"]),
        &[
            "--agent lpsa/grund: no such agent",
            "lpsa/abstract, lpsa/ground, dqn/ground",
        ],
    );
}

/// Reads `rep-<k>/<stage>/episodes.csv` of a hand-made run directory for k = 0..8.
fn per_seed_returns(run: &Path, stage: &str) -> Vec<Vec<f64>> {
    (0..8)
        .map(|k| column(&run.join(format!("rep-{k}/{stage}/episodes.csv")), "return"))
        .collect()
}

fn comparison<'a>(summary: &'a Value, a: &str, b: &str) -> &'a Value {
    summary["comparisons"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["a"] == a && c["b"] == b)
        .unwrap_or_else(|| panic!("no {a} − {b} in {}", summary["comparisons"]))
}

/// The hand-made data set of `tests/fixtures/report-verdict`: 8 seeds per agent, Dqn with
/// `warmup_steps: 100`, 10 episodes of 50 decisions each (episodes 1 and 2 start inside the
/// warm-up, at decisions 0 and 50). Per seed k:
/// - `dqn/ground` (unshaped): −80 in the warm-up, then −40 + k + 2 (j − 3) in episode j;
/// - `lpsa/ground`: the same warm-up, then dqn's return + 10 + k (differences 10, …, 17);
/// - `omega0/ground` (ω = 0): the same warm-up, then dqn's + e_k, e = ±0.4, ±0.2, ±0.3, ±0.1;
/// - `flat/lpsa` and `flat/dqn` (one run; `dqn` has `seed_from: Some("lpsa")`): dqn alternates
///   −80 + k and −79 + k throughout (it does not learn), lpsa is 5 above it after the warm-up.
///
/// The three ground runs differ only in stage 0's shaper, so their pairs share streams.
#[test]
fn verdicts_holm_tost_and_the_learning_check_on_a_hand_made_data_set() {
    let (omega0, lpsa, dqn) = (
        verdict_run("omega0"),
        verdict_run("lpsa"),
        verdict_run("dqn"),
    );
    let s = |p: &PathBuf| p.to_str().unwrap().to_string();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("all");
    let (stdout, _) = report_ok(&[
        &s(&omega0),
        &s(&lpsa),
        &s(&dqn),
        "--out",
        out.to_str().unwrap(),
        "--sesoi",
        "2",
    ]);
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(
        names(&summary),
        ["omega0/ground", "lpsa/ground", "dqn/ground"]
    );
    // The default window: episodes starting in the 4 000 decisions after the warm-up of 100,
    // i.e. episodes 3–10 (starts 100 … 450).
    assert_eq!(
        summary["window"]["words"],
        "episodes starting in decisions 100–4 100"
    );
    let window_means = |run: &Path| -> Vec<f64> {
        per_seed_returns(run, "ground")
            .iter()
            .map(|r| mean(&r[2..]))
            .collect()
    };
    let dqn_w: Vec<f64> = (0..8).map(|k| -33.0 + k as f64).collect();
    assert_eq!(window_means(&dqn), dqn_w, "the fixture as described");
    check_estimate(
        "dqn/ground",
        "early_return",
        &agent(&summary, "dqn/ground")["early_return"],
        &dqn_w,
    );
    let w = &agent(&summary, "dqn/ground")["window"];
    assert_eq!(
        (w["warmup_decisions"].as_u64(), w["from_decision"].as_u64()),
        (Some(100), Some(100))
    );
    assert_eq!(w["warmup_source"], "warmup_steps in run.ron");
    assert_eq!(nums(&w["episodes_per_repetition"]), vec![8.0; 8]);

    check_learning_check(&summary);
    check_holm_verdicts(&summary);
    check_tost_and_interval(&summary);
    check_verdict_tables(&out, &stdout);
    // One colour per agent on every figure: lpsa/ground (the second agent) has the second
    // colour on its shaping figure too, and not the first.
    for fig in [
        rlrt_report::FIG_EPISODES,
        rlrt_report::FIG_DECISIONS,
        rlrt_report::FIG_WALL_TIME,
    ] {
        check_figure(&out.join(fig), 3);
    }
    check_figure_colours(&out.join("shaping_ratio_lpsa_ground.png"), &[1]);
    assert_eq!(
        colour_pixels(&out.join("shaping_ratio_lpsa_ground.png"), 0),
        0
    );
}

/// A run directory of the hand-made data set of `tests/fixtures/report-verdict`.
fn verdict_run(name: &str) -> PathBuf {
    fixture(&format!("report-verdict/{name}"))
}

/// Checks the learning check of `dqn/ground` in the report of the three ground runs:
/// post-warm-up mean minus warm-up mean, per seed 47 + k.
fn check_learning_check(summary: &Value) {
    let l = &agent(summary, "dqn/ground")["learning"];
    let want: Vec<f64> = (0..8).map(|k| 47.0 + k as f64).collect();
    assert_eq!(nums(&l["per_repetition"]), want);
    let half = 2.364_624_252 * (6.0_f64).sqrt() / 8f64.sqrt(); // t(0.975, 7) · s/√8, s² = 6
    assert!(close(num(&l["mean"]), 50.5), "{l}");
    assert!((num(&l["lo"]) - (50.5 - half)).abs() < 1e-6, "{l}");
    assert_eq!(l["learned"], "yes");
}

/// Checks the verdicts of the three ground runs' comparisons: their exact p-values, Holm's
/// adjustment over the three, and their shared streams.
fn check_holm_verdicts(summary: &Value) {
    // Exact sign-flip p-values over 2⁸ = 256 sign vectors: 2/256 where every difference has
    // one sign (omega0 − lpsa all negative, lpsa − dqn = 10 … 17), 1 for omega0 − dqn (Σ e = 0).
    // Holm over the three: sorted 2/256 × 3 = 0.0234375, 2/256 × 2 raised to it, 1 × 1 = 1.
    let (c1, c2, c3) = (
        comparison(summary, "omega0/ground", "lpsa/ground"),
        comparison(summary, "omega0/ground", "dqn/ground"),
        comparison(summary, "lpsa/ground", "dqn/ground"),
    );
    for (c, p, holm, word) in [
        (c1, 2.0 / 256.0, 0.0234375, "worse"),
        (c2, 1.0, 1.0, "equivalent"),
        (c3, 2.0 / 256.0, 0.0234375, "better"),
    ] {
        let v = &c["verdict"];
        assert_eq!(num(&v["p_value"]), p, "{v}");
        assert_eq!(v["exact"], true, "{v}");
        assert!(close(num(&v["holm_p"]), holm), "{v}");
        assert_eq!(v["family"], 3);
        assert_eq!(v["word"], word, "{v}");
        assert_eq!(v["b_learned"], "yes");
        assert_eq!(
            v["shaping_verdict"], word,
            "B learned, so the word is the verdict"
        );
        assert_eq!(c["streams"]["shared"], true, "{}", c["streams"]);
    }
    assert!(
        c1["streams"]["reason"]
            .as_str()
            .unwrap()
            .contains("same stage index 0 of runs that differ only in that stage (stages[0].shaper.omega: 0 vs 0.0025)"),
        "{}",
        c1["streams"]
    );
    assert!(
        c3["streams"]["reason"]
            .as_str()
            .unwrap()
            .contains("stages[0].shaper: Lpsa("),
        "{}",
        c3["streams"]
    );
}

/// Checks TOST for omega0 − dqn and the 90 % interval of lpsa − dqn.
fn check_tost_and_interval(summary: &Value) {
    let (c2, c3) = (
        comparison(summary, "omega0/ground", "dqn/ground"),
        comparison(summary, "lpsa/ground", "dqn/ground"),
    );
    // TOST for omega0 − dqn: d = e, mean 0, s² = 0.6/7; the 90 % paired-t interval is
    // ± t(0.95, 7) · s/√8 = ± 0.196107, inside ±2.
    let t = &c2["verdict"]["tost"];
    let half90 = 1.894_578_605 * (0.6_f64 / 7.0).sqrt() / 8f64.sqrt();
    assert!((half90 - 0.196_107).abs() < 1e-6, "{half90}");
    assert!((num(&t["lo90"]) + half90).abs() < 1e-6, "{t}");
    assert!((num(&t["hi90"]) - half90).abs() < 1e-6, "{t}");
    assert_eq!(t["equivalent"], true);
    assert!(num(&t["p_value"]) < 1e-4, "{t}");
    // The 95 % interval of the paired difference for lpsa − dqn is 13.5 ± …, its 90 % interval
    // 13.5 ± t(0.95, 7) · s/√8 with s² = 6.
    let i90 = nums(&c3["verdict"]["interval90"]);
    let h = 1.894_578_605 * 6f64.sqrt() / 8f64.sqrt();
    assert!((i90[0] - (13.5 - h)).abs() < 1e-6 && (i90[1] - (13.5 + h)).abs() < 1e-6);
}

/// Checks that summary.md in `out` and the `stdout` of the report of the three ground runs
/// show the window, the learning check and the verdicts.
fn check_verdict_tables(out: &Path, stdout: &str) {
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    for needle in [
        "Early return (episodes starting in decisions 100–4 100)",
        "## Learning check",
        "| dqn/ground | 100 | 50.50 [",
        "## Verdicts",
        "| lpsa/ground − dqn/ground | episodes starting in decisions 100–4 100 | 8 paired by seed | shared: same stage index 0",
        "| 0.0078 (exact) | 0.0234 |",
        "| **better** | yes | better |",
        "| **worse** | yes | worse |",
        "| **equivalent** | yes | equivalent |",
        "TOST p (Δ = 2)",
        "one Holm family",
    ] {
        assert!(md.contains(needle), "summary.md lacks `{needle}`:\n{md}");
    }
    assert!(
        stdout.contains(
            "lpsa/ground − dqn/ground: verdict better on episodes starting in decisions 100–4 100"
        ) && stdout.contains("shaping verdict: better")
            && stdout.contains("dqn/ground: learned: yes")
            && stdout.contains("window: episodes starting in decisions 100–4 100"),
        "{stdout}"
    );
}

#[test]
fn a_smaller_sesoi_makes_equivalence_inconclusive_and_none_leaves_it_untested() {
    let (omega0, dqn) = (verdict_run("omega0"), verdict_run("dqn"));
    let s = |p: &PathBuf| p.to_str().unwrap().to_string();
    let tmp = tempfile::tempdir().unwrap();
    // A smaller Δ: the interval ±0.196 is not inside ±0.15, so omega0 − dqn is inconclusive.
    let narrow = tmp.path().join("narrow");
    report_ok(&[
        &s(&omega0),
        &s(&dqn),
        "--out",
        narrow.to_str().unwrap(),
        "--sesoi",
        "0.15",
    ]);
    let n = read_json(&narrow.join("summary.json"));
    let v = &n["comparisons"][0]["verdict"];
    assert_eq!(
        (v["word"].as_str(), v["family"].as_u64()),
        (Some("inconclusive"), Some(1))
    );
    assert_eq!(v["tost"]["equivalent"], false);
    // Without --sesoi equivalence is not tested, and the summary says so.
    report_ok(&[&s(&omega0), &s(&dqn), "--out", narrow.to_str().unwrap()]);
    let n = read_json(&narrow.join("summary.json"));
    let v = &n["comparisons"][0]["verdict"];
    assert_eq!(v["word"], "inconclusive");
    assert!(v["tost"].is_null());
    assert!(v["notes"].to_string().contains("no --sesoi"), "{v}");
}

#[test]
fn window_decisions_sets_the_length_of_the_decision_window() {
    let dqn = verdict_run("dqn");
    let s = |p: &PathBuf| p.to_str().unwrap().to_string();
    let tmp = tempfile::tempdir().unwrap();
    // --window-decisions 200: episodes starting in decisions 100–300, episodes 3–6.
    let short = tmp.path().join("short");
    report_ok(&[
        &s(&dqn),
        "--out",
        short.to_str().unwrap(),
        "--window-decisions",
        "200",
    ]);
    let w = read_json(&short.join("summary.json"));
    assert_eq!(
        w["window"]["words"],
        "episodes starting in decisions 100–300"
    );
    let want: Vec<f64> = (0..8).map(|k| -37.0 + k as f64).collect();
    check_estimate(
        "dqn/ground",
        "early_return",
        &agent(&w, "dqn/ground")["early_return"],
        &want,
    );
}

#[test]
fn windows_inside_the_warm_up_are_flagged_and_block_the_verdict() {
    let dir = |name: &str| fixture(&format!("report-verdict/{name}"));
    let (lpsa, dqn) = (dir("lpsa"), dir("dqn"));
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("inside");
    // Decisions 0–100: both warm-up episodes of every seed, nothing after it.
    let (_, _) = report_ok(&[
        lpsa.to_str().unwrap(),
        dqn.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--early-decisions",
        "0..100",
        "--sesoi",
        "2",
    ]);
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(summary["window"]["kind"], "decisions");
    let w = &agent(&summary, "dqn/ground")["window"];
    assert_eq!(
        (
            w["inside_warmup"].as_bool(),
            w["episodes_in_warmup"].as_u64()
        ),
        (Some(true), Some(16))
    );
    let v = &summary["comparisons"][0]["verdict"];
    // Equal by construction: the warm-up returns are the same, d = 0 for every seed.
    assert_eq!(v["word"], "equivalent");
    assert_eq!(
        v["shaping_verdict"],
        "no verdict: the window lies inside the warm-up"
    );
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        md.contains("⚠ inside the warm-up (all 16 episodes start before decision 100)"),
        "{md}"
    );
    // An episode window of 3: 2 of each seed's 3 episodes start inside the warm-up.
    report_ok(&[
        lpsa.to_str().unwrap(),
        dqn.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--early",
        "3",
    ]);
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        md.contains("Early return (first 3 episodes)")
            && md.contains("⚠ 16 of 24 episodes start inside the warm-up (before decision 100)"),
        "{md}"
    );
    // Bad windows are refused, saying what to give.
    let o = rlrt(&[
        "report",
        dqn.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--early-decisions",
        "500..100",
    ]);
    let (_, err) = text(&o);
    assert!(
        !o.status.success() && err.contains("A must be below B"),
        "{err}"
    );
    let o = rlrt(&[
        "report",
        dqn.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--sesoi=-1",
    ]);
    assert_user_error(&o, &["--sesoi -1", "positive"]);
}

#[test]
fn no_shaping_verdict_where_b_did_not_learn_and_seed_from_shares_streams() {
    let flat = fixture("report-verdict/flat");
    let dqn = fixture("report-verdict/dqn");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("flat");
    let (stdout, _) = report_ok(&[flat.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(names(&summary), ["flat/lpsa", "flat/dqn"]);
    // flat/dqn: warm-up mean −79.5 + k, after it the same: 0 for every seed, not above 0.
    let l = &agent(&summary, "flat/dqn")["learning"];
    assert_eq!(nums(&l["per_repetition"]), vec![0.0; 8]);
    assert_eq!(l["learned"], "no");
    let c = comparison(&summary, "flat/lpsa", "flat/dqn");
    // d = 5 for every seed: p = 2/256, better — but B did not learn.
    assert_eq!(num(&c["verdict"]["p_value"]), 2.0 / 256.0);
    assert_eq!(c["verdict"]["word"], "better");
    assert_eq!(
        c["verdict"]["shaping_verdict"],
        "no verdict: B did not learn"
    );
    assert_eq!(c["streams"]["shared"], true);
    assert!(
        c["streams"]["reason"]
            .as_str()
            .unwrap()
            .contains("`dqn` draws `lpsa`'s streams (seed_from)"),
        "{}",
        c["streams"]
    );
    assert!(
        stdout.contains("shaping verdict: no verdict: B did not learn"),
        "{stdout}"
    );
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        md.contains("| **better** | no | no verdict: B did not learn |"),
        "{md}"
    );

    // --baseline: every other agent against dqn/ground (two comparisons, one Holm family of
    // two); flat's stages and dqn's run do not share streams (the runs differ).
    report_ok(&[
        flat.to_str().unwrap(),
        dqn.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--baseline",
        "dqn/ground",
    ]);
    let summary = read_json(&out.join("summary.json"));
    let pairs: Vec<(String, String)> = summary["comparisons"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["a"].as_str().unwrap().into(),
                c["b"].as_str().unwrap().into(),
            )
        })
        .collect();
    assert_eq!(
        pairs,
        [
            ("flat/lpsa".to_string(), "dqn/ground".to_string()),
            ("flat/dqn".to_string(), "dqn/ground".to_string())
        ]
    );
    let c = &summary["comparisons"][0];
    assert_eq!(c["verdict"]["family"], 2);
    assert_eq!(c["streams"]["shared"], false);
    assert!(
        c["streams"]["reason"]
            .as_str()
            .unwrap()
            .contains("the runs differ outside the compared stages"),
        "{}",
        c["streams"]
    );
    assert!(c["verdict"]["notes"]
        .to_string()
        .contains("do not share random streams"));
    let o = rlrt(&[
        "report",
        flat.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--baseline",
        "nope/x",
    ]);
    assert_user_error(
        &o,
        &["--baseline nope/x: no such agent", "flat/lpsa, flat/dqn"],
    );
}
