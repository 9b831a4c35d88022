//! The agent: same seed ⇒ same numbers; save → load → continue is bit-identical to never
//! stopping (actions, losses, learn.csv and the final checkpoint); pixel stacks go through the
//! Nature CNN with one stored frame per transition; `values` is `max_a Q(s, a)`.

mod common;

use common::{build, temp_dir, train_episodes, Trace};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rlrt_cartpole::{CartPole, CartPoleConfig};
use rlrt_core::prelude::*;
use rlrt_core::wrappers::{FrameStack, ObservationTransform};
use rlrt_dqn::{DqnConfig, ValueNetwork};

/// A small, fast configuration that still learns from the first few hundred steps and wraps its
/// replay ring.
fn small_config() -> DqnConfig {
    DqnConfig {
        learning_rate: 1e-3,
        gamma: 0.99,
        batch_size: 32,
        warmup_steps: 200,
        replay_capacity: 600,
        train_freq: 1,
        epsilon_start: 1.0,
        epsilon_end: 0.05,
        epsilon_decay_steps: 500,
        hidden: vec![32, 32],
        double_dqn: true,
        log_every: 10,
        ..DqnConfig::default()
    }
}

fn cartpole_spaces() -> (Space, Space) {
    (Space::vector(&[4]), Space::Discrete(2))
}

#[test]
fn same_seed_gives_the_same_numbers_and_another_seed_does_not() {
    let (obs, act) = cartpole_spaces();
    let run = |seed: u64| {
        let dir = temp_dir(&format!("seed-{seed}-{}", rand::random::<u32>()));
        let mut agent = build(&small_config(), &obs, &act, seed, &dir);
        let mut env = CartPole::new(CartPoleConfig::default(), 0);
        let mut trace = Trace::default();
        train_episodes(&mut agent, &mut env, 0, 40, &mut trace);
        let _ = std::fs::remove_dir_all(&dir);
        trace
    };
    let (a, b, c) = (run(7), run(7), run(8));
    assert!(
        a.updates.len() > 100,
        "only {} learning steps",
        a.updates.len()
    );
    assert_eq!(a, b);
    assert_ne!(a.updates, c.updates);
}

#[test]
fn resumed_run_is_bit_identical_to_an_uninterrupted_one() {
    let (obs, act) = cartpole_spaces();
    let cfg = small_config();
    let (total, cut) = (60, 25);

    // Uninterrupted.
    let dir_a = temp_dir("resume-a");
    let mut a = build(&cfg, &obs, &act, 11, &dir_a);
    let mut env = CartPole::new(CartPoleConfig::default(), 0);
    let mut trace_a = Trace::default();
    train_episodes(&mut a, &mut env, 0, total, &mut trace_a);
    a.save(&dir_a.join("final")).unwrap();

    // Stopped after `cut` episodes, saved, dropped; a fresh agent (and env) loads and continues.
    let dir_b = temp_dir("resume-b");
    let mut trace_b = Trace::default();
    let rows_at_checkpoint;
    {
        let mut b = build(&cfg, &obs, &act, 11, &dir_b);
        let mut env = CartPole::new(CartPoleConfig::default(), 0);
        train_episodes(&mut b, &mut env, 0, cut, &mut trace_b);
        b.save(&dir_b.join("checkpoint")).unwrap();
        let text = std::fs::read(dir_b.join("learn.csv")).unwrap();
        rows_at_checkpoint = rlrt_core::metrics::data_rows(&text).unwrap();
        // Work done after the checkpoint is lost when the process dies: do some, then drop it.
        train_episodes(&mut b, &mut env, cut, cut + 3, &mut Trace::default());
    }
    // As the runner does on resume: the stage's tables go back to their rows at the checkpoint
    // (the runner records them when it writes one), before the agent is built again.
    let learn = dir_b.join("learn.csv");
    rlrt_core::metrics::MetricsTable::open(&learn, &rlrt_dqn::agent::LEARN_COLUMNS)
        .unwrap()
        .truncate_to(rows_at_checkpoint)
        .unwrap();
    let mut b = build(&cfg, &obs, &act, 11, &dir_b);
    b.load(&dir_b.join("checkpoint")).unwrap();
    let mut env = CartPole::new(CartPoleConfig::default(), 12345);
    train_episodes(&mut b, &mut env, cut, total, &mut trace_b);
    b.save(&dir_b.join("final")).unwrap();

    assert!(
        trace_a.updates.len() >= 300,
        "only {} learning steps",
        trace_a.updates.len()
    );
    assert!(trace_b.updates.len() > trace_a.updates.len() / 2);
    assert_eq!(trace_a.actions, trace_b.actions);
    assert_eq!(trace_a.updates, trace_b.updates);
    assert_eq!(trace_a.returns, trace_b.returns);
    assert!(
        a.replay().pushed() > a.replay().capacity() as u64,
        "the replay ring wrapped"
    );
    for file in ["networks.safetensors", "replay.bin", "state.json"] {
        let fa = std::fs::read(dir_a.join("final").join(file)).unwrap();
        let fb = std::fs::read(dir_b.join("final").join(file)).unwrap();
        assert!(fa == fb, "final {file} differs");
    }
    let learn_a = std::fs::read_to_string(dir_a.join("learn.csv")).unwrap();
    let learn_b = std::fs::read_to_string(dir_b.join("learn.csv")).unwrap();
    assert!(learn_a.lines().count() > 10);
    assert_eq!(
        learn_a, learn_b,
        "learn.csv lost or repeated rows across the resume"
    );
    let _ = std::fs::remove_dir_all(&dir_a);
    let _ = std::fs::remove_dir_all(&dir_b);
}

#[test]
fn greedy_acting_and_values_leave_the_state_alone_and_values_are_max_q() {
    let (obs_space, act) = cartpole_spaces();
    let dir = temp_dir("values");
    let mut agent = build(&small_config(), &obs_space, &act, 3, &dir);
    let mut env = CartPole::new(CartPoleConfig::default(), 0);
    train_episodes(&mut agent, &mut env, 0, 20, &mut Trace::default());
    let batch: Vec<Obs> = (0..5)
        .map(|i| Obs::f32(&[4], vec![0.01 * i as f32, 0.1, -0.02, 0.3]))
        .collect();
    let values = agent.values(&batch).unwrap().unwrap();
    for (obs, v) in batch.iter().zip(&values) {
        let q = agent.online().q_values(obs.as_f32().unwrap());
        assert_eq!(
            *v,
            q.iter().cloned().fold(f32::NEG_INFINITY, f32::max) as f64
        );
        let greedy = agent.act(obs, ActMode::Greedy).unwrap().index().unwrap();
        assert_eq!(
            q[greedy],
            q.iter().cloned().fold(f32::NEG_INFINITY, f32::max)
        );
    }
    // Greedy acting draws nothing from the agent's random stream.
    let dir2 = temp_dir("values-2");
    agent.save(&dir2).unwrap();
    let before = std::fs::read(dir2.join("state.json")).unwrap();
    for obs in &batch {
        agent.act(obs, ActMode::Greedy).unwrap();
    }
    agent.save(&dir2).unwrap();
    assert_eq!(before, std::fs::read(dir2.join("state.json")).unwrap());
    let m = agent.state_metrics();
    assert!(
        m["epsilon"] < 1.0 && m["epsilon"] >= 0.05,
        "epsilon {}",
        m["epsilon"]
    );
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&dir2);
}

/// Runs `steps` steps of random 40×40 pixel frames through `FrameStack(4)` into `agent`.
fn feed_pixels(
    agent: &mut rlrt_dqn::DqnAgent,
    rng: &mut ChaCha8Rng,
    episodes: usize,
    len: usize,
) -> Vec<f64> {
    let mut losses = Vec::new();
    for _ in 0..episodes {
        let mut stack = FrameStack::new(4).unwrap();
        let frame =
            |rng: &mut ChaCha8Rng| Obs::u8(&[40, 40], (0..1600).map(|_| rng.gen::<u8>()).collect());
        let mut obs = stack.reset(frame(rng)).unwrap();
        agent.begin_episode(&obs).unwrap();
        for t in 0..len {
            let action = agent.act(&obs, ActMode::Explore).unwrap();
            let next = stack.step(frame(rng)).unwrap();
            let reward = if action.index() == Some(1) { 1.0 } else { 0.0 };
            agent
                .observe(&Transition {
                    obs: &obs,
                    action: &action,
                    reward,
                    shaped_reward: reward,
                    next_obs: &next,
                    terminated: false,
                    truncated: t + 1 == len,
                })
                .unwrap();
            if let Some(m) = agent.learn().unwrap() {
                losses.push(m["loss"]);
            }
            obs = next;
        }
    }
    losses
}

#[test]
fn pixel_stacks_use_the_cnn_store_one_frame_per_step_and_resume_exactly() {
    let obs_space = Space::pixels(&[4, 40, 40]);
    let act = Space::Discrete(3);
    let cfg = DqnConfig {
        batch_size: 8,
        warmup_steps: 16,
        replay_capacity: 64,
        train_freq: 2,
        ..DqnConfig::default()
    };
    let dir = temp_dir("pixels");
    let mut a = build(&cfg, &obs_space, &act, 5, &dir);
    assert!(matches!(
        a.online().spec(),
        rlrt_nn::QNetSpec::NatureCnn {
            channels: 4,
            height: 40,
            width: 40,
            n_actions: 3
        }
    ));
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let losses = feed_pixels(&mut a, &mut rng, 2, 20);
    assert!(!losses.is_empty() && losses.iter().all(|l| l.is_finite()));
    assert_eq!(a.replay().stack(), 4, "frames are deduplicated");
    assert_eq!(a.replay().len(), 40);
    assert!(
        a.replay().memory_bytes() < 64 * 1600 * 2,
        "about one 40×40 frame per transition"
    );

    a.save(&dir.join("ckpt")).unwrap();
    let mut b = build(&cfg, &obs_space, &act, 5, &dir);
    b.load(&dir.join("ckpt")).unwrap();
    let (mut r1, mut r2) = (rng.clone(), rng);
    assert_eq!(
        feed_pixels(&mut a, &mut r1, 1, 30),
        feed_pixels(&mut b, &mut r2, 1, 30)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn stacked_float_observations_are_deduplicated_and_non_stacks_stored_whole() {
    let act = Space::Discrete(2);
    let dir = temp_dir("stacks");
    // A FrameStack(3) of 2-vectors.
    let mut a = build(&small_config(), &Space::vector(&[3, 2]), &act, 1, &dir);
    let mut stack = FrameStack::new(3).unwrap();
    let obs = stack.reset(Obs::f32(&[2], vec![1.0, 2.0])).unwrap();
    a.begin_episode(&obs).unwrap();
    let next = stack.step(Obs::f32(&[2], vec![3.0, 4.0])).unwrap();
    let action = Action::Discrete(1);
    let t = Transition {
        obs: &obs,
        action: &action,
        reward: 1.0,
        shaped_reward: 1.5,
        next_obs: &next,
        terminated: true,
        truncated: false,
    };
    a.observe(&t).unwrap();
    assert_eq!(a.replay().stack(), 3);
    let stored = a.replay().get(0).unwrap();
    assert_eq!(
        (stored.obs, stored.next_obs, stored.shaped_reward),
        (obs.clone(), next.clone(), 1.5)
    );

    // A [3, 2] observation whose rows differ at reset is not a stack: stored whole.
    let mut b = build(&small_config(), &Space::vector(&[3, 2]), &act, 1, &dir);
    let first = Obs::f32(&[3, 2], vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    b.begin_episode(&first).unwrap();
    assert_eq!(b.replay().stack(), 1);
    let next = Obs::f32(&[3, 2], vec![0.0; 6]);
    b.observe(&Transition {
        next_obs: &next,
        obs: &first,
        ..t
    })
    .unwrap();
    assert_eq!(b.replay().get(0).unwrap().next_obs, next);

    // Observations that contradict the stack are an error, not silently wrong replay.
    let mut c = build(&small_config(), &Space::vector(&[3, 2]), &act, 1, &dir);
    c.begin_episode(&obs).unwrap();
    let bad = Obs::f32(&[3, 2], vec![9.0; 6]);
    assert!(c
        .observe(&Transition {
            next_obs: &bad,
            ..t
        })
        .is_err());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn values_come_from_the_network_the_config_names() {
    let (obs_space, act) = cartpole_spaces();
    let batch: Vec<Obs> = (0..5)
        .map(|i| Obs::f32(&[4], vec![0.02 * i as f32, -0.1, 0.03, 0.2]))
        .collect();
    let max = |q: Vec<f32>| q.into_iter().fold(f32::NEG_INFINITY, f32::max) as f64;
    for from in [ValueNetwork::Online, ValueNetwork::Target] {
        let dir = temp_dir(&format!("values-from-{from:?}"));
        let config = DqnConfig {
            values_from: from,
            ..small_config()
        };
        let mut agent = build(&config, &obs_space, &act, 3, &dir);
        let mut env = CartPole::new(CartPoleConfig::default(), 0);
        train_episodes(&mut agent, &mut env, 0, 20, &mut Trace::default());
        let values = agent.values(&batch).unwrap().unwrap();
        for (obs, v) in batch.iter().zip(&values) {
            let x = obs.as_f32().unwrap();
            let (online, target) = (
                max(agent.online().q_values(x)),
                max(agent.target().q_values(x)),
            );
            // After learning with τ = 0.01 the two networks differ.
            assert_ne!(online, target);
            let want = match from {
                ValueNetwork::Online => online,
                ValueNetwork::Target => target,
            };
            assert_eq!(*v, want);
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
