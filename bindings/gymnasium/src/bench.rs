//! `rlrt bench gymnasium`: the bridge's cost per step. The same Gymnasium env is stepped with
//! the same actions by rlrt through the bridge and by a plain Python loop in the same
//! interpreter (Gymnasium called from Python); the difference per step is the bridge's overhead.

use crate::env::{GymnasiumConfig, GymnasiumEnv};
use crate::python;
use pyo3::prelude::*;
use rlrt_core::bench::BenchRecord;
use rlrt_core::{Action, Env};
use std::time::{Duration, Instant};

/// Seconds each measurement lasts, unless `RLRT_GYMNASIUM_BENCH_SECONDS` says otherwise.
const SECONDS: f64 = 3.0;

/// The measured envs: (metric prefix, id, kwargs JSON, number of discrete actions).
const ENVS: [(&str, &str, &str, usize); 2] = [
    ("cartpole", "CartPole-v1", "{}", 2),
    ("carracing", "CarRacing-v3", r#"{"continuous": false}"#, 5),
];

/// A fixed pseudo-random action sequence (both loops cycle through it).
fn actions(n: usize) -> Vec<usize> {
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    (0..1000)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 33) as usize) % n
        })
        .collect()
}

fn rust_steps_per_s(
    env: &mut GymnasiumEnv,
    actions: &[usize],
    seconds: f64,
) -> rlrt_core::Result<f64> {
    env.reset(Some(0))?;
    let (mut n, t0) = (0u64, Instant::now());
    let budget = Duration::from_secs_f64(seconds);
    while t0.elapsed() < budget {
        for &a in actions {
            let s = env.step(&Action::Discrete(a))?;
            n += 1;
            if s.terminated || s.truncated {
                env.reset(None)?;
            }
        }
    }
    Ok(n as f64 / t0.elapsed().as_secs_f64())
}

/// Runs the benchmark: steps/s through the bridge against the Python loop, and the overhead.
pub fn run() -> rlrt_core::Result<Vec<BenchRecord>> {
    let seconds = std::env::var("RLRT_GYMNASIUM_BENCH_SECONDS")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(SECONDS);
    let mut records = Vec::new();
    for (name, id, kwargs, n) in ENVS {
        let config = GymnasiumConfig {
            id: id.into(),
            kwargs: serde_json::from_str(kwargs).expect("valid kwargs"),
        };
        let mut env = match GymnasiumEnv::new(&config, 0) {
            Ok(env) => env,
            Err(e) => {
                tracing::warn!("rlrt bench gymnasium: {id} skipped: {e}");
                continue;
            }
        };
        let actions = actions(n);
        let bridged = rust_steps_per_s(&mut env, &actions, seconds)?;
        let reference = Python::attach(|py| -> rlrt_core::Result<f64> {
            let bridge = python::bridge()
                .map_err(rlrt_core::anyhow::Error::msg)?
                .bind(py);
            bridge
                .call_method1("python_steps_per_s", (id, kwargs, actions.clone(), seconds))
                .and_then(|r| r.extract::<f64>())
                .map_err(|e| rlrt_core::anyhow::anyhow!("the Python loop over {id} failed: {e}"))
        })?;
        let note = format!(
            "{id} {kwargs}, single thread, {seconds} s each; reference: the same env stepped by a \
             Python loop in the same interpreter (Gymnasium called from Python)"
        );
        records.push(
            BenchRecord::new(
                "gymnasium",
                &format!("{name}_steps_per_s"),
                bridged,
                "steps/s",
            )
            .with_reference(Some(reference))
            .with_note(note.clone()),
        );
        records.push(
            BenchRecord::new(
                "gymnasium",
                &format!("{name}_bridge_overhead_us_per_step"),
                1e6 / bridged - 1e6 / reference,
                "us",
            )
            .with_note(format!(
                "{note}; 1e6/value - 1e6/reference of the line above"
            )),
        );
    }
    Ok(records)
}
