//! Steps CarRacing under a random policy with the state drawn every step, for profiling.
//! `cargo run --release --example profile_step [outlines]`.
use rlrt_carracing::{CarRacing, CarRacingConfig};
use rlrt_core::{Action, Env};
fn main() {
    let outlines = std::env::args().any(|a| a == "outlines");
    let mut env = CarRacing::with_seed(
        CarRacingConfig {
            outlines,
            ..Default::default()
        },
        0,
    )
    .unwrap();
    let mut rng = rlrt_carracing::rng::NumpyRng::new(0);
    env.reset(Some(0)).unwrap();
    let t0 = std::time::Instant::now();
    for _ in 0..30_000 {
        let a = vec![
            rng.uniform(-1.0, 1.0) as f32,
            rng.uniform(0.0, 1.0) as f32,
            rng.uniform(0.0, 1.0) as f32,
        ];
        let s = env.step(&Action::Continuous(a)).unwrap();
        if s.terminated || s.truncated {
            env.reset(None).unwrap();
        }
    }
    println!("{:.0} steps/s", 30_000.0 / t0.elapsed().as_secs_f64());
}
