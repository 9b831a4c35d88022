//! Single-thread time of im2col / col2im per image on the Nature CNN and VAE geometries.
//!
//! `cargo run --release -p rlrt-nn --example im2col_times [-- FILTER]`

use rlrt_nn::kernels::im2col::{col2im, im2col, ConvGeometry};
use rlrt_nn::kernels::im2row::{im2row, row2im};
use rlrt_nn::kernels::layout::ImageLayout;
use std::time::Instant;

fn main() {
    let geoms = [
        ("q.conv1", 4, 96, 8, 4),
        ("q.conv2", 32, 23, 4, 2),
        ("q.conv3", 64, 10, 3, 1),
        ("v.enc1", 3, 64, 4, 2),
        ("v.enc2", 32, 31, 4, 2),
        ("v.enc3", 64, 14, 4, 2),
        ("v.enc4", 128, 6, 4, 2),
        ("v.dec1", 128, 5, 5, 2),
        ("v.dec2", 64, 13, 5, 2),
        ("v.dec3", 32, 30, 6, 2),
        ("v.dec4", 3, 64, 6, 2),
    ];
    for (name, c, hw, k, s) in geoms {
        if let Some(f) = std::env::args().nth(1) {
            if !name.contains(&f) {
                continue;
            }
        }
        let g = ConvGeometry::new(c, (hw, hw), k, s, 0).unwrap();
        let x: Vec<f32> = (0..g.input_len()).map(|i| i as f32).collect();
        let mut cols = vec![0f32; g.patch_len() * g.positions()];
        let mut scratch = Vec::new();
        let reps = 200;
        let mut ti = f64::MAX;
        for _ in 0..15 {
            let t = Instant::now();
            for _ in 0..reps {
                im2col(&g, &x, &mut cols, g.positions(), 0, &mut scratch);
            }
            ti = ti.min(t.elapsed().as_secs_f64() / reps as f64 * 1e6);
        }
        let mut xx = x.clone();
        let mut tc = f64::MAX;
        for _ in 0..15 {
            let t = Instant::now();
            for _ in 0..reps {
                col2im(&g, &cols, g.positions(), 0, &mut xx, &mut scratch);
            }
            tc = tc.min(t.elapsed().as_secs_f64() / reps as f64 * 1e6);
        }
        let mut tr = [f64::MAX; 2];
        for (l, layout) in [ImageLayout::ChannelsFirst, ImageLayout::ChannelsLast]
            .into_iter()
            .enumerate()
        {
            for _ in 0..15 {
                let t = Instant::now();
                for _ in 0..reps {
                    im2row(&g, layout, &x, 0..g.positions(), &mut cols);
                }
                tr[l] = tr[l].min(t.elapsed().as_secs_f64() / reps as f64 * 1e6);
            }
        }
        let mut tb = f64::MAX;
        for _ in 0..15 {
            let t = Instant::now();
            for _ in 0..reps {
                row2im(&g, ImageLayout::ChannelsLast, &cols, &mut xx);
            }
            tb = tb.min(t.elapsed().as_secs_f64() / reps as f64 * 1e6);
        }
        println!("{name:8} im2row channels-first {:7.1} us, channels-last {:7.1} us, row2im channels-last {tb:7.1} us", tr[0], tr[1]);
        let gemm_us = 2.0 * (g.patch_len() * g.positions()) as f64 * 64.0 / 120e9 * 1e6;
        println!("{name:8} cols {:7} elems  im2col {ti:7.1} us  col2im {tc:7.1} us   (gemm at 120 GF/s with 64 out ch: {gemm_us:.1} us)", g.patch_len() * g.positions());
    }
}
