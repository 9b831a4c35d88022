//! `Train` stages: the episode loop, with evaluation and checkpoints between episodes.

use super::budget::{Limit, Stop};
use super::checkpoint::{self, Progressed};
use super::episodes::{EpisodeRecord, EpisodeTable, RecentReturns};
use super::evaluate::Evaluation;
use super::pipeline::{build_agent, build_shaper, Pipeline};
use super::tensorboard::Board;
use super::{RunOptions, StageStatus};
use crate::scenario::{Scenario, TrainStage};
use crate::seed;
use anyhow::{bail, Context, Result};
use rlrt_core::{ActMode, Agent, BuildContext, ShapeInput, Shaper, Transition};
use std::path::Path;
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
    let mut shaper = build_shaper(t, &pipeline, ctx)?;
    let mut evaluation = Evaluation::open(scenario, t, ctx)?;
    let mut episodes = EpisodeTable::open(dir, agent.metric_columns())?;
    let mut at = match resumed {
        Some(at) => resume(agent.as_mut(), dir, &t.name, at)?,
        None => Progressed::default(),
    };
    let mut board = Board::open(dir, &at)?;
    let limit = Limit::resolve(&t.budget, ctx)?;
    let (total, unit) = limit.total();
    opts.events
        .stage_started(&t.name, "train", Some(total), unit);
    let (started, offset) = (Instant::now(), at.wall_time_s);
    let elapsed = || offset + started.elapsed().as_secs_f64();
    let mut recent = RecentReturns::default();

    let stopped = loop {
        if let Some(stop) = limit.reached(at.episodes, at.env_steps, elapsed()) {
            break stop;
        }
        if opts.stop.load(Ordering::SeqCst) {
            break Stop::Interrupted;
        }
        let seed = seed::episode_seed(ctx.seed, at.episodes);
        let steps_left = limit.steps_left(at.env_steps);
        let ep = run_episode(
            &mut pipeline,
            agent.as_mut(),
            shaper.as_deref_mut(),
            seed,
            steps_left,
        )
        .with_context(|| episode_failed(&t.name, &at, episodes.path()))?;
        at.episodes += 1;
        at.env_steps += ep.length;
        episodes.append(&at, elapsed(), &ep, &agent.state_metrics())?;
        let position = limit.position(at.episodes, at.env_steps, elapsed());
        let text = recent.after(&ep, agent.progress_note());
        opts.events.progress(&t.name, position, &text);
        if let Some(e) = evaluation.as_mut() {
            e.after_episode(agent.as_mut(), &at, elapsed())?;
        }
        board.sync()?;
        at.wall_time_s = elapsed();
        if t.checkpoint_every > 0 && at.episodes.is_multiple_of(t.checkpoint_every) {
            checkpoint::save(dir, agent.as_ref(), &at)?;
        }
    };
    if let (Some(e), Stop::Budget(_)) = (evaluation.as_mut(), &stopped) {
        e.after_budget(agent.as_mut(), &mut at, elapsed())?;
        board.sync()?;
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

/// The context of an error in episode `at.episodes` of stage `stage`: where it happened, and
/// that the episodes before it are kept in `table`.
fn episode_failed(stage: &str, at: &Progressed, table: &Path) -> String {
    format!(
        "stage `{stage}`, episode {} (env step {}); the rows of the episodes before it are in {}",
        at.episodes,
        at.env_steps,
        table.display()
    )
}

/// Loads the agent of stage `stage` from the checkpoint in `dir` that `restore` found at `at`.
fn resume(agent: &mut dyn Agent, dir: &Path, stage: &str, at: Progressed) -> Result<Progressed> {
    let ckpt = checkpoint::dir(dir);
    agent
        .load(&ckpt.join("agent"))
        .with_context(|| format!("resuming from {}", ckpt.display()))?;
    tracing::info!(stage, episodes = at.episodes, "resumed from checkpoint");
    Ok(at)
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
        let mut lap = Laps::start();
        let action = agent.act(&obs, ActMode::Explore)?;
        lap.add_to(&mut ep.agent_time_s);
        let (step, next_obs) = pipeline.step(&action)?;
        lap.add_to(&mut ep.env_time_s);
        let f = match shaper.as_mut() {
            Some(s) => s.shape(&ShapeInput::of(&raw, &action, &step))?,
            None => 0.0,
        };
        lap.add_to(&mut ep.shaper_time_s);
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
        lap.add_to(&mut ep.agent_time_s);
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

/// A stopwatch that splits one decision's time between the components: each
/// [`add_to`](Laps::add_to) adds the seconds since the previous lap to a component's total.
struct Laps {
    last: Instant,
}

impl Laps {
    /// Starts timing.
    fn start() -> Laps {
        Laps {
            last: Instant::now(),
        }
    }

    /// Adds the seconds since the previous lap (or the start) to `total`.
    fn add_to(&mut self, total: &mut f64) {
        let now = Instant::now();
        *total += (now - self.last).as_secs_f64();
        self.last = now;
    }
}
