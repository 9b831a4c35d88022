//! The im2col + gemm kernels against direct convolutions, for several geometries.

mod common;

use common::{max_rel_err, naive_conv2d, naive_conv_transpose2d, random, rng};
use rlrt_nn::kernels::conv::{conv2d_forward, conv_transpose2d_forward};
use rlrt_nn::kernels::im2col::ConvGeometry;
use rlrt_nn::kernels::linear::linear_forward;
use rlrt_nn::Activation;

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
];

#[test]
fn conv2d_matches_direct_convolution() {
    let mut r = rng(1);
    for &(c, h, w, o, k, s, p, n) in GEOMETRIES {
        let g = ConvGeometry::new(c, (h, w), k, s, p).unwrap();
        let x = random(n * c * h * w, &mut r);
        let wt = random(o * c * k * k, &mut r);
        let b = random(o, &mut r);
        let mut y = vec![0.0; n * o * g.positions()];
        conv2d_forward(&g, &x, &wt, &b, Activation::Identity, &mut y);
        let expected = naive_conv2d(&x, (n, c, h, w), &wt, &b, k, s, p);
        let err = max_rel_err(&y, &expected, 1e-6);
        assert!(
            err < 1e-10,
            "geometry {:?}: max rel err {err}",
            (c, h, w, o, k, s, p, n)
        );
    }
}

#[test]
fn conv_transpose2d_matches_direct_transposed_convolution() {
    let mut r = rng(2);
    for &(o, _, _, ci, k, s, p, n) in GEOMETRIES {
        for (h, w) in [(1, 1), (5, 4), (6, 6)] {
            let (oh, ow) = ((h - 1) * s + k, (w - 1) * s + k);
            if oh <= 2 * p || ow <= 2 * p {
                continue;
            }
            let g = ConvGeometry::new(o, (oh - 2 * p, ow - 2 * p), k, s, p).unwrap();
            assert_eq!((g.out_h, g.out_w), (h, w));
            let x = random(n * ci * h * w, &mut r);
            let wt = random(ci * o * k * k, &mut r);
            let b = random(o, &mut r);
            let mut y = vec![0.0; n * g.input_len()];
            conv_transpose2d_forward(&g, &x, &wt, &b, Activation::Identity, &mut y);
            let expected = naive_conv_transpose2d(&x, (n, ci, h, w), &wt, &b, k, s, p);
            let err = max_rel_err(&y, &expected, 1e-6);
            assert!(
                err < 1e-10,
                "transposed geometry {:?}: max rel err {err}",
                (ci, h, w, o, k, s, p, n)
            );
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
        linear_forward(&x, &w, &b, Activation::Relu, &mut y);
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
