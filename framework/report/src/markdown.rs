//! `summary.md`: a report's [`Summary`] rendered as Markdown, section by section — returns,
//! comparisons, learning check, verdicts, throughput, shaping, figures, inputs and warnings.

use crate::compare::{Comparison, Difference, Verdict};
use crate::estimate::Estimate;
use crate::learning::Learned;
use crate::summary::Summary;
use crate::throughput::Throughput;
use crate::window::grouped;
use std::fmt::Write;

/// Renders `summary.md`.
pub fn markdown(s: &Summary) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# rlrt report\n");
    returns(&mut md, s);
    comparisons(&mut md, s);
    learning(&mut md, s);
    verdicts(&mut md, s);
    throughput(&mut md, s);
    shaping(&mut md, s);
    figures(&mut md, s);
    inputs(&mut md, s);
    warnings(&mut md, s);
    md
}

/// The returns table, each agent's window and how the intervals are computed.
fn returns(md: &mut String, s: &Summary) {
    let _ = writeln!(md, "## Returns\n");
    let _ = writeln!(
        md,
        "| Agent | Repetitions | Episodes per repetition | Early return ({}) | Final return (last 10 % of episodes) | Final eval return | AUC (mean return over all episodes) |",
        s.window.words
    );
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|---:|");
    for a in &s.agents {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} |",
            a.name,
            a.repetitions,
            range(&a.episodes_per_repetition),
            ci(&a.early_return),
            ci(&a.final_return),
            a.final_eval_return.as_ref().map_or("—".to_string(), ci),
            ci(&a.auc)
        );
    }
    let _ = writeln!(
        md,
        "\nEarly return: each repetition's mean return over its {} (an episode starts in decision s when s decisions were done before it; a window a–b holds starts s with a ≤ s < b), then the mean over repetitions.",
        s.window.words
    );
    for a in &s.agents {
        let w = &a.window;
        let _ = writeln!(
            md,
            "- {}: {}; warm-up {} decisions ({}); {} episodes in the window per repetition{}",
            a.name,
            w.words,
            grouped(w.warmup_decisions),
            w.warmup_source,
            range(&w.episodes_per_repetition),
            w.flag().map_or(String::new(), |f| format!(" — {f}"))
        );
    }
    let _ = writeln!(
        md,
        "\nIntervals: {:.0} % {} ({} resamples, seed {}).\n",
        s.confidence * 100.0,
        s.interval_method,
        s.bootstrap_resamples,
        s.seed
    );
}

/// The comparisons table (A − B of the early return, AUC and final return), when there are
/// comparisons.
fn comparisons(md: &mut String, s: &Summary) {
    if s.comparisons.is_empty() {
        return;
    }
    let _ = writeln!(md, "## Comparisons\n");
    let _ = writeln!(
        md,
        "| A − B | Repetitions | Early return ({}) | p | AUC | p | Final return | p |",
        s.window.words
    );
    let _ = writeln!(md, "|---|---|---:|---:|---:|---:|---:|---:|");
    for c in &s.comparisons {
        let pairing = match &c.seeds {
            Some(seeds) => format!("paired by seed ({})", seeds.len()),
            None => "unpaired".into(),
        };
        let _ = writeln!(
            md,
            "| {} − {} | {pairing} | {} | {:.4} | {} | {:.4} | {} | {:.4} |",
            c.a,
            c.b,
            diff_cell(&c.early_return),
            c.early_return.p_value,
            diff_cell(&c.auc),
            c.auc.p_value,
            diff_cell(&c.final_return),
            c.final_return.p_value
        );
    }
    let _ = writeln!(
        md,
        "\nEach cell: {} ({} resamples, seed {}); p: two-sided.\n",
        s.comparison_method, s.bootstrap_resamples, s.seed
    );
}

/// The learning-check table.
fn learning(md: &mut String, s: &Summary) {
    let _ = writeln!(md, "## Learning check\n");
    let _ = writeln!(
        md,
        "| Agent | Warm-up (decisions) | Post-warm-up − warm-up mean return | Learned |"
    );
    let _ = writeln!(md, "|---|---:|---:|---|");
    for a in &s.agents {
        let l = &a.learning;
        let n = l.per_repetition.iter().flatten().count();
        let cell = match n {
            0 => "—".to_string(),
            1 => format!("{:.2} (one repetition, no interval)", l.mean),
            _ => format!("{:.2} [{:.2}, {:.2}]", l.mean, l.lo, l.hi),
        };
        let word = match l.learned {
            Learned::Yes => "yes".to_string(),
            Learned::No => "no".to_string(),
            Learned::Unknown => format!("unknown: {}", l.reason),
        };
        let _ = writeln!(
            md,
            "| {} | {} | {cell} | {word} |",
            a.name,
            grouped(a.window.warmup_decisions)
        );
    }
    let _ = writeln!(md, "\nLearning check: {}.\n", s.learning_method);
}

/// The verdicts table with each comparison's notes, when a comparison has a verdict.
fn verdicts(md: &mut String, s: &Summary) {
    let with: Vec<(&Comparison, &Verdict)> = s
        .comparisons
        .iter()
        .filter_map(|c| c.verdict.as_ref().map(|v| (c, v)))
        .collect();
    if with.is_empty() {
        return;
    }
    let _ = writeln!(md, "## Verdicts\n");
    let delta = s
        .sesoi
        .map_or("no --sesoi".to_string(), |d| format!("Δ = {d}"));
    let _ = writeln!(
        md,
        "| A − B | Window | Pairs | Streams | Difference [90 % t interval] | p (permutation) | Holm p | TOST p ({delta}) | Verdict | B learned | Shaping verdict |"
    );
    let _ = writeln!(md, "|---|---|---|---|---:|---:|---:|---:|---|---|---|");
    for (c, v) in &with {
        let _ = writeln!(md, "{}", verdict_row(c, v));
    }
    let _ = writeln!(md);
    for (c, v) in &with {
        for note in &v.notes {
            let _ = writeln!(md, "- {} − {}: {note}", c.a, c.b);
        }
    }
    let _ = writeln!(
        md,
        "\nVerdicts ({} comparison(s), one Holm family): {}.\n",
        with.len(),
        s.verdict_method
    );
}

/// One row of the verdicts table.
fn verdict_row(c: &Comparison, v: &Verdict) -> String {
    let pairs = if c.paired {
        format!("{} paired by seed", v.n)
    } else {
        format!("unpaired ({} repetitions)", v.n)
    };
    let streams = c.streams.as_ref().map_or("—".to_string(), |st| {
        format!(
            "{}: {}",
            if st.shared { "shared" } else { "not shared" },
            st.reason
        )
    });
    let interval = match v.interval90 {
        Some([lo, hi]) => format!("{:.2} [{lo:.2}, {hi:.2}]", v.difference),
        None if v.difference.is_finite() => {
            format!("{:.2} (too few values for an interval)", v.difference)
        }
        None => "— (no value)".to_string(),
    };
    let tost = v
        .tost
        .as_ref()
        .map_or("—".to_string(), |t| p_cell(t.p_value));
    format!(
        "| {} − {} | {} | {pairs} | {streams} | {interval} | {}{} | {} | {tost} | **{}** | {} | {} |",
        c.a,
        c.b,
        v.window,
        p_cell(v.p_value),
        if v.exact { " (exact)" } else { "" },
        p_cell(v.holm_p),
        v.word.as_str(),
        match v.b_learned {
            Learned::Yes => "yes",
            Learned::No => "no",
            Learned::Unknown => "unknown",
        },
        v.shaping_verdict
    )
}

/// The training-throughput table.
fn throughput(md: &mut String, s: &Summary) {
    let _ = writeln!(md, "## Training throughput\n");
    let _ = writeln!(
        md,
        "| Agent | Decisions | Frames | Wall time (s) | Decisions/s | Frames/s | Frames from | Env | Shaper | Agent | Other |"
    );
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|");
    for a in &s.agents {
        let t = &a.throughput;
        let _ = writeln!(
            md,
            "| {} | {:.0} | {:.0} | {:.2} | {:.1} | {:.1} | {} | {} | {} | {} | {} |",
            a.name,
            t.env_steps,
            t.frames,
            t.wall_time_s,
            t.decisions_per_s,
            t.frames_per_s,
            t.frames_source,
            component_cell(t, "env"),
            component_cell(t, "shaper"),
            component_cell(t, "agent"),
            component_cell(t, "other")
        );
    }
    let _ = writeln!(
        md,
        "\nDuring training (Train stages only). Decisions are env steps of the agent; frames are env frames \
         (decisions × action repeat), from the `frames` column of episodes.csv or, where it is missing, \
         decisions × the ActionRepeat factor of the stage's view in run.ron (\"Frames from\"). \
         Per second = total / total wall time of the Train stage, summed over repetitions (each repetition's \
         own clock, so parallel repetitions do not inflate it). Component columns: share of the wall time, \
         and decisions and frames per second of that component's time alone; `other` is evaluation, \
         logging, checkpoints and resets.\n"
    );
}

/// A component's cell of the throughput table: its share of the wall time and, when it took
/// some, its decisions and frames per second; `—` when it was not recorded.
fn component_cell(t: &Throughput, name: &str) -> String {
    t.components
        .iter()
        .find(|c| c.component == name)
        .map_or("—".to_string(), |c| {
            match (c.steps_per_s, c.frames_per_s) {
                // A rate of a component that took almost no time says nothing.
                (Some(_), Some(_)) if c.share < 1e-3 => format!("{:.1} %", c.share * 100.0),
                (Some(sps), Some(fps)) => format!(
                    "{:.1} % ({sps:.0} decisions/s, {fps:.0} frames/s)",
                    c.share * 100.0
                ),
                _ => format!("{:.1} %", c.share * 100.0),
            }
        })
}

/// The shaping table, when an agent is shaped.
fn shaping(md: &mut String, s: &Summary) {
    let shaped: Vec<_> = s
        .agents
        .iter()
        .filter_map(|a| a.shaping.as_ref().map(|sh| (a, sh)))
        .collect();
    if shaped.is_empty() {
        return;
    }
    let _ = writeln!(md, "## Shaping\n");
    let _ = writeln!(
        md,
        "| Agent | Σ F / \\|return\\| (all episodes) | Σ F / \\|return\\| (last 10 %) | Σ F per episode | Episodes without a ratio | Figure |"
    );
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---|");
    for (a, sh) in &shaped {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | [{f}]({f}) |",
            a.name,
            ci_precise(&sh.ratio),
            ci_precise(&sh.final_ratio),
            ci_precise(&sh.mean_shaping),
            sh.episodes_without_ratio,
            f = sh.figure
        );
    }
    let _ = writeln!(
        md,
        "\nΣ F is an episode's shaping (shaped_return − return); the ratio Σ F / |return| is per \
         episode, averaged over each repetition's episodes (episodes with a zero return have none), \
         then over repetitions. The figures plot its mean over repetitions per episode.\n"
    );
}

/// What the figures show, and the figures, when there are some.
fn figures(md: &mut String, s: &Summary) {
    if s.figures.is_empty() {
        return;
    }
    let _ = writeln!(md, "## Figures\n");
    let _ = writeln!(
        md,
        "Mean over repetitions with a band ({}); training returns smoothed by a moving average of {} episodes \
         (evaluations and shaping ratios are not smoothed); curves run to each repetition's end, a circle marking where the number of repetitions \
         still running falls (n = k after it); a dashed line in the agent's colour marks the end of its warm-up; every agent has one colour on every figure.\n",
        s.band_method, s.smooth
    );
    for f in &s.figures {
        let _ = writeln!(md, "![{f}]({f})\n");
    }
}

/// The run directories read and each agent's stage directories with their seeds.
fn inputs(md: &mut String, s: &Summary) {
    let _ = writeln!(md, "## Inputs\n");
    for i in &s.inputs {
        let _ = writeln!(md, "- `{i}`");
    }
    for a in &s.agents {
        let sources = a
            .sources
            .iter()
            .zip(&a.seeds)
            .map(|(p, seed)| match seed {
                Some(seed) => format!("`{p}` (seed {seed})"),
                None => format!("`{p}`"),
            })
            .collect::<Vec<_>>()
            .join(", ");
        let _ = writeln!(md, "- {}: {sources}", a.name);
    }
}

/// The warnings, when there are some.
fn warnings(md: &mut String, s: &Summary) {
    if s.warnings.is_empty() {
        return;
    }
    let _ = writeln!(md, "\n## Warnings\n");
    for w in &s.warnings {
        let _ = writeln!(md, "- {w}");
    }
}

/// An estimate with its interval, two decimals; says so when it has no value or no interval.
fn ci(e: &Estimate) -> String {
    if !e.mean.is_finite() {
        "— (no value)".to_string()
    } else if e.per_repetition.iter().filter(|v| v.is_finite()).count() < 2 {
        format!("{:.2} (one repetition, no interval)", e.mean)
    } else {
        format!("{:.2} [{:.2}, {:.2}]", e.mean, e.lo, e.hi)
    }
}

/// An estimate with 4 decimals (shaping ratios are small).
fn ci_precise(e: &Estimate) -> String {
    if e.per_repetition.len() < 2 {
        format!("{:.4}", e.mean)
    } else {
        format!("{:.4} [{:.4}, {:.4}]", e.mean, e.lo, e.hi)
    }
}

/// A difference A − B with its interval, two decimals.
fn diff_cell(d: &Difference) -> String {
    if d.difference.is_finite() {
        format!("{:.2} [{:.2}, {:.2}]", d.difference, d.lo, d.hi)
    } else {
        "— (no value)".to_string()
    }
}

/// A p-value with four decimals, `< 0.0001` below that.
fn p_cell(p: f64) -> String {
    if p < 1e-4 {
        "< 0.0001".to_string()
    } else {
        format!("{p:.4}")
    }
}

/// The range of counts `v`: `lo–hi`, or one number when they are equal.
fn range(v: &[u64]) -> String {
    let (lo, hi) = (
        v.iter().min().copied().unwrap_or(0),
        v.iter().max().copied().unwrap_or(0),
    );
    if lo == hi {
        format!("{lo}")
    } else {
        format!("{lo}–{hi}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent_summary::summarise;
    use crate::summary::{comparison_method, learning_method, verdict_method, ReportWindow};
    use crate::testing::two_agents;
    use crate::window::WindowSpec;

    #[test]
    fn markdown_by_hand() {
        let [x, y] = two_agents();
        let spec = WindowSpec::Episodes { first: 3 };
        let (s, o) = (summarise(&x, spec, 1000, 7), summarise(&y, spec, 1000, 7));
        let c = crate::compare::compare(&s, &o, 1000, 7);
        let md = markdown(&Summary {
            inputs: vec!["runs/x".into()],
            smooth: 10,
            bootstrap_resamples: 1000,
            seed: 7,
            confidence: 0.95,
            band: "ci95".into(),
            band_method: "t".into(),
            interval_method: "bootstrap".into(),
            early_episodes: Some(3),
            window: ReportWindow::new(spec, &[0, 0]),
            sesoi: None,
            baseline: None,
            verdict_method: verdict_method(None),
            learning_method: learning_method(),
            comparison_method: comparison_method(1000),
            figures: vec!["f.png".into()],
            warnings: vec![],
            agents: vec![s.clone(), o],
            comparisons: vec![c.clone()],
        });
        let row = format!(
            "| x/a | 2 | 11 | 5.50 [{:.2}, {:.2}] | 9.75 [{:.2}, {:.2}] | — | 7.50 [{:.2}, {:.2}] |",
            s.early_return.lo,
            s.early_return.hi,
            s.final_return.lo,
            s.final_return.hi,
            s.auc.lo,
            s.auc.hi
        );
        assert!(md.contains(&row), "{row}\n{md}");
        assert!(md.contains("| x/a | 220 | 440 | 4.40 | 50.0 | 100.0 | decisions × 2 (ActionRepeat in run.ron) | 50.0 % (100 decisions/s, 200 frames/s) | — | 20.0 % (250 decisions/s, 500 frames/s) | 30.0 % (167 decisions/s, 333 frames/s) |"), "{md}");
        assert!(
            md.contains(&format!(
                "| x/a − y/a | paired by seed (2) | {:.2} [{:.2}, {:.2}] | {:.4} |",
                c.early_return.difference,
                c.early_return.lo,
                c.early_return.hi,
                c.early_return.p_value
            )),
            "{md}"
        );
        assert!(
            md.contains("![f.png](f.png)")
                && md.contains("- `runs/x`")
                && md.contains("`d` (seed 1)"),
            "{md}"
        );
    }
}
