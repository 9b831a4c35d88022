//! `Train` stages: the episode loop, with evaluation and checkpoints between episodes.

use super::budget::{Limit, Stop};
use super::checkpoint::{self, Progressed};
use super::episodes::{EpisodeRecord, EpisodeTable, RecentReturns};
use super::evaluate::Evaluation;
use super::pipeline::{build_agent, build_shaper, Pipeline};
use super::tensorboard::Board;
use super::workers::{self, Workers};
use super::{RunOptions, StageStatus};
use crate::scenario::{Scenario, TrainStage};
use crate::seed;
use anyhow::{bail, Context, Result};
use rlrt_core::{
    ActMode, Action, Agent, BuildContext, EpisodePlayer, Metrics, Obs, ShapeInput, Shaper,
    Transition,
};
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
    let mut pool = start_workers(scenario, t, ctx, agent.as_ref(), shaper.is_some())?;

    let stopped = loop {
        if let Some(stop) = limit.reached(at.episodes, at.env_steps, elapsed()) {
            break stop;
        }
        if opts.stop.load(Ordering::SeqCst) {
            break Stop::Interrupted;
        }
        let ep = next_episode(
            pool.as_mut(),
            &mut pipeline,
            agent.as_mut(),
            shaper.as_deref_mut(),
            &at,
            &limit,
            ctx.seed,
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
    drop(pool);
    if let (Some(e), Stop::Budget(_)) = (evaluation.as_mut(), &stopped) {
        e.after_budget(agent.as_mut(), &mut at, elapsed())?;
        board.sync()?;
    }
    at.wall_time_s = elapsed();
    checkpoint::save(dir, agent.as_ref(), &at)?;
    Ok(status(&t.name, &stopped, &at))
}

/// The `status.json` of Train stage `stage`, stopped by `stopped` at `at`.
fn status(stage: &str, stopped: &Stop, at: &Progressed) -> StageStatus {
    StageStatus {
        stage: stage.to_string(),
        completed: *stopped != Stop::Interrupted,
        stopped: stopped.to_string(),
        episodes: at.episodes,
        env_steps: at.env_steps,
        wall_time_s: at.wall_time_s,
    }
}

/// The next training episode (number `at.episodes`): the one a worker of `pool` played,
/// committed to the agent, or else played here. A played episode that the step budget cuts
/// shorter is played again here, cut where the budget cuts it, and the episodes handed out after
/// it are dropped.
fn next_episode(
    mut pool: Option<&mut Workers>,
    pipeline: &mut Pipeline,
    agent: &mut dyn Agent,
    shaper: Option<&mut (dyn Shaper + '_)>,
    at: &Progressed,
    limit: &Limit,
    stage_seed: u64,
) -> Result<EpisodeRecord> {
    let steps_left = limit.steps_left(at.env_steps);
    let played = match pool.as_deref_mut() {
        Some(pool) => pool.next(
            agent,
            at.episodes,
            limit.episodes_left(at.episodes),
            stage_seed,
            steps_left,
        )?,
        None => None,
    };
    match played {
        // Played to its end within the decisions left: commit it.
        Some(p) if steps_left.is_none_or(|n| p.record.length <= n) => {
            agent.commit_played(&p.outcome)?;
            Ok(p.record)
        }
        other => {
            if let (Some(_), Some(pool)) = (other, pool) {
                pool.discard();
            }
            let seed = seed::episode_seed(stage_seed, at.episodes);
            run_episode(pipeline, agent, shaper, seed, steps_left, &|| false)
        }
    }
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

/// The worker threads that play the agent's episodes, when it asks for more than one
/// ([`Agent::workers`]): one pipeline of the stage's env and view each. A stage with a shaper
/// plays its episodes in the runner's thread (a shaper is one object, called in episode order).
fn start_workers(
    scenario: &Scenario,
    t: &TrainStage,
    ctx: &BuildContext<'_>,
    agent: &dyn Agent,
    shaped: bool,
) -> Result<Option<Workers>> {
    let workers = agent.workers();
    if workers <= 1 {
        return Ok(None);
    }
    if shaped {
        tracing::warn!(
            stage = %t.name,
            workers,
            "the stage has a shaper: its episodes are played one at a time in the runner's thread"
        );
        return Ok(None);
    }
    let pipelines = (0..workers)
        .map(|_| Pipeline::build(scenario.env_of(&t.env), &t.view, ctx))
        .collect::<Result<Vec<_>>>()
        .with_context(|| format!("stage `{}`: building the envs of {workers} workers", t.name))?;
    tracing::info!(stage = %t.name, workers, "training episodes played on worker threads");
    workers::start(pipelines)
        .with_context(|| format!("stage `{}`", t.name))
        .map(Some)
}

/// What plays a training episode: the agent itself, or one of its [`EpisodePlayer`]s.
pub(super) trait Plays {
    /// The episode starts with `obs`.
    fn begin(&mut self, obs: &Obs) -> Result<()>;
    /// The exploration policy's action.
    fn act(&mut self, obs: &Obs) -> Result<Action>;
    /// A transition of the episode.
    fn observe(&mut self, t: &Transition<'_>) -> Result<()>;
    /// The updates that are due.
    fn learn(&mut self) -> Result<Option<Metrics>>;
}

impl Plays for dyn Agent + '_ {
    fn begin(&mut self, obs: &Obs) -> Result<()> {
        self.begin_episode(obs)
    }
    fn act(&mut self, obs: &Obs) -> Result<Action> {
        Agent::act(self, obs, ActMode::Explore)
    }
    fn observe(&mut self, t: &Transition<'_>) -> Result<()> {
        Agent::observe(self, t)
    }
    fn learn(&mut self) -> Result<Option<Metrics>> {
        Agent::learn(self)
    }
}

impl Plays for dyn EpisodePlayer + '_ {
    fn begin(&mut self, obs: &Obs) -> Result<()> {
        EpisodePlayer::begin(self, obs)
    }
    fn act(&mut self, obs: &Obs) -> Result<Action> {
        EpisodePlayer::act(self, obs)
    }
    fn observe(&mut self, t: &Transition<'_>) -> Result<()> {
        EpisodePlayer::observe(self, t)
    }
    fn learn(&mut self) -> Result<Option<Metrics>> {
        Ok(None)
    }
}

/// One training episode from a reset with `seed`: per decision the agent acts, the env steps,
/// the shaper adds `F`, the agent observes `r + F` and learns. Under a step budget, the episode
/// is cut (truncated, so the agent bootstraps) after `steps_left` decisions. `cancelled` is asked
/// before every decision; once it says yes the episode ends with an error.
pub(super) fn run_episode<P: Plays + ?Sized>(
    pipeline: &mut Pipeline,
    agent: &mut P,
    mut shaper: Option<&mut (dyn Shaper + '_)>,
    seed: u64,
    steps_left: Option<u64>,
    cancelled: &dyn Fn() -> bool,
) -> Result<EpisodeRecord> {
    let episode_start = Instant::now();
    let (mut raw, mut obs) = pipeline.reset(seed)?;
    agent.begin(&obs)?;
    if let Some(s) = shaper.as_mut() {
        s.begin_episode(&raw)?;
    }
    let mut ep = EpisodeRecord {
        shaped_ret: shaper.as_ref().map(|_| 0.0),
        ..Default::default()
    };
    loop {
        if cancelled() {
            bail!("the episode was cancelled");
        }
        let mut lap = Laps::start();
        let action = agent.act(&obs)?;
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
