//! Helpers shared by the DQN tests: building an agent in-process and running it on an env the way
//! the runner does (begin_episode, then act / observe / learn per step).

#![allow(dead_code)]

use rlrt_core::context::{NoArtifacts, NoProgress};
use rlrt_core::prelude::*;
use rlrt_core::Metrics;
use rlrt_dqn::{DqnAgent, DqnConfig};
use std::path::{Path, PathBuf};

/// A fresh, empty temporary directory for one test.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rlrt-dqn-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Builds a DQN agent for the given spaces.
pub fn build(
    cfg: &DqnConfig,
    obs: &Space,
    actions: &Space,
    seed: u64,
    stage_dir: &Path,
) -> DqnAgent {
    let ctx = AgentContext {
        observation_space: obs,
        action_space: actions,
        build: BuildContext {
            seed,
            stage_dir,
            artifacts: &NoArtifacts,
            progress: &NoProgress,
        },
    };
    DqnAgent::new(cfg.clone(), &ctx).unwrap()
}

/// What a training run did, step by step.
#[derive(Debug, Default, PartialEq)]
pub struct Trace {
    /// Every action taken.
    pub actions: Vec<usize>,
    /// The bit patterns of every learning step's (loss, mean_q, grad_norm).
    pub updates: Vec<[u64; 3]>,
    /// Episode returns.
    pub returns: Vec<f64>,
}

/// The reset seed of training episode `e` (a pure function of the episode index, as in the runner).
pub fn episode_seed(e: u64) -> u64 {
    1000 + e * 7919
}

/// Trains `agent` on `env` for episodes `from..to`, appending to `trace`.
pub fn train_episodes(
    agent: &mut DqnAgent,
    env: &mut dyn Env,
    from: u64,
    to: u64,
    trace: &mut Trace,
) {
    for e in from..to {
        let (mut obs, _) = env.reset(Some(episode_seed(e))).unwrap();
        agent.begin_episode(&obs).unwrap();
        let mut ret = 0.0;
        loop {
            let action = agent.act(&obs, ActMode::Explore).unwrap();
            let step = env.step(&action).unwrap();
            agent
                .observe(&Transition {
                    obs: &obs,
                    action: &action,
                    reward: step.reward,
                    shaped_reward: step.reward,
                    next_obs: &step.obs,
                    terminated: step.terminated,
                    truncated: step.truncated,
                })
                .unwrap();
            if let Some(m) = agent.learn().unwrap() {
                trace.updates.push(bits(&m));
            }
            trace.actions.push(action.index().unwrap());
            ret += step.reward;
            obs = step.obs;
            if step.terminated || step.truncated {
                break;
            }
        }
        trace.returns.push(ret);
    }
}

fn bits(m: &Metrics) -> [u64; 3] {
    ["loss", "mean_q", "grad_norm"].map(|k| m[k].to_bits())
}

/// Mean greedy return over `episodes` evaluation episodes on fixed seeds.
pub fn evaluate(agent: &mut DqnAgent, env: &mut dyn Env, episodes: u64) -> f64 {
    let mut total = 0.0;
    for i in 0..episodes {
        let (mut obs, _) = env.reset(Some(1_000_000 + i)).unwrap();
        loop {
            let action = agent.act(&obs, ActMode::Greedy).unwrap();
            let step = env.step(&action).unwrap();
            total += step.reward;
            obs = step.obs;
            if step.terminated || step.truncated {
                break;
            }
        }
    }
    total / episodes as f64
}
