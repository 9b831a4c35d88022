//! Shared test helpers: direct (loop) convolutions as references, random data, error measures.
#![allow(dead_code)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A seeded generator.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// `n` values uniform in [-1, 1].
pub fn random(n: usize, rng: &mut impl Rng) -> Vec<f64> {
    (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect()
}

/// Direct 2-D convolution: x (n, c, h, w), w (o, c, k, k), b (o) → (n, o, oh, ow).
#[allow(clippy::too_many_arguments)]
pub fn naive_conv2d(
    x: &[f64],
    (n, c, h, wd): (usize, usize, usize, usize),
    w: &[f64],
    b: &[f64],
    k: usize,
    s: usize,
    p: usize,
) -> Vec<f64> {
    let o = b.len();
    let oh = (h + 2 * p - k) / s + 1;
    let ow = (wd + 2 * p - k) / s + 1;
    let mut y = vec![0.0; n * o * oh * ow];
    for ni in 0..n {
        for oc in 0..o {
            for oy in 0..oh {
                for ox in 0..ow {
                    let mut acc = b[oc];
                    for ci in 0..c {
                        for ky in 0..k {
                            for kx in 0..k {
                                let iy = (oy * s + ky) as isize - p as isize;
                                let ix = (ox * s + kx) as isize - p as isize;
                                if iy >= 0 && ix >= 0 && (iy as usize) < h && (ix as usize) < wd {
                                    acc += x[((ni * c + ci) * h + iy as usize) * wd + ix as usize]
                                        * w[((oc * c + ci) * k + ky) * k + kx];
                                }
                            }
                        }
                    }
                    y[((ni * o + oc) * oh + oy) * ow + ox] = acc;
                }
            }
        }
    }
    y
}

/// Direct 2-D transposed convolution: x (n, i, h, w), w (i, o, k, k), b (o) →
/// (n, o, (h−1)s − 2p + k, (w−1)s − 2p + k).
#[allow(clippy::too_many_arguments)]
pub fn naive_conv_transpose2d(
    x: &[f64],
    (n, ci, h, wd): (usize, usize, usize, usize),
    w: &[f64],
    b: &[f64],
    k: usize,
    s: usize,
    p: usize,
) -> Vec<f64> {
    let o = b.len();
    let oh = (h - 1) * s + k - 2 * p;
    let ow = (wd - 1) * s + k - 2 * p;
    let mut y = vec![0.0; n * o * oh * ow];
    for ni in 0..n {
        for oc in 0..o {
            for v in &mut y[(ni * o + oc) * oh * ow..(ni * o + oc + 1) * oh * ow] {
                *v = b[oc];
            }
        }
        for ic in 0..ci {
            for iy in 0..h {
                for ix in 0..wd {
                    let xv = x[((ni * ci + ic) * h + iy) * wd + ix];
                    for oc in 0..o {
                        for ky in 0..k {
                            for kx in 0..k {
                                let oy = (iy * s + ky) as isize - p as isize;
                                let ox = (ix * s + kx) as isize - p as isize;
                                if oy >= 0 && ox >= 0 && (oy as usize) < oh && (ox as usize) < ow {
                                    y[((ni * o + oc) * oh + oy as usize) * ow + ox as usize] +=
                                        xv * w[((ic * o + oc) * k + ky) * k + kx];
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    y
}

/// Largest `|a − b| / max(|a|, |b|, floor)`.
pub fn max_rel_err(a: &[f64], b: &[f64], floor: f64) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / x.abs().max(y.abs()).max(floor))
        .fold(0.0, f64::max)
}
