//! Times every layer kernel of the Nature CNN and the VAE at B = 128 (forward, backward), with
//! the thread count from `T` (default 2), the batch from `N` (default 128) and an optional name
//! filter. The book's performance chapter quotes its output.
//!
//! `T=2 cargo bench -p rlrt-nn --bench layers [-- FILTER]`

use rlrt_nn::kernels::activation::Activation;
use rlrt_nn::kernels::conv::*;
use rlrt_nn::kernels::conv_transpose::*;
use rlrt_nn::kernels::geometry::ConvGeometry;
use rlrt_nn::kernels::layout::ImageLayout;
use rlrt_nn::kernels::linear::*;
use rlrt_nn::Isa;
use std::time::Instant;

fn time(mut f: impl FnMut()) -> f64 {
    f();
    let mut t: Vec<f64> = (0..7)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[3]
}

fn v(n: usize) -> Vec<f32> {
    (0..n)
        .map(|i| ((i * 7919) % 1000) as f32 / 1000.0 - 0.5)
        .collect()
}

/// The name filter: the first argument that is not the `--bench` flag `cargo bench` passes.
fn filter() -> Option<String> {
    std::env::args().skip(1).find(|a| a != "--bench")
}

/// Whether the layer `name` passes the name filter (every layer passes without one).
fn wanted(name: &str) -> bool {
    filter().is_none_or(|f| name.contains(&f))
}

/// The convolutions of the Nature CNN and the VAE: (name, channels, hw, out, k, s, p,
/// transposed).
type ConvLayer = (&'static str, usize, usize, usize, usize, usize, usize, bool);

/// Every convolution timed, in the order printed.
const CONVS: [ConvLayer; 11] = [
    ("q.conv1", 4, 96, 32, 8, 4, 0, false),
    ("q.conv2", 32, 23, 64, 4, 2, 0, false),
    ("q.conv3", 64, 10, 64, 3, 1, 0, false),
    ("v.enc1", 3, 64, 32, 4, 2, 0, false),
    ("v.enc2", 32, 31, 64, 4, 2, 0, false),
    ("v.enc3", 64, 14, 128, 4, 2, 0, false),
    ("v.enc4", 128, 6, 256, 4, 2, 0, false),
    // transposed: geometry of the adjoint conv (output image channels × size), in = in_channels
    ("v.dec1", 128, 5, 1024, 5, 2, 0, true),
    ("v.dec2", 64, 13, 128, 5, 2, 0, true),
    ("v.dec3", 32, 30, 64, 6, 2, 0, true),
    ("v.dec4", 3, 64, 32, 6, 2, 0, true),
];

/// Every linear layer timed, in the order printed: (name, inputs, outputs).
const LINEARS: [(&str, usize, usize); 4] = [
    ("q.fc1", 4096, 512),
    ("q.out", 512, 20),
    ("v.mu", 1024, 128),
    ("v.dec_fc", 128, 1024),
];

fn main() {
    rlrt_nn::threads::set_num_threads(std::env::var("T").map(|t| t.parse().unwrap()).unwrap_or(2))
        .unwrap();
    let n: usize = std::env::var("N")
        .map(|v| v.parse().unwrap())
        .unwrap_or(128);
    let mut total = 0.0;
    for (name, c, hw, o, k, s, p, tr) in CONVS {
        if !wanted(name) {
            continue;
        }
        let g = ConvGeometry::new(c, (hw, hw), k, s, p).unwrap();
        if !tr {
            total += bench_conv(name, &g, o, n);
        } else {
            bench_conv_transpose(name, &g, o, n);
        }
    }
    for (name, i, o) in LINEARS {
        if !wanted(name) {
            continue;
        }
        let t = bench_linear(name, i, o, n);
        if name.starts_with("q.") {
            total += t;
        }
    }
    println!("dqn layers fwd+bwd(dx) sum: {total:.1} ms (+ target fwd)");
}

/// Times and prints convolution `name` (geometry `g`, `o` output channels, batch `n`): forward,
/// backward with and without the input gradient. Gives forward + backward with it, in ms.
fn bench_conv(name: &str, g: &ConvGeometry, o: usize, n: usize) -> f64 {
    let flops = 2.0 * (o * g.patch_len() * g.positions() * n) as f64;
    let x = v(n * g.input_len());
    let w = v(o * g.patch_len());
    let b = v(o);
    let mut y = vec![0f32; n * o * g.positions()];
    // The Nature CNN's and the encoder's first layer read channels-first observations,
    // the others channels-last activations; the last one writes channels-first.
    let first = name.ends_with("conv1") || name.ends_with("enc1");
    let last = name.ends_with("conv3") || name.ends_with("enc4");
    let xl = if first {
        ImageLayout::ChannelsFirst
    } else {
        ImageLayout::ChannelsLast
    };
    let yl = if last {
        ImageLayout::ChannelsFirst
    } else {
        ImageLayout::ChannelsLast
    };
    let f = time(|| conv2d_forward(Isa::F32, g, &x, xl, &w, &b, Activation::Relu, &mut y, yl));
    let mut dx = vec![0f32; x.len()];
    let mut dw = vec![0f32; w.len()];
    let mut db = vec![0f32; o];
    let bd = time(|| {
        conv2d_backward(
            Isa::F32,
            g,
            &x,
            xl,
            &w,
            &y,
            yl,
            Some(&mut dx),
            &mut dw,
            &mut db,
        )
    });
    let bn = time(|| conv2d_backward(Isa::F32, g, &x, xl, &w, &y, yl, None, &mut dw, &mut db));
    println!(
        "{name:8} fwd {f:7.2} ms ({:5.1} GF/s)  bwd+dx {bd:7.2} ({:5.1})  bwd-dx {bn:7.2} ({:5.1})",
        flops / f / 1e6,
        2.0 * flops / bd / 1e6,
        flops / bn / 1e6
    );
    f + bd
}

/// Times and prints transposed convolution `name` (`g`: the geometry of its adjoint
/// convolution, `o` its input channels; batch `n`): forward, backward with the input gradient.
fn bench_conv_transpose(name: &str, g: &ConvGeometry, o: usize, n: usize) {
    let flops = 2.0 * (o * g.patch_len() * g.positions() * n) as f64;
    // x: n × o(in_channels) × positions
    let x = v(n * o * g.positions());
    let w = v(o * g.patch_len());
    let b = v(g.channels);
    let mut y = vec![0f32; n * g.input_len()];
    // The layouts a Sequential gives the decoder: channels-last between dec2, dec3, dec4.
    let (cf, cl) = (ImageLayout::ChannelsFirst, ImageLayout::ChannelsLast);
    let (xl, yl) = match name {
        "v.dec1" => (cf, cf),
        "v.dec2" => (cf, cl),
        "v.dec4" => (cl, cf),
        _ => (cl, cl),
    };
    let f = time(|| {
        conv_transpose2d_forward(Isa::F32, g, &x, xl, &w, &b, Activation::Relu, &mut y, yl)
    });
    let mut dx = vec![0f32; x.len()];
    let mut dw = vec![0f32; w.len()];
    let mut db = vec![0f32; g.channels];
    let bd = time(|| {
        conv_transpose2d_backward(
            Isa::F32,
            g,
            &x,
            xl,
            &w,
            &y,
            yl,
            Some(&mut dx),
            &mut dw,
            &mut db,
        )
    });
    println!(
        "{name:8} fwd {f:7.2} ms ({:5.1} GF/s)  bwd+dx {bd:7.2} ({:5.1})",
        flops / f / 1e6,
        2.0 * flops / bd / 1e6
    );
}

/// Times and prints linear layer `name` (`i` inputs, `o` outputs, batch `n`): forward,
/// backward with the input gradient. Gives their sum, in ms.
fn bench_linear(name: &str, i: usize, o: usize, n: usize) -> f64 {
    let flops = 2.0 * (i * o * n) as f64;
    let x = v(n * i);
    let w = v(o * i);
    let b = v(o);
    let mut y = vec![0f32; n * o];
    let f = time(|| linear_forward(Isa::F32, &x, &w, &b, Activation::Relu, &mut y));
    let mut dx = vec![0f32; x.len()];
    let mut dw = vec![0f32; w.len()];
    let mut db = vec![0f32; o];
    let bd = time(|| linear_backward(Isa::F32, &x, &w, &y, Some(&mut dx), &mut dw, &mut db));
    println!(
        "{name:8} fwd {f:7.2} ms ({:5.1} GF/s)  bwd+dx {bd:7.2} ({:5.1})",
        flops / f / 1e6,
        2.0 * flops / bd / 1e6
    );
    f + bd
}
