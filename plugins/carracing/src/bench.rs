//! The `env` benchmark (`rlrt bench env`): single-thread CarRacing steps/s with the 96×96 state
//! drawn every step, the same with action repeat 3 (only every third frame drawn), and
//! Gymnasium's figure measured in the same run when a Python with gymnasium is available.

use crate::env::CarRacing;
use crate::rng::NumpyRng;
use crate::CarRacingConfig;
use rlrt_core::bench::BenchRecord;
use rlrt_core::{Action, Env};
use std::time::{Duration, Instant};

/// Seconds each measurement of [`run`] lasts.
const SECONDS: f64 = 3.0;

/// The Python measurement: Gymnasium's env stepped with `action_space.sample()` for a few
/// seconds, resetting at episode ends, like `ref_metrics.py`. Prints steps/s.
const PY_BENCH: &str = r#"
import os, time
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
import gymnasium as gym
env = gym.make("CarRacing-v3")
env.reset(seed=0)
env.action_space.seed(0)
for _ in range(20):
    env.step(env.action_space.sample())
n, t0 = 0, time.perf_counter()
while time.perf_counter() - t0 < 5.0:
    _, _, term, trunc, _ = env.step(env.action_space.sample())
    n += 1
    if term or trunc:
        env.reset()
print(n / (time.perf_counter() - t0))
print(gym.__version__)
"#;

/// Gymnasium's steps/s, or why there is none. Uses `$RLRT_PYTHON` or `python3`.
pub fn gymnasium_steps_per_s() -> Result<(f64, String), String> {
    let python = std::env::var("RLRT_PYTHON").unwrap_or_else(|_| "python3".into());
    let out = std::process::Command::new(&python)
        .args(["-c", PY_BENCH])
        .output()
        .map_err(|e| format!("could not run `{python}`: {e}"))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let last = err.lines().last().unwrap_or("").to_string();
        return Err(format!(
            "`{python}` has no working gymnasium[box2d] ({last}); set RLRT_PYTHON to one that has"
        ));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let mut lines = text.lines();
    let sps = lines
        .next()
        .and_then(|l| l.trim().parse::<f64>().ok())
        .ok_or("unparsable Python output")?;
    let version = lines.next().unwrap_or("?").trim().to_string();
    Ok((sps, format!("{python}, gymnasium {version}")))
}

/// Steps/s of `env` under Gymnasium's random continuous policy for about `secs` seconds.
/// `repeat`: steps per drawn observation (1 = every frame drawn, 0 = none drawn).
fn measure(env: &mut CarRacing, repeat: usize, secs: f64) -> anyhow::Result<f64> {
    let mut sampler = NumpyRng::new(0);
    let mut sample = || -> [f64; 3] {
        let lo = [-1.0, 0.0, 0.0];
        std::array::from_fn(|i| sampler.uniform(lo[i], 1.0) as f32 as f64)
    };
    env.reset(Some(0))?;
    let (mut n, t0) = (0u64, Instant::now());
    let budget = Duration::from_secs_f64(secs);
    while t0.elapsed() < budget {
        for _ in 0..100 {
            let a = sample();
            let mut done = false;
            if repeat == 0 {
                let o = env.step_controls(a);
                n += 1;
                done = o.terminated || o.truncated;
            } else if repeat == 1 {
                let s = env.step(&Action::Continuous(a.iter().map(|&v| v as f32).collect()))?;
                n += 1;
                done = s.terminated || s.truncated;
            } else {
                for _ in 0..repeat {
                    let o = env.step_controls(a);
                    n += 1;
                    if o.terminated || o.truncated {
                        done = true;
                        break;
                    }
                }
                std::hint::black_box(env.observation());
            }
            if done {
                env.reset(None)?;
            }
        }
    }
    Ok(n as f64 / t0.elapsed().as_secs_f64())
}

/// Runs the benchmark: one JSON record per measurement.
pub fn run() -> anyhow::Result<Vec<BenchRecord>> {
    run_with(SECONDS, true)
}

/// The benchmark with `seconds` per measurement, with or without the Gymnasium reference.
pub fn run_with(seconds: f64, with_reference: bool) -> anyhow::Result<Vec<BenchRecord>> {
    let mut env = CarRacing::with_seed(CarRacingConfig::default(), 0)?;
    let every = measure(&mut env, 1, seconds)?;
    let repeat3 = measure(&mut env, 3, seconds)?;
    let physics = measure(&mut env, 0, seconds)?;
    let reference = if with_reference {
        gymnasium_steps_per_s()
    } else {
        Err("not requested".into())
    };
    let (reference, note) = match reference {
        Ok((sps, who)) => (Some(sps), format!("single thread, random continuous actions; reference: Gymnasium CarRacing-v3 measured now ({who})")),
        Err(why) => (None, format!("single thread, random continuous actions; no reference: {why}")),
    };
    Ok(vec![
        BenchRecord::new(
            "env",
            "carracing_steps_per_s_state_every_step",
            every,
            "steps/s",
        )
        .with_reference(reference)
        .with_note(note.clone()),
        BenchRecord::new(
            "env",
            "carracing_steps_per_s_action_repeat3",
            repeat3,
            "steps/s",
        )
        .with_reference(reference)
        .with_note(format!(
            "{note}; only every third frame drawn (Gymnasium draws every frame regardless)"
        )),
        BenchRecord::new(
            "env",
            "carracing_steps_per_s_no_drawing",
            physics,
            "steps/s",
        )
        .with_note("single thread, random continuous actions; physics, contacts and rules only"),
    ])
}
