//! The `env` benchmark: single-thread steps/s with the 96×96 state drawn every step.

use rlrt_core::bench::BenchRecord;

/// Runs the benchmark.
pub fn run() -> anyhow::Result<Vec<BenchRecord>> {
    Ok(Vec::new())
}
