//! The figures of a report: training return vs episodes, decisions and wall time, greedy
//! evaluation return vs episodes (when a repetition has two evaluations or more), and each
//! shaped agent's Σ F / |return| per episode. Every agent has one colour on every figure: the
//! colour of its place among the report's agents.

use crate::agent_summary::AgentSummary;
use crate::agents::Agent;
use crate::curves::{self, AgentCurves, Band, BandKind};
use crate::plot::{self, Series};
use crate::shaping;
use anyhow::Result;
use std::path::Path;

/// Figure of mean training return vs episodes.
pub const FIG_EPISODES: &str = "return_vs_episodes.png";
/// Figure of mean training return vs wall time.
pub const FIG_WALL_TIME: &str = "return_vs_wall_time.png";
/// Figure of mean greedy-evaluation return vs episodes (only when evaluations exist).
pub const FIG_EVAL: &str = "eval_return_vs_episodes.png";
/// Figure of mean training return vs decisions (env steps), with each warm-up's end.
pub const FIG_DECISIONS: &str = "return_vs_decisions.png";

/// Draws the curves of `agents` into `out` (training returns smoothed over `smooth` episodes,
/// bands of `band`) and returns the figures' file names, in the order drawn.
pub fn draw_curves(
    agents: &[Agent],
    smooth: usize,
    band: BandKind,
    out: &Path,
) -> Result<Vec<String>> {
    let curves: Vec<AgentCurves> = agents
        .iter()
        .map(|a| curves::agent_curves(a, smooth, band))
        .collect();
    let mut figures = Vec::new();
    let by_episode = series(&curves, |c| &c.by_episode);
    draw(
        &out.join(FIG_EPISODES),
        "Training return vs episodes",
        ("episode", "return"),
        &by_episode,
        Some(smooth),
        true,
    )?;
    figures.push(FIG_EPISODES.to_string());
    let by_decisions = series(&curves, |c| &c.by_decisions);
    draw(
        &out.join(FIG_DECISIONS),
        "Training return vs decisions",
        ("decisions (env steps)", "return"),
        &by_decisions,
        Some(smooth),
        true,
    )?;
    figures.push(FIG_DECISIONS.to_string());
    let by_wall_time = series(&curves, |c| &c.by_wall_time);
    draw(
        &out.join(FIG_WALL_TIME),
        "Training return vs wall time",
        ("wall time (s)", "return"),
        &by_wall_time,
        Some(smooth),
        false,
    )?;
    figures.push(FIG_WALL_TIME.to_string());
    let evals = series(&curves, |c| &c.eval_by_episode);
    // A curve needs two evaluations; with only a final one per run, the summary has the numbers.
    if evals.iter().any(|s| s.band.x.len() >= 2) {
        draw(
            &out.join(FIG_EVAL),
            "Greedy evaluation return vs training episodes",
            ("training episode", "mean evaluation return"),
            &evals,
            None,
            true,
        )?;
        figures.push(FIG_EVAL.to_string());
    }
    Ok(figures)
}

/// Draws the Σ F / |return| per episode of every shaped agent of `agents` (`summaries` are
/// their numbers, in the same order) into `out`, bands of `band`, and returns the figures'
/// file names.
pub fn draw_shaping(
    agents: &[Agent],
    summaries: &[AgentSummary],
    band: BandKind,
    out: &Path,
) -> Result<Vec<String>> {
    let mut figures = Vec::new();
    for (i, (agent, s)) in agents.iter().zip(summaries).enumerate() {
        let Some(sh) = &s.shaping else { continue };
        let curve = shaping::ratio_curve(agent, band);
        let one = [Series {
            label: agent.label.clone(),
            band: &curve,
            color: plot::agent_color(i),
        }];
        draw(
            &out.join(&sh.figure),
            &format!("Shaping Σ F / |return| per episode: {}", agent.label),
            ("episode", "Σ F / |return|"),
            &one,
            None,
            true,
        )?;
        figures.push(sh.figure.clone());
    }
    Ok(figures)
}

/// The curve `pick` chooses of each agent that has one, in the agent's colour.
fn series(curves: &[AgentCurves], pick: fn(&AgentCurves) -> &Band) -> Vec<Series<'_>> {
    curves
        .iter()
        .enumerate()
        .filter(|(_, c)| !pick(c).is_empty())
        .map(|(i, c)| Series {
            label: c.name.clone(),
            band: pick(c),
            color: plot::agent_color(i),
        })
        .collect()
}

/// Draws `series` at `path` under `title` with the axes `(x, y)` and a subtitle saying the
/// smoothing (`None`: curves never smoothed); `x_counts` for a count axis.
fn draw(
    path: &Path,
    title: &str,
    (x_label, y_label): (&str, &str),
    series: &[Series<'_>],
    smoothing: Option<usize>,
    x_counts: bool,
) -> Result<()> {
    plot::line_chart(
        path,
        title,
        &plot::subtitle(series, smoothing),
        x_label,
        y_label,
        series,
        x_counts,
    )
}
