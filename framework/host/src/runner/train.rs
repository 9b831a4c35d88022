//! `Train` stages: the episode loop, with evaluation and checkpoints between episodes.

use super::budget::{Limit, Stop};
use super::checkpoint::{self, Progressed};
use super::episodes::{EpisodeRecord, EpisodeTable};
use super::evaluate::{evaluate, EVAL_COLUMNS};
use super::pipeline::{build_agent, Pipeline};
use super::{RunOptions, StageStatus};
use crate::scenario::{Scenario, TrainStage};
use crate::seed;
use anyhow::{bail, Context, Result};
use rlrt_core::metrics::MetricsTable;
use rlrt_core::{ActMode, Agent, BuildContext, ShapeInput, Shaper, ShaperContext, Transition};
use std::sync::atomic::Ordering;
use std::time::Instant;

/// Runs Train stage `t` until its budget is spent or a stop is requested, continuing from its
/// checkpoint when there is one.
pub(super) fn train(
    scenario: &Scenario,
    t: &TrainStage,
    ctx: &BuildContext<'_>,
    opts: &RunOptions<'_>,
) -> Result<StageStatus> {
    let dir = ctx.stage_dir;
    let resumed = checkpoint::restore(dir, opts.accept_unverified)?;
    let mut pipeline = Pipeline::build(scenario.env_of(&t.env), &t.view, ctx)?;
    let mut agent = build_agent(t, &pipeline, ctx)?;
    let mut shaper = match &t.shaper {
        Some(s) => {
            let sctx = ShaperContext {
                observation_space: &pipeline.env_space,
                agent_gamma: t.agent.gamma(),
                build: *ctx,
            };
            Some(
                s.build(&sctx)
                    .with_context(|| format!("building shaper `{}`", s.name))?,
            )
        }
        None => None,
    };
    let mut evaluation = match &t.eval {
        Some(e) => Some((
            e,
            Pipeline::build(scenario.env_of(&t.env), &t.view, ctx)?,
            MetricsTable::open(&dir.join("eval.csv"), &EVAL_COLUMNS)?,
        )),
        None => None,
    };
    let mut episodes = EpisodeTable::open(dir, agent.metric_columns())?;
    let mut at = match resumed {
        Some(at) => {
            let ckpt = checkpoint::dir(dir);
            agent
                .load(&ckpt.join("agent"))
                .with_context(|| format!("resuming from {}", ckpt.display()))?;
            tracing::info!(stage = %t.name, episodes = at.episodes, "resumed from checkpoint");
            at
        }
        None => Progressed::default(),
    };

    let limit = Limit::resolve(&t.budget, ctx)?;
    let (total, unit) = limit.total();
    opts.events
        .stage_started(&t.name, "train", Some(total), unit);
    let (started, offset) = (Instant::now(), at.wall_time_s);
    let elapsed = || offset + started.elapsed().as_secs_f64();
    let mut recent: std::collections::VecDeque<f64> = Default::default();

    let stopped = loop {
        if let Some(stop) = limit.reached(at.episodes, at.env_steps, elapsed()) {
            break stop;
        }
        if opts.stop.load(Ordering::SeqCst) {
            break Stop::Interrupted;
        }
        let ep = run_episode(
            &mut pipeline,
            agent.as_mut(),
            shaper.as_deref_mut(),
            seed::episode_seed(ctx.seed, at.episodes),
            limit.steps_left(at.env_steps),
        )
        .with_context(|| {
            format!(
                "stage `{}`, episode {} (env step {}); the rows of the episodes before it are in {}",
                t.name,
                at.episodes,
                at.env_steps,
                episodes.path().display()
            )
        })?;
        at.episodes += 1;
        at.env_steps += ep.length;
        episodes.append(&at, elapsed(), &ep, &agent.state_metrics())?;

        recent.push_back(ep.ret);
        if recent.len() > 20 {
            recent.pop_front();
        }
        let avg = recent.iter().sum::<f64>() / recent.len() as f64;
        opts.events.progress(
            &t.name,
            limit.position(at.episodes, at.env_steps, elapsed()),
            &format!(
                "return {:.1} (mean of last {} {avg:.1}), {:.0} steps/s",
                ep.ret,
                recent.len(),
                ep.length as f64 / ep.wall_time_s.max(1e-9)
            ),
        );

        if let Some((e, p, csv)) = evaluation.as_mut() {
            if e.every_episodes > 0 && at.episodes.is_multiple_of(e.every_episodes) {
                evaluate(e, p, agent.as_mut(), &at, elapsed(), csv)?;
            }
        }
        at.wall_time_s = elapsed();
        if t.checkpoint_every > 0 && at.episodes.is_multiple_of(t.checkpoint_every) {
            checkpoint::save(dir, agent.as_ref(), &at)?;
        }
    };
    // The final evaluation, unless the last episode's periodic one was it or a checkpoint says
    // it was written before a kill.
    if let (Some((e, p, csv)), Stop::Budget(_)) = (evaluation.as_mut(), &stopped) {
        let periodic = e.every_episodes > 0 && at.episodes.is_multiple_of(e.every_episodes);
        if !periodic && !at.final_eval_done {
            evaluate(e, p, agent.as_mut(), &at, elapsed(), csv)?;
        }
        at.final_eval_done = true;
    }
    at.wall_time_s = elapsed();
    checkpoint::save(dir, agent.as_ref(), &at)?;
    Ok(StageStatus {
        stage: t.name.clone(),
        completed: stopped != Stop::Interrupted,
        stopped: stopped.to_string(),
        episodes: at.episodes,
        env_steps: at.env_steps,
        wall_time_s: at.wall_time_s,
    })
}

/// One training episode from a reset with `seed`: per decision the agent acts, the env steps,
/// the shaper adds `F`, the agent observes `r + F` and learns. Under a step budget, the episode
/// is cut (truncated, so the agent bootstraps) after `steps_left` decisions.
fn run_episode(
    pipeline: &mut Pipeline,
    agent: &mut dyn Agent,
    mut shaper: Option<&mut (dyn Shaper + '_)>,
    seed: u64,
    steps_left: Option<u64>,
) -> Result<EpisodeRecord> {
    let episode_start = Instant::now();
    let (mut raw, mut obs) = pipeline.reset(seed)?;
    agent.begin_episode(&obs)?;
    if let Some(s) = shaper.as_mut() {
        s.begin_episode(&raw)?;
    }
    let mut ep = EpisodeRecord {
        shaped_ret: shaper.as_ref().map(|_| 0.0),
        ..Default::default()
    };
    loop {
        let t0 = Instant::now();
        let action = agent.act(&obs, ActMode::Explore)?;
        let t1 = Instant::now();
        let (step, next_obs) = pipeline.step(&action)?;
        let t2 = Instant::now();
        let f = match shaper.as_mut() {
            Some(s) => s.shape(&ShapeInput::of(&raw, &action, &step))?,
            None => 0.0,
        };
        let t3 = Instant::now();
        if !step.reward.is_finite() || !f.is_finite() {
            bail!(
                "non-finite reward at step {}: env reward {}, shaping {f}",
                ep.length,
                step.reward
            );
        }
        let budget_cut = steps_left.is_some_and(|n| ep.length + 1 >= n);
        let truncated = step.truncated || (budget_cut && !step.terminated);
        agent.observe(&Transition {
            obs: &obs,
            action: &action,
            reward: step.reward,
            shaped_reward: step.reward + f,
            next_obs: &next_obs,
            terminated: step.terminated,
            truncated,
        })?;
        if let Some(m) = agent.learn()? {
            if let Some((name, v)) = m.iter().find(|(_, v)| !v.is_finite()) {
                bail!(
                    "training diverged: {name} is {v} at step {}; lower the learning rate or enable gradient clipping",
                    ep.length
                );
            }
            ep.updates.push(m);
        }
        let t4 = Instant::now();
        ep.env_time_s += (t2 - t1).as_secs_f64();
        ep.shaper_time_s += (t3 - t2).as_secs_f64();
        ep.agent_time_s += (t1 - t0 + (t4 - t3)).as_secs_f64();
        ep.ret += step.reward;
        if let Some(s) = ep.shaped_ret.as_mut() {
            *s += step.reward + f;
        }
        ep.length += 1;
        ep.frames += step.frames();
        raw = step.obs;
        obs = next_obs;
        if step.terminated || truncated {
            break;
        }
    }
    ep.wall_time_s = episode_start.elapsed().as_secs_f64();
    Ok(ep)
}
