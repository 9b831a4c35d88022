//! Running a scenario's stages into a run directory.
//!
//! Each `Train` stage writes `episodes.csv` (one row per episode, flushed as it happens),
//! `eval.csv` (greedy evaluations), `checkpoint/` (the agent's full state and the runner's
//! counters, replaced atomically) and `status.json` (why it stopped). A stage with a
//! `status.json` saying it completed is skipped on resume; an unfinished one continues from its
//! checkpoint, with its tables truncated to the checkpoint's row counts.

use crate::cache::Cache;
use crate::scenario::{
    Budget, CollectPolicy, CollectStage, Eval, FitStage, Scenario, Stage, TrainStage,
};
use crate::seed;
use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rlrt_core::context::NoProgress;
use rlrt_core::dataset;
use rlrt_core::metrics::MetricsTable;
use rlrt_core::wrappers::ObservationTransform;
use rlrt_core::{
    ActMode, Action, Agent, AgentContext, Artifacts, BuildContext, Env, FitContext, Metrics, Obs,
    Progress, ShapeInput, ShaperContext, Space, Transition,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Columns of `episodes.csv`.
/// `env_steps` and `length` count the agent's decisions; `frames` counts the env frames of the
/// episode (decisions × action repeat, fewer when the episode ends inside a repeat).
/// `env_time_s`, `shaper_time_s` and `agent_time_s` split the episode's wall time by component:
/// env stepping (with the agent's view), the shaper, and the agent (acting, observing, learning).
pub const EPISODE_COLUMNS: [&str; 14] = [
    "episode",
    "env_steps",
    "wall_time_s",
    "return",
    "length",
    "shaped_return",
    "loss",
    "epsilon",
    "mean_q",
    "steps_per_s",
    "env_time_s",
    "shaper_time_s",
    "agent_time_s",
    "frames",
];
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

/// What the runner reports while it works (the CLI draws progress bars from it).
pub trait Events: Sync {
    /// A stage starts; `total` is its budget in its own unit, if known.
    fn stage_started(&self, _stage: &str, _kind: &str, _total: Option<u64>, _unit: &str) {}
    /// Progress within the stage.
    fn progress(&self, _stage: &str, _done: u64, _message: &str) {}
    /// A stage ended.
    fn stage_finished(&self, _stage: &str, _summary: &str) {}
}

/// Events that go nowhere.
pub struct Silent;
impl Events for Silent {}

/// Runner options.
pub struct RunOptions<'a> {
    /// Set to stop after the current episode, with a checkpoint.
    pub stop: &'a AtomicBool,
    /// Progress reporting.
    pub events: &'a dyn Events,
    /// The artifact cache (with `--fresh`, one that only stores).
    pub cache: Option<&'a Cache>,
}

/// Why a stage stopped.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StageStatus {
    /// Stage name.
    pub stage: String,
    /// `true` when the stage reached its budget (or finished its work).
    pub completed: bool,
    /// Why it stopped, in words.
    pub stopped: String,
    /// Training episodes done.
    pub episodes: u64,
    /// Env steps done.
    pub env_steps: u64,
    /// Wall time spent in the stage, seconds.
    pub wall_time_s: f64,
}

/// Why a `Train` stage's loop ended (`status.json`'s `stopped` is its text).
#[derive(Debug, Clone, PartialEq)]
enum Stop {
    /// The budget is spent; the text says which (`4000 env steps`).
    Budget(String),
    /// Ctrl-C (or another stop request): the stage continues on resume.
    Interrupted,
}

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stop::Budget(what) => write!(f, "budget reached: {what}"),
            Stop::Interrupted => f.write_str("interrupted"),
        }
    }
}

/// The runner's counters stored with each checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Progressed {
    episodes: u64,
    env_steps: u64,
    wall_time_s: f64,
    episode_rows: u64,
    eval_rows: u64,
    /// Data rows of every CSV table in the stage directory (the runner's and the components'
    /// own, e.g. `learn.csv`, `shaping.csv`) when the checkpoint was written.
    #[serde(default)]
    tables: std::collections::BTreeMap<String, u64>,
}

/// The data rows of every `*.csv` in `dir`.
fn table_rows(dir: &Path) -> Result<std::collections::BTreeMap<String, u64>> {
    let mut rows = std::collections::BTreeMap::new();
    for e in std::fs::read_dir(dir)?.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.ends_with(".csv") {
            let text = std::fs::read_to_string(e.path())?;
            rows.insert(name, text.lines().count().saturating_sub(1) as u64);
        }
    }
    Ok(rows)
}

/// Cuts every table recorded in a checkpoint back to its recorded rows (before any component
/// opens them), so a resumed stage has no duplicated rows.
fn truncate_tables(dir: &Path, tables: &std::collections::BTreeMap<String, u64>) -> Result<()> {
    for (name, rows) in tables {
        let path = dir.join(name);
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue;
        };
        let kept: Vec<&str> = text.lines().take(*rows as usize + 1).collect();
        crate::rundir::write_atomic(&path, (kept.join("\n") + "\n").as_bytes())?;
    }
    Ok(())
}

/// Runs every stage of one repetition of `scenario` (seeded `seed`) into `dir`.
pub fn run_repetition(
    scenario: &Scenario,
    seed: u64,
    dir: &Path,
    opts: &RunOptions<'_>,
) -> Result<Vec<StageStatus>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let artifacts = RunArtifacts {
        scenario,
        dir: dir.to_path_buf(),
        seed,
    };
    let mut statuses = Vec::new();
    for (index, stage) in scenario.stages.iter().enumerate() {
        let stage_dir = dir.join(stage.name());
        if let Some(done) = read_status(&stage_dir)?.filter(|s| s.completed) {
            tracing::info!(stage = stage.name(), "already completed, skipped");
            statuses.push(done);
            continue;
        }
        let key = match opts.cache {
            Some(cache) => Some(cache.key(scenario, seed, index)?),
            None => None,
        };
        if let (Some(cache), Some(key)) = (opts.cache, &key) {
            if cache.restore(key, &stage_dir)? {
                let status = read_status(&stage_dir)?.context("cache entry without status")?;
                let msg = format!(
                    "reused from the cache ({})",
                    cache.root().join(key).display()
                );
                tracing::info!("stage `{}`: {msg}", stage.name());
                opts.events.stage_finished(stage.name(), &msg);
                statuses.push(StageStatus {
                    stopped: format!("{} — {msg}", status.stopped),
                    ..status
                });
                continue;
            }
        }
        std::fs::create_dir_all(&stage_dir)
            .with_context(|| format!("creating {}", stage_dir.display()))?;
        let progress = StageProgress {
            events: opts.events,
            stage: stage.name(),
        };
        let ctx = BuildContext {
            seed: seed::stage_seed(seed, index),
            stage_dir: &stage_dir,
            artifacts: &artifacts,
            progress: &progress,
        };
        let status = match stage {
            Stage::Train(t) => train(scenario, t, &ctx, opts)?,
            Stage::Collect(c) => collect(scenario, c, &ctx, opts)?,
            Stage::Fit(f) => fit(f, &ctx, opts)?,
        };
        crate::rundir::write_atomic(
            &stage_dir.join("status.json"),
            &serde_json::to_vec_pretty(&status)?,
        )?;
        opts.events.stage_finished(stage.name(), &status.stopped);
        if let (Some(cache), Some(key), true) = (opts.cache, &key, status.completed) {
            if let Err(e) = cache.store(key, &stage_dir) {
                tracing::warn!(
                    "could not store stage `{}` in the cache: {e:#}",
                    stage.name()
                );
            }
        }
        let completed = status.completed;
        statuses.push(status);
        if !completed {
            break;
        }
    }
    Ok(statuses)
}

fn read_status(stage_dir: &Path) -> Result<Option<StageStatus>> {
    let p = stage_dir.join("status.json");
    if !p.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&p)?;
    Ok(Some(
        serde_json::from_str(&text).with_context(|| format!("{} is damaged", p.display()))?,
    ))
}

/// Earlier stages' outputs of one repetition.
pub struct RunArtifacts<'a> {
    scenario: &'a Scenario,
    dir: PathBuf,
    seed: u64,
}

impl<'a> RunArtifacts<'a> {
    /// The stages of the repetition of `scenario` seeded `seed` that ran into `dir`.
    pub fn new(scenario: &'a Scenario, dir: &Path, seed: u64) -> Self {
        RunArtifacts {
            scenario,
            dir: dir.to_path_buf(),
            seed,
        }
    }

    fn stage(&self, name: &str) -> Result<(usize, &Stage)> {
        self.scenario
            .stages
            .iter()
            .enumerate()
            .find(|(_, s)| s.name() == name)
            .with_context(|| format!("no stage named `{name}` in this scenario"))
    }

    /// The build context of stage `index`, whose directory is `dir`.
    fn context<'c>(&'c self, index: usize, dir: &'c Path) -> BuildContext<'c> {
        BuildContext {
            seed: seed::stage_seed(self.seed, index),
            stage_dir: dir,
            artifacts: self,
            progress: &NoProgress,
        }
    }
}

impl Artifacts for RunArtifacts<'_> {
    fn stage_dir(&self, stage: &str) -> Result<PathBuf> {
        self.stage(stage)?;
        Ok(self.dir.join(stage))
    }

    fn abstraction(&self, stage: &str) -> Result<Box<dyn rlrt_core::Abstraction>> {
        let (index, Stage::Fit(fit)) = self.stage(stage)? else {
            bail!("stage `{stage}` is not a `Fit` stage")
        };
        let dir = self.dir.join(stage);
        let ctx = self.context(index, &dir);
        fit.model
            .load(&dir, &ctx)
            .with_context(|| format!("loading the abstraction fitted by stage `{stage}`"))
    }

    fn agent(&self, stage: &str) -> Result<Box<dyn Agent>> {
        let (index, Stage::Train(t)) = self.stage(stage)? else {
            bail!("stage `{stage}` is not a `Train` stage")
        };
        let dir = self.dir.join(stage);
        let ctx = self.context(index, &dir);
        let pipeline = Pipeline::build(self.scenario.env_of(&t.env), &t.view, &ctx)?;
        let mut agent = build_agent(t, &pipeline, &ctx)?;
        let ckpt = dir.join("checkpoint").join("agent");
        anyhow::ensure!(
            ckpt.exists(),
            "stage `{stage}` has no checkpoint at {}: run it first",
            ckpt.display()
        );
        agent.load(&ckpt).with_context(|| {
            format!(
                "loading the agent of stage `{stage}` from {}",
                ckpt.display()
            )
        })?;
        Ok(agent)
    }
}

/// The env as a stage sees it: the shared part (env + wrappers that change dynamics) and the
/// agent's private observation transforms.
pub struct Pipeline {
    /// The env, wrapped up to the last dynamics-changing wrapper.
    pub env: Box<dyn Env>,
    /// The agent's own view, applied to the shared env's observations.
    pub view: Vec<Box<dyn ObservationTransform>>,
    /// The shared env's observation space.
    pub env_space: Space,
    /// The agent's observation space.
    pub agent_space: Space,
}

impl Pipeline {
    /// Builds `env` with `view` wrappers.
    pub fn build(
        env: &rlrt_core::Component<dyn rlrt_core::EnvConfig>,
        view: &[rlrt_core::Component<dyn rlrt_core::WrapperConfig>],
        ctx: &BuildContext<'_>,
    ) -> Result<Pipeline> {
        let mut env = env
            .build(ctx)
            .with_context(|| format!("building env `{}`", env.name))?;
        let mut transforms = Vec::new();
        for w in view {
            match w.transform(ctx)? {
                Some(t) => transforms.push((w.name, t)),
                None => {
                    // A dynamics wrapper: transforms before it become part of the shared env.
                    for (name, t) in transforms.drain(..) {
                        env = Box::new(
                            rlrt_core::wrappers::TransformObservation::new(env, t)
                                .with_context(|| format!("wrapper `{name}`"))?,
                        );
                    }
                    env = w
                        .wrap(env, ctx)
                        .with_context(|| format!("wrapper `{}`", w.name))?;
                }
            }
        }
        let env_space = env.observation_space();
        let mut agent_space = env_space.clone();
        let mut view = Vec::new();
        for (name, t) in transforms {
            agent_space = t
                .output_space(&agent_space)
                .with_context(|| format!("wrapper `{name}`"))?;
            view.push(t);
        }
        Ok(Pipeline {
            env,
            view,
            env_space,
            agent_space,
        })
    }

    /// Resets the env; returns (env observation, agent observation).
    pub fn reset(&mut self, seed: u64) -> Result<(Obs, Obs)> {
        let (raw, _) = self.env.reset(Some(seed))?;
        let mut obs = raw.clone();
        for t in &mut self.view {
            obs = t.reset(obs)?;
        }
        Ok((raw, obs))
    }

    /// Steps the env; returns the step (with the env observation) and the agent observation.
    pub fn step(&mut self, action: &Action) -> Result<(rlrt_core::Step, Obs)> {
        let step = self.env.step(action)?;
        let mut obs = step.obs.clone();
        for t in &mut self.view {
            obs = t.step(obs)?;
        }
        Ok((step, obs))
    }
}

fn build_agent(t: &TrainStage, p: &Pipeline, ctx: &BuildContext<'_>) -> Result<Box<dyn Agent>> {
    let action_space = p.env.action_space();
    let actx = AgentContext {
        observation_space: &p.agent_space,
        action_space: &action_space,
        build: *ctx,
    };
    t.agent
        .build(&actx)
        .with_context(|| format!("building agent `{}`", t.agent.name))
}

struct StageProgress<'a> {
    events: &'a dyn Events,
    stage: &'a str,
}

impl Progress for StageProgress<'_> {
    fn set_length(&self, _len: u64) {}
    fn set_position(&self, pos: u64) {
        self.events.progress(self.stage, pos, "");
    }
    fn set_message(&self, msg: &str) {
        self.events.progress(self.stage, u64::MAX, msg);
    }
}

fn train(
    scenario: &Scenario,
    t: &TrainStage,
    ctx: &BuildContext<'_>,
    opts: &RunOptions<'_>,
) -> Result<StageStatus> {
    let (stage_seed, dir) = (ctx.seed, ctx.stage_dir);
    let ckpt = dir.join("checkpoint");
    let resumed: Option<Progressed> = match std::fs::read(ckpt.join("runner.json")) {
        Ok(bytes) => Some(
            serde_json::from_slice(&bytes)
                .with_context(|| format!("{} is damaged", ckpt.join("runner.json").display()))?,
        ),
        Err(_) => None,
    };
    match &resumed {
        Some(at) => truncate_tables(dir, &at.tables)?,
        // No checkpoint: the stage starts over, so rows of an earlier attempt are dropped.
        None => truncate_tables(dir, &table_rows(dir)?.into_keys().map(|k| (k, 0)).collect())?,
    }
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
    let eval = t.eval.clone();
    let mut eval_pipeline = match &eval {
        Some(_) => Some(Pipeline::build(scenario.env_of(&t.env), &t.view, ctx)?),
        None => None,
    };

    let mut episodes_csv = MetricsTable::open(&dir.join("episodes.csv"), &EPISODE_COLUMNS)?;
    let mut eval_csv = match &eval {
        Some(_) => Some(MetricsTable::open(&dir.join("eval.csv"), &EVAL_COLUMNS)?),
        None => None,
    };

    // Resume from the checkpoint, if there is one.
    let mut at = Progressed {
        episodes: 0,
        env_steps: 0,
        wall_time_s: 0.0,
        episode_rows: 0,
        eval_rows: 0,
        tables: Default::default(),
    };
    if let Some(saved) = resumed {
        at = saved;
        agent
            .load(&ckpt.join("agent"))
            .with_context(|| format!("resuming from {}", ckpt.display()))?;
        episodes_csv.truncate_to(at.episode_rows)?;
        if let Some(e) = eval_csv.as_mut() {
            e.truncate_to(at.eval_rows)?;
        }
        tracing::info!(stage = %t.name, episodes = at.episodes, "resumed from checkpoint");
    } else if episodes_csv.rows() > 0 {
        episodes_csv.truncate_to(0)?;
        if let Some(e) = eval_csv.as_mut() {
            e.truncate_to(0)?;
        }
    }

    let budget = resolve_budget(&t.budget, ctx)?;
    let (total, unit) = match budget {
        Budget::Episodes(n) => (Some(n), "episodes"),
        Budget::Steps(n) => (Some(n), "steps"),
        Budget::WallTime(s) => (Some(s.ceil() as u64), "s"),
        Budget::WallTimeOf(_) => unreachable!("resolved above"),
    };
    opts.events.stage_started(&t.name, "train", total, unit);
    let started = Instant::now();
    let offset = at.wall_time_s;
    let elapsed = |s: &Instant| offset + s.elapsed().as_secs_f64();
    let mut recent: std::collections::VecDeque<f64> = Default::default();

    let stopped = loop {
        match budget {
            Budget::Episodes(n) if at.episodes >= n => break Stop::Budget(format!("{n} episodes")),
            Budget::Steps(n) if at.env_steps >= n => break Stop::Budget(format!("{n} env steps")),
            Budget::WallTime(s) if elapsed(&started) >= s => {
                break Stop::Budget(format!("{s} s of wall time"))
            }
            _ => {}
        }
        if opts.stop.load(Ordering::SeqCst) {
            break Stop::Interrupted;
        }
        let ep_start = Instant::now();
        let (mut raw, mut obs) = pipeline.reset(seed::episode_seed(stage_seed, at.episodes))?;
        agent.begin_episode(&obs)?;
        if let Some(s) = shaper.as_mut() {
            s.begin_episode(&raw)?;
        }
        let (mut ret, mut shaped_ret, mut len, mut frames) = (0.0, 0.0, 0u64, 0u64);
        let mut learned: Vec<Metrics> = Vec::new();
        let (mut env_time, mut shaper_time, mut agent_time) = (0.0, 0.0, 0.0);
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
            let budget_cut = matches!(budget, Budget::Steps(n) if at.env_steps + 1 >= n);
            let truncated = step.truncated || (budget_cut && !step.terminated);
            if !step.reward.is_finite() || !f.is_finite() {
                bail!(
                    "non-finite reward at episode {} step {len}: env reward {}, shaping {f}",
                    at.episodes,
                    step.reward
                );
            }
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
                if let Some(loss) = m.get("loss").filter(|l| !l.is_finite()) {
                    bail!(
                        "training diverged: loss is {loss} at episode {} (env step {}); lower the learning rate or enable gradient clipping. \
                         Rows up to the previous episode are in {}",
                        at.episodes,
                        at.env_steps,
                        episodes_csv.path().display()
                    );
                }
                learned.push(m);
            }
            let t4 = Instant::now();
            env_time += (t2 - t1).as_secs_f64();
            shaper_time += (t3 - t2).as_secs_f64();
            agent_time += (t1 - t0 + (t4 - t3)).as_secs_f64();
            ret += step.reward;
            shaped_ret += step.reward + f;
            len += 1;
            frames += step.frames();
            at.env_steps += 1;
            raw = step.obs;
            obs = next_obs;
            if step.terminated || truncated {
                break;
            }
        }
        at.episodes += 1;
        let mean = |key: &str| -> Option<f64> {
            let v: Vec<f64> = learned.iter().filter_map(|m| m.get(key).copied()).collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        let state = agent.state_metrics();
        let sps = len as f64 / ep_start.elapsed().as_secs_f64().max(1e-9);
        episodes_csv.append(&[
            at.episodes.into(),
            at.env_steps.into(),
            elapsed(&started).into(),
            ret.into(),
            len.into(),
            (if shaper.is_some() {
                Some(shaped_ret)
            } else {
                None
            })
            .into(),
            mean("loss").into(),
            state.get("epsilon").copied().into(),
            mean("mean_q").into(),
            sps.into(),
            env_time.into(),
            shaper_time.into(),
            agent_time.into(),
            frames.into(),
        ])?;
        recent.push_back(ret);
        if recent.len() > 20 {
            recent.pop_front();
        }
        let avg = recent.iter().sum::<f64>() / recent.len() as f64;
        let done = match budget {
            Budget::Episodes(_) => at.episodes,
            Budget::Steps(_) => at.env_steps,
            Budget::WallTime(_) | Budget::WallTimeOf(_) => elapsed(&started) as u64,
        };
        opts.events.progress(
            &t.name,
            done,
            &format!(
                "return {ret:.1} (mean of last {} {avg:.1}), {sps:.0} steps/s",
                recent.len()
            ),
        );

        if let (Some(e), Some(p), Some(csv)) = (&eval, eval_pipeline.as_mut(), eval_csv.as_mut()) {
            if e.every_episodes > 0 && at.episodes.is_multiple_of(e.every_episodes) {
                evaluate(e, p, agent.as_mut(), &at, elapsed(&started), csv)?;
            }
        }
        at.wall_time_s = elapsed(&started);
        at.episode_rows = episodes_csv.rows();
        at.eval_rows = eval_csv.as_ref().map_or(0, |c| c.rows());
        if t.checkpoint_every > 0 && at.episodes.is_multiple_of(t.checkpoint_every) {
            checkpoint(&ckpt, agent.as_ref(), &at)?;
        }
    };
    // Final evaluation and checkpoint.
    if let (Some(e), Some(p), Some(csv)) = (&eval, eval_pipeline.as_mut(), eval_csv.as_mut()) {
        let last_done = e.every_episodes > 0 && at.episodes.is_multiple_of(e.every_episodes);
        if !last_done && stopped != Stop::Interrupted {
            evaluate(e, p, agent.as_mut(), &at, elapsed(&started), csv)?;
        }
    }
    at.wall_time_s = elapsed(&started);
    at.episode_rows = episodes_csv.rows();
    at.eval_rows = eval_csv.as_ref().map_or(0, |c| c.rows());
    checkpoint(&ckpt, agent.as_ref(), &at)?;
    Ok(StageStatus {
        stage: t.name.clone(),
        completed: stopped != Stop::Interrupted,
        stopped: stopped.to_string(),
        episodes: at.episodes,
        env_steps: at.env_steps,
        wall_time_s: at.wall_time_s,
    })
}

/// The budget with `WallTimeOf(stage)` replaced by that stage's wall time.
fn resolve_budget(budget: &Budget, ctx: &BuildContext<'_>) -> Result<Budget> {
    let Budget::WallTimeOf(other) = budget else {
        return Ok(budget.clone());
    };
    let path = ctx.artifacts.stage_dir(other)?.join("status.json");
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "WallTimeOf(\"{other}\"): reading {} (has stage `{other}` completed?)",
            path.display()
        )
    })?;
    let status: StageStatus = serde_json::from_str(&text)
        .with_context(|| format!("WallTimeOf(\"{other}\"): {} is damaged", path.display()))?;
    anyhow::ensure!(
        status.wall_time_s > 0.0,
        "WallTimeOf(\"{other}\"): stage `{other}` took no time ({})",
        path.display()
    );
    tracing::info!(stage = %other, seconds = status.wall_time_s, "wall-time budget taken from an earlier stage");
    Ok(Budget::WallTime(status.wall_time_s))
}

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

/// Writes the checkpoint into `<dir>.tmp`, then swaps it in, so a crash leaves the previous one.
fn checkpoint(dir: &Path, agent: &dyn Agent, at: &Progressed) -> Result<()> {
    let mut at = at.clone();
    at.tables = table_rows(dir.parent().unwrap_or(Path::new(".")))?;
    let tmp = dir.with_extension("tmp");
    let old = dir.with_extension("old");
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(tmp.join("agent"))?;
    agent
        .save(&tmp.join("agent"))
        .context("saving the agent's checkpoint")?;
    crate::rundir::write_atomic(&tmp.join("runner.json"), &serde_json::to_vec_pretty(&at)?)?;
    let _ = std::fs::remove_dir_all(&old);
    if dir.exists() {
        std::fs::rename(dir, &old)?;
    }
    std::fs::rename(&tmp, dir)?;
    let _ = std::fs::remove_dir_all(&old);
    Ok(())
}

fn collect(
    scenario: &Scenario,
    c: &CollectStage,
    ctx: &BuildContext<'_>,
    opts: &RunOptions<'_>,
) -> Result<StageStatus> {
    let (stage_seed, dir) = (ctx.seed, ctx.stage_dir);
    let mut p = Pipeline::build(scenario.env_of(&c.env), &c.view, ctx)?;
    let Some(n_actions) = p.env.action_space().discrete_n() else {
        bail!("stage `{}`: Collect needs a discrete action space", c.name)
    };
    opts.events
        .stage_started(&c.name, "collect", Some(c.steps), "frames");
    let started = Instant::now();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(stage_seed);
    let mut writer = dataset::Writer::create(&dir.join("frames.rlds"), &p.agent_space, c.steps)?;
    // Per frame: the action taken in it, the reward that followed, and 1 where an episode ended
    // after it (what sequence models such as an MDN-RNN need besides the frames).
    let mut steps_writer =
        dataset::Writer::create(&dir.join("steps.rlds"), &Space::vector(&[3]), c.steps)?;
    let (mut episodes, mut steps) = (0u64, 0u64);
    let (_, mut obs) = p.reset(seed::episode_seed(stage_seed, 0))?;
    let mut action = rng.gen_range(0..n_actions);
    while steps < c.steps {
        if opts.stop.load(Ordering::SeqCst) {
            bail!("interrupted while collecting; the partial dataset was discarded, run again to collect it");
        }
        writer.push(&obs)?;
        steps += 1;
        action = match c.policy {
            CollectPolicy::Random => rng.gen_range(0..n_actions),
            CollectPolicy::Sticky { mean_hold } => {
                if rng.gen::<f64>() < 1.0 / mean_hold.max(1.0) {
                    rng.gen_range(0..n_actions)
                } else {
                    action
                }
            }
        };
        let (step, next) = p.step(&Action::Discrete(action))?;
        let ended = step.terminated || step.truncated;
        steps_writer.push(&Obs::f32(
            &[3],
            vec![action as f32, step.reward as f32, ended as u8 as f32],
        ))?;
        obs = next;
        if ended {
            episodes += 1;
            obs = p.reset(seed::episode_seed(stage_seed, episodes))?.1;
        }
        if steps % 256 == 0 {
            opts.events.progress(&c.name, steps, "");
        }
    }
    writer.finish()?;
    steps_writer.finish()?;
    Ok(StageStatus {
        stage: c.name.clone(),
        completed: true,
        stopped: format!("collected {steps} frames over {} episodes", episodes + 1),
        episodes,
        env_steps: steps,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}

fn fit(f: &FitStage, ctx: &BuildContext<'_>, opts: &RunOptions<'_>) -> Result<StageStatus> {
    let artifacts = ctx.artifacts;
    let data = artifacts.stage_dir(&f.data)?.join("frames.rlds");
    anyhow::ensure!(
        data.exists(),
        "stage `{}`: no dataset at {} (is `{}` a Collect stage?)",
        f.name,
        data.display(),
        f.data
    );
    opts.events.stage_started(&f.name, "fit", None, "batches");
    let started = Instant::now();
    f.model
        .fit(&FitContext {
            dataset: &data,
            build: *ctx,
        })
        .with_context(|| format!("fitting `{}` in stage `{}`", f.model.name, f.name))?;
    Ok(StageStatus {
        stage: f.name.clone(),
        completed: true,
        stopped: "fitted".into(),
        episodes: 0,
        env_steps: 0,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}
