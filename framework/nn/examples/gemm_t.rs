//! Single-thread GFLOP/s of gemm in the orientations of the im2row convolution (channels-last
//! output), for the Nature CNN and VAE encoder layers at about 256 patch rows.
//!
//! `cargo run --release -p rlrt-nn --example gemm_t`

use rlrt_nn::kernels::gemm::{matmul, Layout};
use std::time::Instant;
fn t(f: &mut dyn FnMut()) -> f64 {
    let mut best = f64::MAX;
    for _ in 0..10 {
        let s = Instant::now();
        for _ in 0..50 {
            f();
        }
        best = best.min(s.elapsed().as_secs_f64() / 50.0);
    }
    best * 1e6
}
fn main() {
    use Layout as L;
    for (name, o, kp, pos) in [
        ("conv1", 32usize, 256usize, 529usize),
        ("conv2", 64, 512, 100),
        ("conv3", 64, 576, 64),
        ("enc1", 32, 48, 961),
        ("enc2", 64, 512, 196),
        ("enc3", 128, 1024, 36),
        ("enc4", 256, 2048, 4),
    ] {
        let imgs = (256usize).div_ceil(pos).max(1);
        let m = imgs * pos;
        let cols: Vec<f32> = (0..kp * m).map(|i| (i % 7) as f32).collect();
        let w: Vec<f32> = (0..o * kp).map(|i| (i % 5) as f32).collect();
        let mut y = vec![0f32; o * m];
        let mut dw = vec![0f32; o * kp];
        let mut dc = vec![0f32; kp * m];
        let fl = 2.0 * (o * kp * m) as f64 / 1e3;
        let f = t(&mut || {
            matmul(
                (m, o, kp),
                &mut y,
                L::row_major(o),
                false,
                &cols,
                L::row_major(kp),
                &w,
                L::row_major(o),
            )
        });
        let dwt = t(&mut || {
            matmul(
                (o, kp, m),
                &mut dw,
                L::row_major(kp),
                true,
                &y,
                L::col_major(o),
                &cols,
                L::row_major(kp),
            )
        });
        let dwt2 = t(&mut || {
            matmul(
                (kp, o, m),
                &mut dw,
                L::row_major(o),
                true,
                &cols,
                L::col_major(kp),
                &y,
                L::row_major(o),
            )
        });
        let dx = t(&mut || {
            matmul(
                (m, kp, o),
                &mut dc,
                L::row_major(kp),
                false,
                &y,
                L::row_major(o),
                &w,
                L::row_major(kp),
            )
        });
        println!("{name:6} imgs {imgs:3} rows {m:5}: fwd {:6.1} GF/s  dW {:6.1} (dWT {:6.1})  dcols {:6.1}", fl / f, fl / dwt, fl / dwt2, fl / dx);
    }
}
