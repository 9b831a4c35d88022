//! The worker threads the kernels split their work over.
//!
//! Every kernel divides its work into a fixed number of parts (the thread count), each writing a
//! disjoint part of the output; partial sums (weight gradients) are added in part order. So results
//! depend on the thread count only, never on thread timing.

use std::ops::Range;
use std::sync::{Arc, RwLock};

use rayon::prelude::*;

/// Elements per work item of the parallel element-wise passes (optimiser updates, gradient
/// norms, zeroing): a fixed size, so sums over the items do not depend on the thread count.
pub(crate) const ELEMENTWISE_CHUNK: usize = 1 << 16;

/// The environment variable that sets the worker-thread count when [`set_num_threads`] was
/// never called, and the count used then (see [`rlrt_core::threads`]).
pub use rlrt_core::threads::{default_threads, THREADS_ENV};

static POOL: RwLock<Option<Arc<rayon::ThreadPool>>> = RwLock::new(None);

/// Sets the number of worker threads every kernel uses from now on (at least 1).
pub fn set_num_threads(n: usize) -> anyhow::Result<()> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(n.max(1))
        .thread_name(|i| format!("rlrt-nn-{i}"))
        .build()?;
    *POOL.write().unwrap_or_else(|e| e.into_inner()) = Some(Arc::new(pool));
    Ok(())
}

/// The number of worker threads the kernels use.
pub fn num_threads() -> usize {
    pool().current_num_threads()
}

fn pool() -> Arc<rayon::ThreadPool> {
    if let Some(p) = POOL.read().unwrap_or_else(|e| e.into_inner()).as_ref() {
        return p.clone();
    }
    let mut guard = POOL.write().unwrap_or_else(|e| e.into_inner());
    guard
        .get_or_insert_with(|| {
            Arc::new(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(default_threads())
                    .thread_name(|i| format!("rlrt-nn-{i}"))
                    .build()
                    .expect("cannot start the rlrt-nn worker threads"),
            )
        })
        .clone()
}

/// Splits `0..n` into at most `parts` contiguous, balanced, non-empty ranges.
pub(crate) fn ranges(n: usize, parts: usize) -> Vec<Range<usize>> {
    let parts = parts.clamp(1, n.max(1));
    (0..parts)
        .map(|p| (n * p / parts)..(n * (p + 1) / parts))
        .filter(|r| !r.is_empty() || n == 0)
        .collect()
}

/// Runs `f` on one of the worker threads, so that the kernels it calls split their work without
/// waking a sleeping thread for each of them (batch-1 inference calls many small kernels).
pub(crate) fn run<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    pool().install(f)
}

/// Runs `f` on every item, in parallel on the worker threads, and returns the results in order.
pub(crate) fn map<I: Send, R: Send>(items: Vec<I>, f: impl Fn(I) -> R + Sync + Send) -> Vec<R> {
    if items.len() <= 1 {
        return items.into_iter().map(f).collect();
    }
    pool().install(|| items.into_par_iter().map(f).collect())
}

/// Runs `f` on matching parts of `dst` and `src` (same length), one part per worker thread.
pub(crate) fn zip_parts<E: Send + Sync>(
    dst: &mut [E],
    src: &[E],
    f: impl Fn(&mut [E], &[E]) + Sync + Send,
) {
    assert_eq!(dst.len(), src.len());
    let ranges = ranges(dst.len(), num_threads());
    let parts = split_mut(dst, &ranges, 1);
    map(ranges.into_iter().zip(parts).collect(), |(r, d)| {
        f(d, &src[r])
    });
}

/// Splits `data` into consecutive slices of `unit * range.len()` elements, one per range.
pub(crate) fn split_mut<'a, E>(
    mut data: &'a mut [E],
    ranges: &[Range<usize>],
    unit: usize,
) -> Vec<&'a mut [E]> {
    let mut out = Vec::with_capacity(ranges.len());
    for r in ranges {
        let (head, tail) = data.split_at_mut(r.len() * unit);
        out.push(head);
        data = tail;
    }
    out
}
