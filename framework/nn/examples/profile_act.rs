//! Runs batch-1 greedy actions (Nature CNN) in a loop, for profiling with `perf`.
//!
//! `cargo run --release -p rlrt-nn --example profile_act -- [calls]`

use rlrt_nn::{ActSnapshot, QNetSpec, QNetwork};

fn main() -> anyhow::Result<()> {
    let calls: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(2000);
    let q = QNetwork::new(&QNetSpec::nature_cnn(20), 0)?;
    let snap = ActSnapshot::new(&q);
    let obs: Vec<f32> = (0..snap.obs_len())
        .map(|i| (i % 97) as f32 / 97.0)
        .collect();
    let mut sink = 0;
    let mut times: Vec<f64> = (0..calls.max(1))
        .map(|_| {
            let t = std::time::Instant::now();
            sink += snap.greedy(&obs);
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    println!("median {:.3} ms per call ({sink})", times[times.len() / 2]);
    Ok(())
}
