//! The convolution kernels against direct convolutions, for several geometries and every layout.

mod common;

use common::{max_rel_err, naive_conv2d, naive_conv_transpose2d, random, rng};
use rlrt_nn::kernels::conv::{conv2d_backward, conv2d_forward};
use rlrt_nn::kernels::conv_transpose::{conv_transpose2d_backward, conv_transpose2d_forward};
use rlrt_nn::kernels::geometry::ConvGeometry;
use rlrt_nn::kernels::layout::{transpose_images, ImageLayout};
use rlrt_nn::kernels::linear::linear_forward;
use rlrt_nn::Activation;
use rlrt_nn::Isa;

/// (channels, height, width, out_channels, kernel, stride, padding, batch)
type Geometry = (usize, usize, usize, usize, usize, usize, usize, usize);

const GEOMETRIES: &[Geometry] = &[
    (3, 7, 9, 5, 3, 1, 0, 3),
    (2, 8, 8, 4, 4, 2, 1, 5),
    (4, 11, 6, 3, 5, 3, 2, 2),
    (1, 5, 5, 2, 5, 1, 0, 4),
    (4, 20, 20, 6, 8, 4, 0, 3),
    (3, 13, 13, 4, 4, 2, 0, 1),
    (2, 9, 7, 3, 3, 2, 1, 70),
    (4, 20, 20, 32, 8, 4, 0, 1),
    (3, 9, 9, 17, 3, 1, 1, 1),
    (2, 10, 11, 3, 6, 3, 0, 2),
];

/// The same images (each `channels × pixels`, channels-first) in `layout`.
fn in_layout(x: &[f64], channels: usize, pixels: usize, layout: ImageLayout) -> Vec<f64> {
    match layout {
        ImageLayout::ChannelsFirst => x.to_vec(),
        ImageLayout::ChannelsLast => {
            let mut out = vec![0.0; x.len()];
            transpose_images(x, channels, pixels, &mut out);
            out
        }
    }
}

const LAYOUTS: [ImageLayout; 2] = [ImageLayout::ChannelsFirst, ImageLayout::ChannelsLast];

#[test]
fn conv2d_matches_direct_convolution_in_every_layout() {
    let mut r = rng(1);
    for &(c, h, w, o, k, s, p, n) in GEOMETRIES {
        let g = ConvGeometry::new(c, (h, w), k, s, p).unwrap();
        let x = random(n * c * h * w, &mut r);
        let wt = random(o * c * k * k, &mut r);
        let b = random(o, &mut r);
        let expected = naive_conv2d(&x, (n, c, h, w), &wt, &b, k, s, p);
        for x_layout in LAYOUTS {
            for y_layout in LAYOUTS {
                let xl = in_layout(&x, c, h * w, x_layout);
                let mut y = vec![0.0; n * o * g.positions()];
                conv2d_forward(
                    Isa::F32,
                    &g,
                    &xl,
                    x_layout,
                    &wt,
                    &b,
                    Activation::Identity,
                    &mut y,
                    y_layout,
                );
                let expected = in_layout(&expected, o, g.positions(), y_layout);
                let err = max_rel_err(&y, &expected, 1e-6);
                assert!(
                    err < 1e-10,
                    "geometry {:?}, {x_layout:?} -> {y_layout:?}: max rel err {err}",
                    (c, h, w, o, k, s, p, n)
                );
            }
        }
    }
}

/// The networks' first layers in `f32` (the training precision) against the `f64` direct
/// convolution of the same values, in both output layouts.
#[test]
fn first_layer_convolutions_match_in_f32() {
    let mut r = rng(6);
    for (c, hw, k, s, n) in [
        (4, 96, 8, 4, 2),
        (3, 64, 4, 2, 2),
        (2, 20, 8, 4, 3),
        (1, 13, 4, 1, 2),
    ] {
        let g = ConvGeometry::new(c, (hw, hw), k, s, 0).unwrap();
        let x = random(n * g.input_len(), &mut r);
        let wt = random(32 * g.patch_len(), &mut r);
        let b = random(32, &mut r);
        let f32s = |v: &[f64]| v.iter().map(|v| *v as f32).collect::<Vec<f32>>();
        let (x32, w32, b32) = (f32s(&x), f32s(&wt), f32s(&b));
        let exact: Vec<f64> = x32.iter().map(|v| *v as f64).collect();
        let w_exact: Vec<f64> = w32.iter().map(|v| *v as f64).collect();
        let b_exact: Vec<f64> = b32.iter().map(|v| *v as f64).collect();
        let expected = naive_conv2d(&exact, (n, c, hw, hw), &w_exact, &b_exact, k, s, 0);
        for y_layout in LAYOUTS {
            let mut y = vec![0f32; n * 32 * g.positions()];
            let cf = ImageLayout::ChannelsFirst;
            conv2d_forward(
                Isa::F32,
                &g,
                &x32,
                cf,
                &w32,
                &b32,
                Activation::Identity,
                &mut y,
                y_layout,
            );
            let y64: Vec<f64> = y.iter().map(|v| *v as f64).collect();
            let expected = in_layout(&expected, 32, g.positions(), y_layout);
            // f32 rounding of sums of `patch_len` products of values in (-1, 1): well under
            // 1e-5 of √patch_len, the size of such a sum; a wrong weight or input is of order 1.
            let err = y64
                .iter()
                .zip(&expected)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            let bound = 1e-5 * (g.patch_len() as f64).sqrt();
            assert!(
                err < bound,
                "{:?} -> {y_layout:?}: max abs err {err} (bound {bound})",
                (c, hw, k, s, n)
            );
        }
    }
}

/// Checks that `backward` is the adjoint of `forward` (with zero bias): `<f(x; w), dy> =
/// <x, dx>`, `<f(x; w'), dy> = <w', dw>` for another weight `w'`, and that the bias gradient
/// sums `dy`. `forward(x, w, y)`; `backward(x, w, dy, dx, dw, db)`; sizes of x, w, y and the bias.
fn assert_adjoint(
    what: &str,
    (x_len, w_len, y_len, bias_len): (usize, usize, usize, usize),
    forward: impl Fn(&[f64], &[f64], &mut [f64]),
    backward: impl Fn(&[f64], &[f64], &[f64], &mut [f64], &mut [f64], &mut [f64]),
    r: &mut impl rand::Rng,
) {
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| a * b).sum::<f64>();
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-10 * a.abs().max(1.0);
    let (x, wt, dy) = (random(x_len, r), random(w_len, r), random(y_len, r));
    let mut y = vec![0.0; y_len];
    forward(&x, &wt, &mut y);
    let (mut dx, mut dw, mut db) = (vec![0.0; x_len], vec![0.0; w_len], vec![0.0; bias_len]);
    backward(&x, &wt, &dy, &mut dx, &mut dw, &mut db);
    let (lhs, rhs) = (dot(&y, &dy), dot(&x, &dx));
    assert!(close(lhs, rhs), "dx of {what}: {lhs} vs {rhs}");
    let other = random(w_len, r);
    forward(&x, &other, &mut y);
    let (lhs, rhs) = (dot(&y, &dy), dot(&other, &dw));
    assert!(close(lhs, rhs), "dw of {what}: {lhs} vs {rhs}");
    let (sum_db, sum_dy) = (db.iter().sum::<f64>(), dy.iter().sum::<f64>());
    assert!((sum_db - sum_dy).abs() < 1e-9, "db of {what}");
}

/// The backward pass is the adjoint of the forward pass, in every layout, to rounding.
#[test]
fn conv2d_backward_is_the_adjoint_in_every_layout() {
    let mut r = rng(4);
    for &(c, h, w, o, k, s, p, n) in GEOMETRIES {
        let g = ConvGeometry::new(c, (h, w), k, s, p).unwrap();
        let zero_bias = vec![0.0; o];
        for x_layout in LAYOUTS {
            for y_layout in LAYOUTS {
                let what = format!("{:?}", (c, h, w, o, k, s, p, n, x_layout, y_layout));
                let sizes = (
                    n * g.input_len(),
                    o * g.patch_len(),
                    n * o * g.positions(),
                    o,
                );
                let forward = |x: &[f64], wt: &[f64], y: &mut [f64]| {
                    let id = Activation::Identity;
                    conv2d_forward(Isa::F32, &g, x, x_layout, wt, &zero_bias, id, y, y_layout)
                };
                let backward = |x: &[f64],
                                wt: &[f64],
                                dy: &[f64],
                                dx: &mut [f64],
                                dw: &mut [f64],
                                db: &mut [f64]| {
                    conv2d_backward(
                        Isa::F32,
                        &g,
                        x,
                        x_layout,
                        wt,
                        dy,
                        y_layout,
                        Some(dx),
                        dw,
                        db,
                    )
                };
                assert_adjoint(&what, sizes, forward, backward, &mut r);
            }
        }
    }
}

/// Transposed geometries from [`GEOMETRIES`]: the adjoint convolution's geometry, input
/// channels, input size and batch.
fn transposed_geometries() -> Vec<(ConvGeometry, usize, (usize, usize), usize)> {
    let mut out = Vec::new();
    for &(o, _, _, ci, k, s, p, n) in GEOMETRIES {
        for (h, w) in [(1, 1), (5, 4), (6, 6)] {
            let (oh, ow) = ((h - 1) * s + k, (w - 1) * s + k);
            if oh <= 2 * p || ow <= 2 * p {
                continue;
            }
            let g = ConvGeometry::new(o, (oh - 2 * p, ow - 2 * p), k, s, p).unwrap();
            assert_eq!((g.out_h, g.out_w), (h, w));
            out.push((g, ci, (h, w), n));
        }
    }
    out
}

#[test]
fn conv_transpose2d_matches_direct_transposed_convolution_in_every_layout() {
    let mut r = rng(2);
    for (g, ci, (h, w), n) in transposed_geometries() {
        let (o, k, s, p) = (g.channels, g.kernel, g.stride, g.padding);
        let x = random(n * ci * h * w, &mut r);
        let wt = random(ci * o * k * k, &mut r);
        let b = random(o, &mut r);
        let expected = naive_conv_transpose2d(&x, (n, ci, h, w), &wt, &b, k, s, p);
        for x_layout in LAYOUTS {
            for y_layout in LAYOUTS {
                let xl = in_layout(&x, ci, h * w, x_layout);
                let mut y = vec![0.0; n * g.input_len()];
                conv_transpose2d_forward(
                    Isa::F32,
                    &g,
                    &xl,
                    x_layout,
                    &wt,
                    &b,
                    Activation::Identity,
                    &mut y,
                    y_layout,
                );
                let expected = in_layout(&expected, o, g.height * g.width, y_layout);
                let err = max_rel_err(&y, &expected, 1e-6);
                assert!(
                    err < 1e-10,
                    "transposed geometry {:?}, {x_layout:?} -> {y_layout:?}: max rel err {err}",
                    (ci, h, w, o, k, s, p, n)
                );
            }
        }
    }
}

/// As for `Conv2d`: the backward pass is the adjoint of the forward pass in every layout.
#[test]
fn conv_transpose2d_backward_is_the_adjoint_in_every_layout() {
    let mut r = rng(5);
    for (g, ci, (h, w), n) in transposed_geometries() {
        let o = g.channels;
        let zero_bias = vec![0.0; o];
        for x_layout in LAYOUTS {
            for y_layout in LAYOUTS {
                let what = format!(
                    "{:?}",
                    (ci, h, w, o, g.kernel, g.stride, g.padding, n, x_layout, y_layout)
                );
                let sizes = (n * ci * h * w, ci * g.patch_len(), n * g.input_len(), o);
                let forward = |x: &[f64], wt: &[f64], y: &mut [f64]| {
                    let id = Activation::Identity;
                    conv_transpose2d_forward(
                        Isa::F32,
                        &g,
                        x,
                        x_layout,
                        wt,
                        &zero_bias,
                        id,
                        y,
                        y_layout,
                    )
                };
                let backward = |x: &[f64],
                                wt: &[f64],
                                dy: &[f64],
                                dx: &mut [f64],
                                dw: &mut [f64],
                                db: &mut [f64]| {
                    conv_transpose2d_backward(
                        Isa::F32,
                        &g,
                        x,
                        x_layout,
                        wt,
                        dy,
                        y_layout,
                        Some(dx),
                        dw,
                        db,
                    )
                };
                assert_adjoint(&what, sizes, forward, backward, &mut r);
            }
        }
    }
}

#[test]
fn linear_matches_direct_product_and_fused_relu() {
    let mut r = rng(3);
    for (n, inp, out) in [(1, 70, 130), (2, 5, 64), (7, 33, 9), (130, 17, 300)] {
        let x = random(n * inp, &mut r);
        let w = random(out * inp, &mut r);
        let b = random(out, &mut r);
        let mut y = vec![0.0; n * out];
        linear_forward(Isa::F32, &x, &w, &b, Activation::Relu, &mut y);
        let mut expected = vec![0.0; n * out];
        for i in 0..n {
            for o in 0..out {
                let z: f64 = b[o]
                    + (0..inp)
                        .map(|j| x[i * inp + j] * w[o * inp + j])
                        .sum::<f64>();
                expected[i * out + o] = z.max(0.0);
            }
        }
        assert!(expected.contains(&0.0) && expected.iter().any(|v| *v > 0.0));
        let err = max_rel_err(&y, &expected, 1e-6);
        assert!(err < 1e-10, "linear {n}x{inp}->{out}: max rel err {err}");
    }
}
