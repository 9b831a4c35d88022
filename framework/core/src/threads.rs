//! The run's thread count: how many threads rlrt's parallel work may use when nothing sets it.

/// The environment variable that sets the worker-thread count (a positive integer; default: the
/// cores available to the process).
pub const THREADS_ENV: &str = "RLRT_THREADS";

/// The run's threads: `RLRT_THREADS` when it holds a positive integer, else the cores available
/// to the process.
pub fn default_threads() -> usize {
    std::env::var(THREADS_ENV)
        .ok()
        .and_then(|v| v.trim().parse::<usize>().ok())
        .filter(|&n| n >= 1)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}
