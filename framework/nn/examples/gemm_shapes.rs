//! Single-thread GFLOP/s of gemm on the convolution shapes, in the layouts the kernels use, for
//! one image and for several side by side.
//!
//! `cargo run --release -p rlrt-nn --example gemm_shapes`
use rlrt_nn::kernels::gemm::{matmul, Layout};
use std::time::Instant;

fn bench(m: usize, n: usize, k: usize, dl: Layout, ll: Layout, rl: Layout) -> f64 {
    let a: Vec<f32> = (0..m * k).map(|i| (i % 13) as f32 * 0.1).collect();
    let b: Vec<f32> = (0..k * n).map(|i| (i % 7) as f32 * 0.1).collect();
    let mut c = vec![0f32; m * n];
    let reps = (1e9 / (2.0 * (m * n * k) as f64)).max(3.0) as usize;
    let mut best = f64::MAX;
    for _ in 0..3 {
        let t = Instant::now();
        for _ in 0..reps {
            matmul((m, n, k), &mut c, dl, true, &a, ll, &b, rl);
        }
        best = best.min(t.elapsed().as_secs_f64() / reps as f64);
    }
    2.0 * (m * n * k) as f64 / best / 1e9
}

fn main() {
    use Layout as L;
    // (name, o, kp, pos)
    for (name, o, kp, pos) in [
        ("conv1", 32, 256, 529),
        ("conv2", 64, 512, 100),
        ("conv3", 64, 576, 64),
        ("enc2", 64, 512, 196),
        ("dec3T", 32, 1152, 900),
    ] {
        for imgs in [1usize, 2, 4, 10, 16] {
            let m = pos * imgs;
            if m > 6000 {
                continue;
            }
            let f = bench(o, m, kp, L::row_major(m), L::row_major(kp), L::row_major(m));
            let dw = bench(kp, o, m, L::col_major(kp), L::row_major(m), L::col_major(m));
            let dw2 = bench(o, kp, m, L::row_major(kp), L::row_major(m), L::col_major(m));
            let dx = bench(kp, m, o, L::row_major(m), L::col_major(kp), L::row_major(m));
            println!("{name:6} imgs {imgs:3} (m={m:5}) fwd {f:6.1}  dw {dw:6.1} (alt {dw2:6.1})  dx {dx:6.1}");
        }
    }
}
