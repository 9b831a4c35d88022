//! Single-thread GFLOP/s of the fc1 (4096 → 512) products of the Nature CNN in each orientation.
//!
//! `cargo run --release -p rlrt-nn --example fc_orient`
use rlrt_nn::kernels::gemm::{matmul, Layout};
use std::time::Instant;
fn t(f: &mut dyn FnMut()) -> f64 {
    let mut best = f64::MAX;
    for _ in 0..10 {
        let s = Instant::now();
        for _ in 0..10 {
            f();
        }
        best = best.min(s.elapsed().as_secs_f64() / 10.0);
    }
    best * 1e6
}
fn main() {
    use Layout as L;
    let (rows, inp, out) = (64usize, 4096usize, 512usize);
    let x: Vec<f32> = (0..rows * inp).map(|i| (i % 7) as f32).collect();
    let w: Vec<f32> = (0..out * inp).map(|i| (i % 5) as f32).collect();
    let mut y = vec![0f32; rows * out];
    let fl = 2.0 * (rows * inp * out) as f64 / 1e3;
    let cur = t(&mut || {
        matmul(
            (out, rows, inp),
            &mut y,
            L::col_major(out),
            false,
            &w,
            L::row_major(inp),
            &x,
            L::col_major(inp),
        )
    });
    let alt = t(&mut || {
        matmul(
            (rows, out, inp),
            &mut y,
            L::row_major(out),
            false,
            &x,
            L::row_major(inp),
            &w,
            L::col_major(inp),
        )
    });
    let mut xt = vec![0f32; rows * inp];
    let mut yt = vec![0f32; rows * out];
    let allrow = t(&mut || {
        rlrt_nn::kernels::layout::transpose(&x, rows, inp, &mut xt);
        matmul(
            (out, rows, inp),
            &mut yt,
            L::row_major(rows),
            false,
            &w,
            L::row_major(inp),
            &xt,
            L::row_major(rows),
        );
        rlrt_nn::kernels::layout::transpose(&yt, out, rows, &mut y);
    });
    let allrow_only = t(&mut || {
        matmul(
            (out, rows, inp),
            &mut yt,
            L::row_major(rows),
            false,
            &w,
            L::row_major(inp),
            &xt,
            L::row_major(rows),
        )
    });
    println!(
        "all-row with transposes: {:.1} GF/s (product alone {:.1})",
        fl / allrow,
        fl / allrow_only
    );
    // dx (rows × inp) = dy (rows × out) · W (out × inp)
    let dy = y.clone();
    let mut dx = vec![0f32; rows * inp];
    let dx_cur = t(&mut || {
        matmul(
            (inp, rows, out),
            &mut dx,
            L::col_major(inp),
            false,
            &w,
            L::col_major(inp),
            &dy,
            L::col_major(out),
        )
    });
    let dx_row = t(&mut || {
        matmul(
            (rows, inp, out),
            &mut dx,
            L::row_major(inp),
            false,
            &dy,
            L::row_major(out),
            &w,
            L::row_major(inp),
        )
    });
    println!(
        "dx: current {:.1} GF/s, all-row {:.1} GF/s",
        fl / dx_cur,
        fl / dx_row
    );
    // dW (f × inp) += dyᵀ (f × n) · x (n × inp), f = 256 output features per thread, n = 128 rows
    let (f, n) = (256usize, 128usize);
    let x2: Vec<f32> = (0..n * inp).map(|i| (i % 7) as f32).collect();
    let dy2: Vec<f32> = (0..n * out).map(|i| (i % 3) as f32).collect();
    let mut dw = vec![0f32; f * inp];
    let fl2 = 2.0 * (f * n * inp) as f64 / 1e3;
    let dw_cur = t(&mut || {
        matmul(
            (f, inp, n),
            &mut dw,
            L::row_major(inp),
            true,
            &dy2,
            L::col_major(out),
            &x2,
            L::row_major(inp),
        )
    });
    let mut dyt = vec![0f32; n * out];
    let dw_t = t(&mut || {
        rlrt_nn::kernels::layout::transpose(&dy2, n, out, &mut dyt);
        matmul(
            (f, inp, n),
            &mut dw,
            L::row_major(inp),
            true,
            &dyt,
            L::row_major(n),
            &x2,
            L::row_major(inp),
        );
    });
    println!(
        "dW: current {:.1} GF/s, with dy transposed (all-row) {:.1} GF/s",
        fl2 / dw_cur,
        fl2 / dw_t
    );
    println!(
        "fwd current (yT col-major = W · xT): {:.1} GF/s; y row-major = x · WT: {:.1} GF/s",
        fl / cur,
        fl / alt
    );
}
