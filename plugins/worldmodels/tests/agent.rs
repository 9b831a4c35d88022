//! The World Models agent on CartPole (its 4-dimensional state stands in for z), with a random
//! MDN-RNN: determinism, exact resume, CMA-ES learning through the agent interface, and episodes
//! played on worker threads giving what the agent playing them itself gives.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rlrt_cartpole::{CartPole, CartPoleConfig};
use rlrt_core::context::NoProgress;
use rlrt_core::prelude::*;
use rlrt_core::{Abstraction, AgentContext, Artifacts, BuildContext, EpisodePlayer};
use rlrt_worldmodels::rnn::MdnRnn;
use rlrt_worldmodels::{fit, WorldModelsConfig};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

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

/// Plays one training episode from env seed `seed` with `player`.
fn play(player: &mut dyn EpisodePlayer, env: &mut CartPole, seed: u64) {
    let (mut obs, _) = env.reset(Some(seed)).unwrap();
    player.begin(&obs).unwrap();
    loop {
        let action = player.act(&obs).unwrap();
        let step = env.step(&action).unwrap();
        player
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
        obs = step.obs;
        if step.terminated || step.truncated {
            return;
        }
    }
}

/// Plays training episodes `from..to` (env seed = index) the way the runner's workers do: the
/// agent's players on two threads with an env each, taking the next unplayed one, and their
/// outcomes committed in episode order.
fn play_on_two_threads(agent: &mut dyn Agent, from: u64, to: u64) {
    let mut next = from;
    while next < to {
        let players = agent.players((to - next) as usize).unwrap();
        assert!(!players.is_empty(), "no players for episode {next}");
        let n = players.len();
        let queue = Mutex::new(players.into_iter().enumerate().collect::<Vec<_>>());
        let done = Mutex::new(Vec::new());
        std::thread::scope(|s| {
            for _ in 0..2 {
                s.spawn(|| {
                    let mut env = CartPole::new(CartPoleConfig::default(), 0);
                    loop {
                        // Taken from the back: the later episodes finish first.
                        let Some((i, mut p)) = queue.lock().unwrap().pop() else {
                            return;
                        };
                        play(p.as_mut(), &mut env, next + i as u64);
                        done.lock().unwrap().push((i, p.outcome().unwrap()));
                    }
                });
            }
        });
        let mut done = done.into_inner().unwrap();
        done.sort_by_key(|(i, _)| *i);
        assert_eq!(done.len(), n);
        for (_, outcome) in done {
            agent.commit_played(&outcome).unwrap();
        }
        next += n as u64;
    }
}

/// `generations.csv` of the run root `dir`, without its wall-time column.
fn generations(dir: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("controller").join("generations.csv")).unwrap();
    text.lines()
        .map(|l| {
            let mut cells: Vec<String> = l.split(',').map(str::to_string).collect();
            cells.remove(3);
            cells
        })
        .collect()
}

/// The files CMA-ES writes into a checkpoint of `agent`.
fn cma_es_state(agent: &dyn Agent, dir: &Path) -> Vec<(String, Vec<u8>)> {
    std::fs::create_dir_all(dir).unwrap();
    agent.save(dir).unwrap();
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap() != "progress.json")
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    files.sort();
    files
}

#[test]
fn episodes_played_on_threads_and_resumed_mid_generation_match_the_agent_playing_them() {
    let cfg = |workers| WorldModelsConfig {
        workers: Some(workers),
        ..small(4, 2)
    };
    // One at a time, by the agent itself: 8 episodes per generation, 2½ generations.
    let seq = root("seq");
    let mut env = CartPole::new(CartPoleConfig::default(), 0);
    let mut a = build(&cfg(1), &seq, 5);
    assert!(
        a.players(8).unwrap().is_empty(),
        "workers: 1 hands out no players"
    );
    for e in 0..20 {
        episode(a.as_mut(), &mut env, e);
    }
    // On two threads, checkpointed in the middle of the second generation and resumed.
    let par = root("par");
    let mut b = build(&cfg(2), &par, 5);
    assert_eq!(b.workers(), 2);
    play_on_two_threads(b.as_mut(), 0, 5);
    play_on_two_threads(b.as_mut(), 5, 12);
    let ckpt = par.join("ckpt");
    std::fs::create_dir_all(&ckpt).unwrap();
    b.save(&ckpt).unwrap();
    drop(b);
    let mut c = build(&cfg(2), &par, 777);
    c.load(&ckpt).unwrap();
    play_on_two_threads(c.as_mut(), 12, 20);

    let rows = generations(&seq);
    assert_eq!(rows.len(), 3, "a header and two generations: {rows:?}");
    assert_eq!(rows, generations(&par));
    assert_eq!(
        cma_es_state(a.as_ref(), &seq.join("end")),
        cma_es_state(c.as_ref(), &par.join("end"))
    );
    assert_eq!(a.state_metrics(), c.state_metrics());
    // And both carry on alike: the agent itself plays the rest of the generation after players.
    for e in 20..24 {
        assert_eq!(
            episode(a.as_mut(), &mut env, e),
            episode(c.as_mut(), &mut env, e),
            "episode {e}"
        );
    }
    let _ = std::fs::remove_dir_all(&seq);
    let _ = std::fs::remove_dir_all(&par);
}

#[test]
fn zero_workers_is_refused_with_the_field_named() {
    let cfg = WorldModelsConfig {
        workers: Some(0),
        ..WorldModelsConfig::default()
    };
    let e = cfg.validate().unwrap_err();
    assert!(e.contains("workers must be at least 1"), "{e}");
    assert!(WorldModelsConfig::default().validate().is_ok());
}
