//! CartPole against transitions recorded from Gymnasium 1.4.0's CartPole-v1
//! (fixture copied from the reference data; 7 episodes, random and controlled policies).

use rlrt_cartpole::{CartPole, CartPoleConfig};
use rlrt_core::{Action, Env};
use serde_json::Value;

fn episodes() -> Vec<Value> {
    let text = include_str!("fixtures/gymnasium_cartpole_v1_transitions.json");
    let v: Value = serde_json::from_str(text).unwrap();
    v["episodes"].as_array().unwrap().clone()
}

fn vec4(v: &Value) -> [f64; 4] {
    let a = v.as_array().unwrap();
    std::array::from_fn(|i| a[i].as_f64().unwrap())
}

/// Every recorded single step, started from the recorded (f32-rounded) state.
#[test]
fn single_steps_match_gymnasium() {
    let mut env = CartPole::new(CartPoleConfig::default(), 0);
    let mut checked = 0;
    for ep in episodes() {
        for step in ep["steps"].as_array().unwrap() {
            env.set_state(vec4(&step["state"]));
            let out = env
                .step(&Action::Discrete(step["action"].as_u64().unwrap() as usize))
                .unwrap();
            let expected = vec4(&step["next_state"]);
            let got = out.obs.as_f32().unwrap();
            for i in 0..4 {
                // Gymnasium keeps f64 state and rounds to f32 on output; our start is f32-rounded.
                assert!(
                    (got[i] as f64 - expected[i]).abs() <= 1e-6 * (1.0 + expected[i].abs()),
                    "{got:?} vs {expected:?}"
                );
            }
            assert_eq!(out.reward, step["reward"].as_f64().unwrap());
            assert_eq!(
                out.terminated,
                step["terminated"].as_bool().unwrap(),
                "at {expected:?}"
            );
            checked += 1;
        }
    }
    assert!(checked > 1000, "only {checked} transitions checked");
}

/// Whole episodes rolled out from the recorded initial state: the same states and flags for the
/// first 100 steps (all of each random-policy episode). (The start is the f32-rounded state Gymnasium reported; the
/// 1e-8 rounding error grows along the unstable balancing dynamics, so later states of the controlled episodes drift apart.)
#[test]
fn whole_episodes_match_gymnasium() {
    let mut long = 0;
    for ep in episodes() {
        let steps = ep["steps"].as_array().unwrap();
        long += (steps.len() > 100) as usize;
        let mut env = CartPole::new(CartPoleConfig::default(), 0);
        env.set_state(vec4(&ep["initial_state"]));
        for (t, step) in steps.iter().enumerate().take(100) {
            let out = env
                .step(&Action::Discrete(step["action"].as_u64().unwrap() as usize))
                .unwrap();
            let expected = vec4(&step["next_state"]);
            let got = out.obs.as_f32().unwrap();
            for i in 0..4 {
                assert!(
                    (got[i] as f64 - expected[i]).abs() < 1e-4,
                    "seed {} step {t}: {got:?} vs {expected:?}",
                    ep["seed"]
                );
            }
            assert_eq!(
                out.terminated,
                step["terminated"].as_bool().unwrap(),
                "seed {} step {t}",
                ep["seed"]
            );
            assert_eq!(
                out.truncated,
                step["truncated"].as_bool().unwrap(),
                "seed {} step {t}",
                ep["seed"]
            );
        }
    }
    assert!(
        long >= 2,
        "the fixture's long controlled episodes are missing"
    );
}

#[test]
fn seeded_resets_repeat_and_stepping_after_done_is_an_error() {
    let mut a = CartPole::new(CartPoleConfig::default(), 1);
    let mut b = CartPole::new(CartPoleConfig::default(), 2);
    assert_eq!(a.reset(Some(7)).unwrap().0, b.reset(Some(7)).unwrap().0);
    assert_ne!(a.reset(Some(8)).unwrap().0, b.reset(Some(7)).unwrap().0);
    loop {
        let s = a.step(&Action::Discrete(1)).unwrap();
        if s.terminated || s.truncated {
            break;
        }
    }
    assert!(a.step(&Action::Discrete(1)).is_err());
    assert!(b.step(&Action::Discrete(5)).is_err());
}
