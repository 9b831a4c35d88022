//! The World Models agent on CartPole (its 4-dimensional state stands in for z), with a random
//! MDN-RNN: determinism, exact resume, and CMA-ES learning through the agent interface.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rlrt_cartpole::{CartPole, CartPoleConfig};
use rlrt_core::context::NoProgress;
use rlrt_core::prelude::*;
use rlrt_core::{Abstraction, AgentContext, Artifacts, BuildContext};
use rlrt_worldmodels::rnn::MdnRnn;
use rlrt_worldmodels::{fit, WorldModelsConfig};
use std::path::{Path, PathBuf};

/// Earlier stages live in `root/<stage>`.
struct Dirs(PathBuf);

impl Artifacts for Dirs {
    fn stage_dir(&self, stage: &str) -> Result<PathBuf> {
        Ok(self.0.join(stage))
    }
    fn abstraction(&self, stage: &str) -> Result<Box<dyn Abstraction>> {
        rlrt_core::anyhow::bail!("no abstraction `{stage}` in this test")
    }
    fn agent(&self, stage: &str) -> Result<Box<dyn Agent>> {
        rlrt_core::anyhow::bail!("no agent `{stage}` in this test")
    }
}

/// A run root with a random MDN-RNN (z = 4, 2 actions, 8 units) in stage `rnn`.
fn root(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rlrt-wm-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("rnn")).unwrap();
    std::fs::create_dir_all(dir.join("controller")).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let rnn: MdnRnn<f32> = MdnRnn::new(4, 2, 8, 2, || rng.gen::<f64>());
    rnn.save(&dir.join("rnn").join(fit::WEIGHTS)).unwrap();
    dir
}

fn build(cfg: &WorldModelsConfig, root: &Path, seed: u64) -> Box<dyn Agent> {
    let artifacts = Dirs(root.to_path_buf());
    let stage = root.join("controller");
    let ctx = AgentContext {
        observation_space: &Space::vector(&[4]),
        action_space: &Space::Discrete(2),
        build: BuildContext {
            seed,
            stage_dir: &stage,
            artifacts: &artifacts,
            progress: &NoProgress,
        },
    };
    cfg.build(&ctx).unwrap()
}

/// Plays one training episode from env seed `seed`; returns its return.
fn episode(agent: &mut dyn Agent, env: &mut CartPole, seed: u64) -> f64 {
    let (mut obs, _) = env.reset(Some(seed)).unwrap();
    agent.begin_episode(&obs).unwrap();
    let mut ret = 0.0;
    loop {
        let action = agent.act(&obs, ActMode::Explore).unwrap();
        let step = env.step(&action).unwrap();
        ret += step.reward;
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
        agent.learn().unwrap();
        obs = step.obs;
        if step.terminated || step.truncated {
            return ret;
        }
    }
}

fn small(population: usize, rollouts: usize) -> WorldModelsConfig {
    WorldModelsConfig {
        population,
        rollouts,
        sigma0: 0.5,
        ..WorldModelsConfig::default()
    }
}

#[test]
fn a_controller_evaluated_twice_with_the_same_seed_gives_the_same_return() {
    let dir = root("twice");
    let mut env = CartPole::new(CartPoleConfig::default(), 0);
    let mut agent = build(&small(6, 2), &dir, 9);
    // Each candidate plays its two rollouts on the same env seed: equal returns.
    let mut returns = Vec::new();
    for k in 0..6u64 {
        let a = episode(agent.as_mut(), &mut env, 100 + k);
        let b = episode(agent.as_mut(), &mut env, 100 + k);
        assert_eq!(a, b, "candidate {k}: {a} then {b}");
        returns.push(a);
    }
    assert!(
        returns.iter().any(|r| *r != returns[0]),
        "all candidates scored {returns:?}: the test would not notice a broken controller"
    );
    // A second agent with the same seed plays the same candidates.
    let mut again = build(&small(6, 2), &dir, 9);
    for (k, r) in returns.iter().enumerate() {
        let k = k as u64;
        assert_eq!(episode(again.as_mut(), &mut env, 100 + k), *r);
        episode(again.as_mut(), &mut env, 100 + k);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn resume_from_a_checkpoint_is_bit_identical() {
    let dir = root("resume");
    let mut env = CartPole::new(CartPoleConfig::default(), 0);
    let cfg = small(4, 2);
    let mut a = build(&cfg, &dir, 5);
    for e in 0..11 {
        episode(a.as_mut(), &mut env, e);
    }
    let ckpt = dir.join("ckpt");
    std::fs::create_dir_all(&ckpt).unwrap();
    a.save(&ckpt).unwrap();
    let mut b = build(&cfg, &dir, 777);
    b.load(&ckpt).unwrap();
    for e in 11..30 {
        let (ra, rb) = (
            episode(a.as_mut(), &mut env, e),
            episode(b.as_mut(), &mut env, e),
        );
        assert_eq!(ra, rb, "episode {e} differs after resume");
    }
    assert_eq!(a.state_metrics(), b.state_metrics());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cma_es_learns_to_balance_the_pole() {
    let dir = root("learn");
    let mut env = CartPole::new(CartPoleConfig::default(), 0);
    let mut agent = build(&small(16, 1), &dir, 3);
    for seed in 0..16 * 12 {
        episode(agent.as_mut(), &mut env, seed);
    }
    let table = std::fs::read_to_string(dir.join("controller").join("generations.csv")).unwrap();
    let rows: Vec<Vec<f64>> = table
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), 12, "one row per generation:\n{table}");
    let (first_mean, last_mean) = (rows[0][5], rows[11][5]);
    let best_ever = rows[11][8];
    eprintln!("generation mean return: {first_mean} → {last_mean}; best candidate {best_ever}");
    assert!(
        best_ever >= 400.0,
        "no candidate balanced the pole for 400 steps:\n{table}"
    );
    assert!(
        last_mean > first_mean + 50.0,
        "the population did not improve:\n{table}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
