//! Greedy evaluation of a Train stage's agent on fixed seeds (`eval.csv`).

use super::checkpoint::Progressed;
use super::pipeline::Pipeline;
use crate::scenario::{Eval, Scenario, TrainStage};
use anyhow::Result;
use rlrt_core::metrics::MetricsTable;
use rlrt_core::BuildContext;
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

/// A Train stage's evaluation: its settings, its own env and `eval.csv`.
pub(super) struct Evaluation<'t> {
    eval: &'t Eval,
    pipeline: Pipeline,
    table: MetricsTable,
}

impl<'t> Evaluation<'t> {
    /// The evaluation of stage `t`, if it has one: an env of its own (so that evaluating never
    /// moves the training env's streams) and `eval.csv` opened for appending.
    pub fn open(
        scenario: &Scenario,
        t: &'t TrainStage,
        ctx: &BuildContext<'_>,
    ) -> Result<Option<Evaluation<'t>>> {
        let Some(eval) = &t.eval else {
            return Ok(None);
        };
        Ok(Some(Evaluation {
            eval,
            pipeline: Pipeline::build(scenario.env_of(&t.env), &t.view, ctx)?,
            table: MetricsTable::open(&ctx.stage_dir.join("eval.csv"), &EVAL_COLUMNS)?,
        }))
    }

    /// `true` when the episode that brought the stage to `at` is followed by a periodic
    /// evaluation (`every_episodes`).
    fn periodic_at(&self, at: &Progressed) -> bool {
        self.eval.every_episodes > 0 && at.episodes.is_multiple_of(self.eval.every_episodes)
    }

    /// The periodic evaluation after a training episode, when one is due.
    pub fn after_episode(
        &mut self,
        agent: &mut dyn Agent,
        at: &Progressed,
        wall: f64,
    ) -> Result<()> {
        if self.periodic_at(at) {
            self.run(agent, at, wall)?;
        }
        Ok(())
    }

    /// The evaluation after the budget is spent, unless the last episode's periodic one was it
    /// or `at` says it was written before a kill; marks it done in `at`.
    pub fn after_budget(
        &mut self,
        agent: &mut dyn Agent,
        at: &mut Progressed,
        wall: f64,
    ) -> Result<()> {
        if !self.periodic_at(at) && !at.final_eval_done {
            self.run(agent, at, wall)?;
        }
        at.final_eval_done = true;
        Ok(())
    }

    /// Evaluates `agent` at `at` into `eval.csv`.
    fn run(&mut self, agent: &mut dyn Agent, at: &Progressed, wall: f64) -> Result<()> {
        evaluate(
            self.eval,
            &mut self.pipeline,
            agent,
            at,
            wall,
            &mut self.table,
        )
    }
}

/// Runs `e.episodes` greedy episodes on seeds `e.first_seed..` and appends their summary to `csv`.
fn evaluate(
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
    // The sample standard deviation (divisor n − 1, as the report's); empty for one episode.
    let std = (returns.len() >= 2)
        .then(|| (returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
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
