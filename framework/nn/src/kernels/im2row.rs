//! Patch rows: `im2row` writes the patches of a batch of images as the rows of a matrix, one row
//! per output position; `row2im` sums such rows back into an image (the adjoint).
//!
//! With one row per position, the rows of consecutive images stack into one matrix without any
//! gathering, and the product `rows · Wᵀ` is a channels-last output ([`super::conv`]).
//!
//! A patch row is a sequence of *runs*, each `kernel` consecutive input pixels of one kernel row:
//! for channels-first images, one run per `(c, ky)` of `kernel` values, in PyTorch's weight order
//! `(c, ky, kx)`; for channels-last images, one run per `ky` of `kernel · channels` values, in the
//! order `(ky, kx, c)` ([`patch_order`] maps it to PyTorch's). Pixels outside the image (padding)
//! read as zero.

use std::ops::Range;

use super::geometry::ConvGeometry;
use super::layout::ImageLayout;
use crate::float::Float;

/// Runs at least this long are copied with `copy_from_slice` (one `memcpy` each).
const LONG_RUN: usize = 32;

/// Elements a short run is copied in at a time (two 128-bit moves for `f32`): one call to
/// `memcpy` per run of a few elements cost more than the copy.
const CHUNK: usize = 8;

/// For each element of a patch row of an image in `layout`, the column of PyTorch's flattened
/// `O × C × k × k` weight it multiplies (`c·k² + ky·k + kx`).
pub fn patch_order(g: &ConvGeometry, layout: ImageLayout) -> Vec<usize> {
    let (c, k) = (g.channels, g.kernel);
    match layout {
        ImageLayout::ChannelsFirst => (0..g.patch_len()).collect(),
        ImageLayout::ChannelsLast => (0..k)
            .flat_map(|ky| (0..k).flat_map(move |kx| (0..c).map(move |ci| (ci * k + ky) * k + kx)))
            .collect(),
    }
}

/// The runs of a patch row: values per pixel, and each run's `(channel plane offset, ky)`.
struct Runs {
    values_per_pixel: usize,
    runs: Vec<(usize, usize)>,
}

impl Runs {
    fn new(g: &ConvGeometry, layout: ImageLayout) -> Runs {
        let (c, k, plane) = (g.channels, g.kernel, g.height * g.width);
        match layout {
            ImageLayout::ChannelsFirst => Runs {
                values_per_pixel: 1,
                runs: (0..c)
                    .flat_map(|ci| (0..k).map(move |ky| (ci * plane, ky)))
                    .collect(),
            },
            ImageLayout::ChannelsLast => Runs {
                values_per_pixel: c,
                runs: (0..k).map(|ky| (0, ky)).collect(),
            },
        }
    }
}

/// Output position `(oy, ox)` of each patch row in turn, without a division per row.
struct Positions {
    oy: usize,
    ox: usize,
    out_w: usize,
}

impl Positions {
    fn starting_at(g: &ConvGeometry, position: usize) -> Positions {
        Positions {
            oy: position / g.out_w,
            ox: position % g.out_w,
            out_w: g.out_w,
        }
    }

    /// Moves to the next position; true when that starts a new image.
    fn advance(&mut self, out_h: usize) -> bool {
        self.ox += 1;
        if self.ox == self.out_w {
            self.ox = 0;
            self.oy += 1;
            if self.oy == out_h {
                self.oy = 0;
                return true;
            }
        }
        false
    }
}

/// For output column `ox`: the first input column of its patch (may be negative with padding)
/// and the range of kernel columns that fall inside the image.
fn column_span(g: &ConvGeometry, ox: usize) -> (isize, usize, usize) {
    let ix0 = (ox * g.stride) as isize - g.padding as isize;
    let lo = (-ix0).max(0) as usize;
    let hi = (g.width as isize - ix0).clamp(0, g.kernel as isize) as usize;
    (ix0, lo.min(hi), hi)
}

/// Writes patch rows `rows` of the batch `x` (images in `layout`; row `r` is position
/// `r mod positions` of image `r / positions`) into `out`, one row of `patch_len` after another.
pub fn im2row<E: Float>(
    g: &ConvGeometry,
    layout: ImageLayout,
    x: &[E],
    rows: Range<usize>,
    out: &mut [E],
) {
    let (kp, pos, len) = (g.patch_len(), g.positions(), g.input_len());
    assert_eq!(out.len(), rows.len() * kp);
    assert!(rows.end * len <= x.len() * pos);
    let Runs {
        values_per_pixel: q,
        runs,
    } = Runs::new(g, layout);
    let (k, s, p, h, w) = (g.kernel, g.stride, g.padding, g.height, g.width);
    let run_len = k * q;
    let mut img = rows.start / pos.max(1);
    let mut at = Positions::starting_at(g, rows.start % pos.max(1));
    for r in 0..rows.len() {
        let xi = &x[img * len..(img + 1) * len];
        let (ix0, lo, hi) = column_span(g, at.ox);
        let iy0 = (at.oy * s) as isize - p as isize;
        let inside = lo == 0 && hi == k && iy0 >= 0 && iy0 as usize + k <= h;
        if inside {
            // The common case, kept tight: every run of the patch inside the image.
            let base = iy0 as usize * w * q + ix0 as usize * q;
            for (j, &(plane, ky)) in runs.iter().enumerate() {
                copy_run(
                    out,
                    r * kp + j * run_len,
                    xi,
                    plane + base + ky * w * q,
                    run_len,
                );
            }
            if at.advance(g.out_h) {
                img += 1;
            }
            continue;
        }
        for (j, &(plane, ky)) in runs.iter().enumerate() {
            let d0 = r * kp + j * run_len;
            let iy = (at.oy * s + ky) as isize - p as isize;
            if iy < 0 || iy >= h as isize || hi == lo {
                out[d0..d0 + run_len].fill(E::ZERO);
                continue;
            }
            let row_start = plane + iy as usize * w * q;
            if lo == 0 && hi == k {
                copy_run(out, d0, xi, row_start + ix0 as usize * q, run_len);
            } else {
                out[d0..d0 + lo * q].fill(E::ZERO);
                out[d0 + hi * q..d0 + run_len].fill(E::ZERO);
                let s0 = row_start + (ix0 + lo as isize) as usize * q;
                out[d0 + lo * q..d0 + hi * q].copy_from_slice(&xi[s0..s0 + (hi - lo) * q]);
            }
        }
        if at.advance(g.out_h) {
            img += 1;
        }
    }
}

/// Copies `len` elements from `src[s0..]` to `dst[d0..]`. A short run is copied in whole chunks of
/// [`CHUNK`] elements when both slices have room, writing up to `CHUNK − 1` elements past its end:
/// into the runs after it, which [`im2row`] writes later.
#[inline(always)]
fn copy_run<E: Float>(dst: &mut [E], d0: usize, src: &[E], s0: usize, len: usize) {
    let padded = len.next_multiple_of(CHUNK);
    if len >= LONG_RUN {
        dst[d0..d0 + len].copy_from_slice(&src[s0..s0 + len]);
    } else if d0 + padded <= dst.len() && s0 + padded <= src.len() {
        for j in (0..padded).step_by(CHUNK) {
            dst[d0 + j..d0 + j + CHUNK].copy_from_slice(&src[s0 + j..s0 + j + CHUNK]);
        }
    } else {
        for (d, v) in dst[d0..d0 + len].iter_mut().zip(&src[s0..s0 + len]) {
            *d = *v;
        }
    }
}

/// Writes into image `x` (in `layout`) the sum over its patches of the patch rows `rows`
/// (`positions × patch_len`): the adjoint of [`im2row`] for one image.
pub fn row2im<E: Float>(g: &ConvGeometry, layout: ImageLayout, rows: &[E], x: &mut [E]) {
    let (kp, pos) = (g.patch_len(), g.positions());
    assert_eq!(rows.len(), pos * kp);
    assert_eq!(x.len(), g.input_len());
    x.fill(E::ZERO);
    let Runs {
        values_per_pixel: q,
        runs,
    } = Runs::new(g, layout);
    let (k, s, p, h, w) = (g.kernel, g.stride, g.padding, g.height, g.width);
    let run_len = k * q;
    let mut at = Positions::starting_at(g, 0);
    for r in 0..pos {
        let (ix0, lo, hi) = column_span(g, at.ox);
        for (j, &(plane, ky)) in runs.iter().enumerate() {
            let iy = (at.oy * s + ky) as isize - p as isize;
            if iy < 0 || iy >= h as isize || hi == lo {
                continue;
            }
            let d0 = plane + iy as usize * w * q + (ix0 + lo as isize) as usize * q;
            let s0 = r * kp + j * run_len + lo * q;
            let n = (hi - lo) * q;
            for (d, v) in x[d0..d0 + n].iter_mut().zip(&rows[s0..s0 + n]) {
                *d += *v;
            }
        }
        at.advance(g.out_h);
    }
}
