//! Runs DQN train steps (Nature CNN, B = 128) in a loop, for profiling with `perf`.
//!
//! `cargo run --release -p rlrt-nn --example profile_dqn -- [steps]`

use rand::{Rng, SeedableRng};
use rlrt_nn::{DqnBatch, DqnConfig, DqnLearner, QNetSpec};

fn main() -> anyhow::Result<()> {
    let steps: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(20);
    let mut learner = DqnLearner::new(&QNetSpec::nature_cnn(20), DqnConfig::default(), 0)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let (n, len) = (128, learner.online().obs_len());
    let batch = DqnBatch {
        obs: (0..n * len).map(|_| rng.gen()).collect(),
        actions: (0..n).map(|_| rng.gen_range(0..20)).collect(),
        rewards: vec![0.5; n],
        next_obs: (0..n * len).map(|_| rng.gen()).collect(),
        terminals: vec![false; n],
    };
    let t = std::time::Instant::now();
    for _ in 0..steps {
        learner.train_step(batch.clone())?;
    }
    println!(
        "{:.1} ms per step",
        t.elapsed().as_secs_f64() * 1e3 / steps as f64
    );
    Ok(())
}
