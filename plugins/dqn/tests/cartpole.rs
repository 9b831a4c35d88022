//! A CI-sized learning check: the agent of `scenarios/cartpole-dqn.ron`, trained in-process on
//! CartPole for 30 000 env steps, must reach a mean greedy return of at least 300 over 10
//! evaluation episodes (a random policy gets about 22, the limit is 500). The full check (≥ 475
//! within 100 000 steps, 3 seeds) is the scenario itself; its results are in the book. The same
//! bar holds with `precision: Bf16`.

mod common;

use common::{build, evaluate, temp_dir, train_episodes, Trace};
use rlrt_cartpole::{CartPole, CartPoleConfig};
use rlrt_core::prelude::*;
use rlrt_dqn::DqnConfig;

const STEPS: usize = 30_000;
const THRESHOLD: f64 = 300.0;

fn scenario_config() -> DqnConfig {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/cartpole-dqn.ron"
    ))
    .unwrap();
    let start = text
        .find("agent: Dqn(")
        .expect("the scenario has a Dqn agent")
        + "agent: Dqn".len();
    let end = start + text[start..].find("),").expect("the Dqn(...) closes") + 1;
    ron::from_str(&text[start..end]).unwrap()
}

/// Trains the scenario's agent with `cfg` and checks the CI bar.
fn learns_cartpole(cfg: DqnConfig, name: &str) {
    let dir = temp_dir(name);
    let mut agent = build(&cfg, &Space::vector(&[4]), &Space::Discrete(2), 1, &dir);
    let mut env = CartPole::new(CartPoleConfig::default(), 0);
    let mut eval_env = CartPole::new(CartPoleConfig::default(), 0);
    let mut trace = Trace::default();
    let (mut episode, mut best, mut curve) = (0, 0.0f64, Vec::new());
    while trace.actions.len() < STEPS {
        train_episodes(&mut agent, &mut env, episode, episode + 10, &mut trace);
        episode += 10;
        let mean = evaluate(&mut agent, &mut eval_env, 10);
        curve.push((trace.actions.len(), mean));
        best = best.max(mean);
    }
    println!("{name}: greedy return by env step: {curve:?}");
    assert!(trace.updates.len() > STEPS / 2, "learning ran");
    assert!(
        best >= THRESHOLD,
        "{name}: best greedy mean return {best} < {THRESHOLD}; curve {curve:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn dqn_learns_cartpole() {
    learns_cartpole(scenario_config(), "cartpole");
}

/// The same bar with `precision: Bf16`: bf16 products (emulated where the CPU lacks
/// AVX512-BF16), f32 master weights, Adam and targets.
#[test]
fn dqn_learns_cartpole_with_bf16_products() {
    let cfg = DqnConfig {
        precision: rlrt_nn::Precision::Bf16,
        ..scenario_config()
    };
    learns_cartpole(cfg, "cartpole-bf16");
}
