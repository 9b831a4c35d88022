//! `Collect` stages: frames from a random (or sticky-random) policy, as a dataset.
//!
//! `frames.rlds` holds the agent-view observations. With `sequences: true` the stage also writes
//! `steps.rlds`: per frame the action taken in it, the reward that followed, and 1 where an
//! episode ended after it — what sequence models such as an MDN-RNN need besides the frames.

use super::pipeline::Pipeline;
use super::{RunOptions, StageStatus};
use crate::scenario::{CollectPolicy, CollectStage, Scenario};
use crate::seed;
use anyhow::{bail, Result};
use rand::{Rng, SeedableRng};
use rlrt_core::{dataset, Action, BuildContext, Obs, Space};
use std::sync::atomic::Ordering;
use std::time::Instant;

/// Records `c.steps` frames into the stage's directory.
pub(super) fn collect(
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
    let mut frames = dataset::Writer::create(&dir.join("frames.rlds"), &p.agent_space, c.steps)?;
    let mut sequences = match c.sequences {
        true => Some(dataset::Writer::create(
            &dir.join("steps.rlds"),
            &Space::vector(&[3]),
            c.steps,
        )?),
        false => None,
    };
    let (mut episodes, mut steps) = (0u64, 0u64);
    let (_, mut obs) = p.reset(seed::episode_seed(stage_seed, 0))?;
    let mut action = rng.gen_range(0..n_actions);
    while steps < c.steps {
        if opts.stop.load(Ordering::SeqCst) {
            bail!("interrupted while collecting; the partial dataset was discarded, run again to collect it");
        }
        frames.push(&obs)?;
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
        if let Some(w) = sequences.as_mut() {
            w.push(&Obs::f32(
                &[3],
                vec![action as f32, step.reward as f32, ended as u8 as f32],
            ))?;
        }
        obs = next;
        if ended {
            episodes += 1;
            obs = p.reset(seed::episode_seed(stage_seed, episodes))?.1;
        }
        if steps % 256 == 0 {
            opts.events.progress(&c.name, steps, "");
        }
    }
    frames.finish()?;
    if let Some(w) = sequences {
        w.finish()?;
    }
    Ok(StageStatus {
        stage: c.name.clone(),
        completed: true,
        stopped: format!("collected {steps} frames over {} episodes", episodes + 1),
        episodes,
        env_steps: steps,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}
