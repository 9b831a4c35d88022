//! `rlrt bench dqn`: the DQN agent's speed on the paper's pixel input (4×96×96 byte stacks,
//! batch 128, 20 actions), on synthetic frames (plugins do not depend on each other, so the
//! CarRacing env is not part of it; `rlrt bench carracing` measures the env).
//!
//! Reports learning steps/s, greedy batch-1 action latency, agent steps/s (act + observe + learn
//! every `train_freq` steps, no env) and the replay buffer's bytes per stored transition.

use crate::{DqnAgent, DqnConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rlrt_core::context::{NoArtifacts, NoProgress};
use rlrt_core::prelude::*;
use rlrt_core::wrappers::{FrameStack, ObservationTransform};
use rlrt_core::BenchRecord;
use std::time::Instant;

/// Runs the benchmark and returns its records.
pub fn run() -> Result<Vec<BenchRecord>> {
    let dir = std::env::temp_dir().join(format!("rlrt-dqn-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let obs_space = Space::pixels(&[4, 96, 96]);
    let act_space = Space::Discrete(20);
    let cfg = DqnConfig {
        warmup_steps: 256,
        replay_capacity: 10_000,
        log_every: u64::MAX,
        ..DqnConfig::default()
    };
    let ctx = AgentContext {
        observation_space: &obs_space,
        action_space: &act_space,
        build: BuildContext {
            seed: 0,
            stage_dir: &dir,
            artifacts: &NoArtifacts,
            progress: &NoProgress,
        },
    };
    let mut agent = DqnAgent::new(cfg.clone(), &ctx)?;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut stack = FrameStack::new(4)?;
    let frame =
        |rng: &mut ChaCha8Rng| Obs::u8(&[96, 96], (0..9216).map(|_| rng.gen::<u8>()).collect());
    let mut obs = stack.reset(frame(&mut rng))?;
    agent.begin_episode(&obs)?;
    let mut step = |agent: &mut DqnAgent, obs: &mut Obs, rng: &mut ChaCha8Rng| -> Result<bool> {
        let action = agent.act(obs, ActMode::Explore)?;
        let next = stack.step(frame(rng))?;
        agent.observe(&Transition {
            obs,
            action: &action,
            reward: 0.1,
            shaped_reward: 0.1,
            next_obs: &next,
            terminated: false,
            truncated: false,
        })?;
        let learned = agent.learn()?.is_some();
        *obs = next;
        Ok(learned)
    };
    // Warm-up: fill the replay buffer.
    while agent.env_steps() < cfg.warmup_steps {
        step(&mut agent, &mut obs, &mut rng)?;
    }

    let updates = 10;
    let t = Instant::now();
    for _ in 0..updates {
        agent.update()?;
    }
    let update_s = t.elapsed().as_secs_f64() / updates as f64;

    let acts = 200;
    let t = Instant::now();
    for _ in 0..acts {
        agent.act(&obs, ActMode::Greedy)?;
    }
    let act_s = t.elapsed().as_secs_f64() / acts as f64;

    let steps = 40;
    let t = Instant::now();
    for _ in 0..steps {
        step(&mut agent, &mut obs, &mut rng)?;
    }
    let agent_sps = steps as f64 / t.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&dir);

    let threads = format!("{} threads", rlrt_nn::threads::num_threads());
    let paper = rlrt_nn::QNetSpec::nature_cnn(20);
    let bytes =
        crate::ReplayBuffer::new(100_000, 4, &[96, 96], true)?.memory_bytes() as f64 / 100_000.0;
    Ok(vec![
        BenchRecord::new(
            "dqn",
            "learn_steps_per_s_4x96x96_b128",
            1.0 / update_s,
            "steps/s",
        )
        .with_note(format!(
            "{paper:?}, Huber, Adam, soft target update; {threads}"
        )),
        BenchRecord::new("dqn", "greedy_act_ms_4x96x96", act_s * 1e3, "ms")
            .with_note(threads.clone()),
        BenchRecord::new(
            "dqn",
            "agent_steps_per_s_train_freq_4",
            agent_sps,
            "steps/s",
        )
        .with_note(format!(
            "act + observe + learn every 4th step, synthetic frames, no env; {threads}"
        )),
        BenchRecord::new("dqn", "replay_bytes_per_transition_4x96x96", bytes, "bytes")
            .with_note("capacity 100000; a stack is 36864 bytes, one frame 9216"),
    ])
}
