//! `Collect` stages: frames from a random (or sticky-random) policy, as a dataset.
//!
//! `frames.rlds` holds the agent-view observations. With `sequences: true` the stage also writes
//! `steps.rlds`: per frame the action taken in it, the reward that followed, and 1 where an
//! episode ended after it — what sequence models such as an MDN-RNN need besides the frames.
//!
//! Episode `i` is reset with [`seed::episode_seed`] of index `i` and draws its actions from a
//! stream of its own (the same seed, ChaCha stream 1), so an episode does not depend on the ones
//! before it. With `workers` above 1 a [`Pool`] records episodes ahead on worker threads, each
//! with its own env; the stage writes them in index order and cuts the last at `steps`, so the
//! dataset has the same bytes for every worker count.

use super::pipeline::Pipeline;
use super::pool::Pool;
use super::{RunOptions, StageStatus};
use crate::scenario::{CollectPolicy, CollectStage, Scenario};
use crate::seed;
use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rlrt_core::{dataset, Action, BuildContext, Obs, Space};
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Instant;

/// One recorded episode: its agent-view frames and, per frame, the action taken in it, the
/// reward that followed and 1 where the episode ended after it.
struct Recorded {
    frames: Vec<Obs>,
    steps: Vec<[f32; 3]>,
    /// The env ended the episode (rather than the frame cap, or a cancel, cutting it).
    ended: bool,
}

/// How a Collect stage's episodes are played: everything an episode depends on but its env.
#[derive(Clone, Copy)]
struct Recipe {
    policy: CollectPolicy,
    n_actions: usize,
    stage_seed: u64,
}

impl Recipe {
    /// Episode `episode`, cut after `cap` frames, or earlier when `cancelled` says so.
    fn record(
        &self,
        p: &mut Pipeline,
        episode: u64,
        cap: u64,
        cancelled: &dyn Fn() -> bool,
    ) -> Result<Recorded> {
        let seed = seed::episode_seed(self.stage_seed, episode);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(1);
        let (_, mut obs) = p.reset(seed)?;
        let mut out = Recorded {
            frames: Vec::new(),
            steps: Vec::new(),
            ended: false,
        };
        let mut action = rng.gen_range(0..self.n_actions);
        while (out.frames.len() as u64) < cap && !cancelled() {
            action = match self.policy {
                CollectPolicy::Random => rng.gen_range(0..self.n_actions),
                CollectPolicy::Sticky { mean_hold } => {
                    if rng.gen::<f64>() < 1.0 / mean_hold.max(1.0) {
                        rng.gen_range(0..self.n_actions)
                    } else {
                        action
                    }
                }
            };
            let (step, next) = p.step(&Action::Discrete(action))?;
            out.ended = step.terminated || step.truncated;
            out.frames.push(std::mem::replace(&mut obs, next));
            out.steps
                .push([action as f32, step.reward as f32, out.ended as u8 as f32]);
            if out.ended {
                break;
            }
        }
        Ok(out)
    }
}

/// Records `c.steps` frames into the stage's directory; interrupted (Ctrl-C), it removes what it
/// wrote and returns an uncompleted status.
pub(super) fn collect(
    scenario: &Scenario,
    c: &CollectStage,
    ctx: &BuildContext<'_>,
    opts: &RunOptions<'_>,
) -> Result<StageStatus> {
    let p = Pipeline::build(scenario.env_of(&c.env), &c.view, ctx)?;
    let Some(n_actions) = p.env.action_space().discrete_n() else {
        bail!("stage `{}`: Collect needs a discrete action space", c.name)
    };
    let recipe = Recipe {
        policy: c.policy,
        n_actions,
        stage_seed: ctx.seed,
    };
    opts.events
        .stage_started(&c.name, "collect", Some(c.steps), "frames");
    let started = Instant::now();
    let mut out = Datasets::create(ctx.stage_dir, &p.agent_space, c)?;
    let mut source = Source::new(p, recipe, scenario, c, ctx)?;
    let interrupted = || opts.stop.load(Ordering::SeqCst);
    let (mut episodes, mut steps) = (0u64, 0u64);
    let stopped = loop {
        if steps >= c.steps {
            break format!("collected {steps} frames over {} episodes", episodes + 1);
        }
        let Some(ep) = source.next(episodes, c.steps - steps, &interrupted)? else {
            // A dataset is written whole or not at all: the stage runs again on resume.
            out.discard();
            break format!("interrupted after {steps} frames; the partial dataset was discarded, a resumed run collects it again");
        };
        // Cut where this stage's budget ends (a worker's episode may run on past it).
        let take = ep
            .frames
            .len()
            .min(usize::try_from(c.steps - steps).unwrap_or(usize::MAX));
        for (obs, row) in ep.frames.iter().zip(&ep.steps).take(take) {
            out.push(obs, row)?;
            steps += 1;
            if steps % 256 == 0 {
                opts.events.progress(&c.name, steps, "");
            }
        }
        if ep.ended && take == ep.frames.len() {
            episodes += 1;
        }
    };
    drop(source);
    let completed = steps >= c.steps;
    if completed {
        out.finish()?;
    }
    Ok(StageStatus {
        stage: c.name.clone(),
        completed,
        stopped,
        episodes,
        env_steps: steps,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}

/// A Collect stage's datasets: `frames.rlds`, and `steps.rlds` with `sequences: true`.
struct Datasets {
    dir: PathBuf,
    frames: Option<dataset::Writer>,
    steps: Option<dataset::Writer>,
}

impl Datasets {
    /// Starts the datasets of stage `c` in `dir`, for frames of `space`.
    fn create(dir: &Path, space: &Space, c: &CollectStage) -> Result<Datasets> {
        let frames = dataset::Writer::create(&dir.join("frames.rlds"), space, c.steps)?;
        let steps = match c.sequences {
            true => Some(dataset::Writer::create(
                &dir.join("steps.rlds"),
                &Space::vector(&[3]),
                c.steps,
            )?),
            false => None,
        };
        Ok(Datasets {
            dir: dir.to_path_buf(),
            frames: Some(frames),
            steps,
        })
    }

    /// Appends a frame and its (action, reward, ended) row.
    fn push(&mut self, obs: &Obs, row: &[f32; 3]) -> Result<()> {
        if let Some(w) = self.frames.as_mut() {
            w.push(obs)?;
        }
        if let Some(w) = self.steps.as_mut() {
            w.push(&Obs::f32(&[3], row.to_vec()))?;
        }
        Ok(())
    }

    /// Records the frame counts: the datasets are complete.
    fn finish(self) -> Result<()> {
        for w in [self.frames, self.steps].into_iter().flatten() {
            w.finish()?;
        }
        Ok(())
    }

    /// Removes what was written.
    fn discard(&mut self) {
        self.frames = None;
        self.steps = None;
        for file in ["frames.rlds", "steps.rlds"] {
            let _ = std::fs::remove_file(self.dir.join(file));
        }
    }
}

/// Where a Collect stage's episodes come from: recorded here, or by a pool of workers that keeps
/// twice as many episodes in hand as it has threads.
enum Source {
    Here(Pipeline, Recipe),
    Workers {
        pool: Pool<(u64, u64), Recorded>,
        ahead: u64,
    },
}

impl Source {
    /// The stage's source: `p` itself for one worker; else `c.workers` threads (default: the
    /// run's), the first with `p`, the others with pipelines of their own.
    fn new(
        p: Pipeline,
        recipe: Recipe,
        scenario: &Scenario,
        c: &CollectStage,
        ctx: &BuildContext<'_>,
    ) -> Result<Source> {
        let workers = c
            .workers
            .unwrap_or_else(rlrt_core::threads::default_threads);
        if workers <= 1 {
            return Ok(Source::Here(p, recipe));
        }
        let mut pipelines = vec![p];
        for _ in 1..workers {
            let more =
                Pipeline::build(scenario.env_of(&c.env), &c.view, ctx).with_context(|| {
                    format!("stage `{}`: building the envs of {workers} workers", c.name)
                })?;
            pipelines.push(more);
        }
        tracing::info!(stage = %c.name, workers, "episodes recorded on worker threads");
        let work =
            move |p: &mut Pipeline, (episode, cap): (u64, u64), cancelled: &dyn Fn() -> bool| {
                recipe.record(p, episode, cap, cancelled)
            };
        Ok(Source::Workers {
            pool: Pool::start(pipelines, Arc::new(work))
                .with_context(|| format!("stage `{}`", c.name))?,
            ahead: 2 * workers as u64,
        })
    }

    /// Episode `episode`, cut after `cap` frames (the frames still to record); `None` once
    /// `interrupted` says so.
    fn next(
        &mut self,
        episode: u64,
        cap: u64,
        interrupted: &dyn Fn() -> bool,
    ) -> Result<Option<Recorded>> {
        match self {
            Source::Here(p, recipe) => {
                let ep = recipe.record(p, episode, cap, interrupted)?;
                Ok((!interrupted()).then_some(ep))
            }
            Source::Workers { pool, ahead } => {
                // An episode handed out is cut at the frames left when it was handed out, at
                // least those left when it is taken, so the cut falls where it falls here.
                if !pool.has(episode) {
                    pool.hand_out(episode, Vec::new())?;
                }
                while pool.end() - episode < *ahead {
                    let next = pool.end();
                    pool.extend(vec![(next, cap)])?;
                }
                pool.take(interrupted)
            }
        }
    }
}
