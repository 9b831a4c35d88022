//! Greedy evaluation of a Train stage's agent on fixed seeds (`eval.csv`).

use super::checkpoint::Progressed;
use super::pipeline::Pipeline;
use crate::scenario::Eval;
use anyhow::Result;
use rlrt_core::metrics::MetricsTable;
use rlrt_core::{ActMode, Agent};

/// Columns of `eval.csv`.
pub const EVAL_COLUMNS: [&str; 8] = [
    "episode",
    "env_steps",
    "wall_time_s",
    "mean_return",
    "std_return",
    "min_return",
    "max_return",
    "mean_length",
];

/// Runs `e.episodes` greedy episodes on seeds `e.first_seed..` and appends their summary to `csv`.
pub(super) fn evaluate(
    e: &Eval,
    p: &mut Pipeline,
    agent: &mut dyn Agent,
    at: &Progressed,
    wall: f64,
    csv: &mut MetricsTable,
) -> Result<()> {
    let mut returns = Vec::new();
    let mut lengths = Vec::new();
    for i in 0..e.episodes {
        let (_, mut obs) = p.reset(e.first_seed + i)?;
        agent.begin_eval_episode(&obs)?;
        let (mut ret, mut len) = (0.0, 0u64);
        loop {
            let a = agent.act(&obs, ActMode::Greedy)?;
            let (step, next) = p.step(&a)?;
            ret += step.reward;
            len += 1;
            obs = next;
            if step.terminated || step.truncated {
                break;
            }
        }
        returns.push(ret);
        lengths.push(len as f64);
    }
    let n = returns.len().max(1) as f64;
    let mean = returns.iter().sum::<f64>() / n;
    let std = (returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n).sqrt();
    let min = returns.iter().cloned().fold(f64::INFINITY, f64::min);
    let max = returns.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    csv.append(&[
        at.episodes.into(),
        at.env_steps.into(),
        wall.into(),
        mean.into(),
        std.into(),
        min.into(),
        max.into(),
        (lengths.iter().sum::<f64>() / n).into(),
    ])?;
    tracing::info!(episodes = at.episodes, mean_return = mean, "evaluation");
    Ok(())
}
