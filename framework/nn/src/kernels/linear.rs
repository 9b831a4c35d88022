//! The fully-connected layer `y = act(x · wᵀ + b)` on a batch, forward and backward.
//!
//! Rows of the batch are split over the worker threads (or, for a single row, the output
//! features); the weight gradient is split by output feature, each thread reducing over the whole
//! batch, so no partial sums are needed.

use super::activation::Activation;
use super::gemm::{matmul_on, Layout};
use super::layout::transpose;
use crate::bf16::Isa;
use crate::float::Float;
use crate::threads;

/// Weights of at least this many elements (and no more outputs than inputs) are multiplied
/// between two transpositions, the faster orientation for them.
const TRANSPOSED_FROM: usize = 1 << 20;

/// Batches up to this size are computed by splitting output features over the threads.
const SPLIT_FEATURES_BELOW: usize = 4;

/// `y (n × out) = act(x (n × in) · wᵀ + b)`, with `w` of shape `out × in`.
///
/// Every matrix product runs on `isa` ([`Isa::F32`], or a bf16 path: both operands rounded to
/// bf16, f32 accumulation; see [`crate::bf16`]).
pub fn linear_forward<E: Float>(isa: Isa, x: &[E], w: &[E], b: &[E], act: Activation, y: &mut [E]) {
    let out = b.len();
    let inp = w.len() / out.max(1);
    assert_eq!(w.len(), out * inp);
    let n = x.len() / inp.max(1);
    assert_eq!(x.len(), n * inp);
    assert_eq!(y.len(), n * out);
    let threads = threads::num_threads();
    if n < SPLIT_FEATURES_BELOW && threads > 1 && out >= 64 {
        // One row at a time, output features split over the threads.
        for r in 0..n {
            let xr = &x[r * inp..(r + 1) * inp];
            let yr = &mut y[r * out..(r + 1) * out];
            let ranges = threads::ranges(out, threads);
            let parts = threads::split_mut(yr, &ranges, 1);
            threads::map(ranges.into_iter().zip(parts).collect(), |(range, yp)| {
                let wp = &w[range.start * inp..range.end * inp];
                // ypᵀ (f × 1) = wp (f × in) · xrᵀ (in × 1)
                matmul_on(
                    isa,
                    (range.len(), 1, inp),
                    yp,
                    Layout::col_major(range.len()),
                    false,
                    wp,
                    Layout::row_major(inp),
                    xr,
                    Layout::col_major(inp),
                );
                yp.iter_mut()
                    .zip(&b[range])
                    .for_each(|(v, bias)| *v += *bias);
                act.apply(yp);
            });
        }
        return;
    }
    let ranges = threads::ranges(n, threads);
    let parts = threads::split_mut(y, &ranges, out);
    threads::map(ranges.into_iter().zip(parts).collect(), |(range, yp)| {
        let rows = range.len();
        let xp = &x[range.start * inp..range.end * inp];
        if inp < out || inp * out < TRANSPOSED_FROM {
            // Narrow inputs or small weights: the transpositions below would cost more than they
            // save. (This is also the orientation of the batch-1 path, so small networks give
            // the same values one observation at a time as in a batch.)
            // ypᵀ (out × rows) = w (out × in) · xpᵀ (in × rows)
            matmul_on(
                isa,
                (out, rows, inp),
                yp,
                Layout::col_major(out),
                false,
                w,
                Layout::row_major(inp),
                xp,
                Layout::col_major(inp),
            );
        } else {
            // ypᵀ (out × rows) = w (out × in) · xpᵀ (in × rows), all three row-major: with the
            // two transpositions the faster product for a large weight (fc1 of the Nature CNN).
            let mut xt = vec![E::ZERO; rows * inp];
            transpose(xp, rows, inp, &mut xt);
            let mut yt = vec![E::ZERO; out * rows];
            matmul_on(
                isa,
                (out, rows, inp),
                &mut yt,
                Layout::row_major(rows),
                false,
                w,
                Layout::row_major(inp),
                &xt,
                Layout::row_major(rows),
            );
            transpose(&yt, out, rows, yp);
        }
        for row in yp.chunks_mut(out) {
            row.iter_mut().zip(b).for_each(|(v, bias)| *v += *bias);
        }
        act.apply(yp);
    });
}

/// Gradients of [`linear_forward`] (before its activation): given `dy` (`n × out`), adds `∂/∂w`
/// into `dw`, `∂/∂b` into `db`, and writes `∂/∂x` into `dx` when it is given.
///
/// Every matrix product runs on `isa` ([`Isa::F32`], or a bf16 path: both operands rounded to
/// bf16, f32 accumulation; see [`crate::bf16`]).
pub fn linear_backward<E: Float>(
    isa: Isa,
    x: &[E],
    w: &[E],
    dy: &[E],
    dx: Option<&mut [E]>,
    dw: &mut [E],
    db: &mut [E],
) {
    let out = db.len();
    let inp = w.len() / out.max(1);
    let n = x.len() / inp.max(1);
    assert_eq!(dy.len(), n * out);
    assert_eq!(dw.len(), w.len());
    let threads = threads::num_threads();
    if let Some(dx) = dx {
        assert_eq!(dx.len(), x.len());
        let ranges = threads::ranges(n, threads);
        let parts = threads::split_mut(dx, &ranges, inp);
        threads::map(ranges.into_iter().zip(parts).collect(), |(range, dxp)| {
            let dyp = &dy[range.start * out..range.end * out];
            // dxpᵀ (in × rows) = wᵀ (in × out) · dypᵀ (out × rows)
            matmul_on(
                isa,
                (inp, range.len(), out),
                dxp,
                Layout::col_major(inp),
                false,
                w,
                Layout::col_major(inp),
                dyp,
                Layout::col_major(out),
            );
        });
    }
    let ranges = threads::ranges(out, threads);
    let dw_parts = threads::split_mut(dw, &ranges, inp);
    let db_parts = threads::split_mut(db, &ranges, 1);
    let items: Vec<_> = ranges
        .into_iter()
        .zip(dw_parts.into_iter().zip(db_parts))
        .collect();
    threads::map(items, |(range, (dwp, dbp))| {
        // dwp (f × in) += dyᵀ[range] (f × n) · x (n × in)
        let dy_cols = &dy[range.start..];
        matmul_on(
            isa,
            (range.len(), inp, n),
            dwp,
            Layout::row_major(inp),
            true,
            dy_cols,
            Layout::col_major(out),
            x,
            Layout::row_major(inp),
        );
        for (f, acc) in dbp.iter_mut().enumerate() {
            let mut s = E::ZERO;
            for r in 0..n {
                s += dy[r * out + range.start + f];
            }
            *acc += s;
        }
    });
}
