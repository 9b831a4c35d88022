//! Batched 2-D transposed convolution (gemm + col2im), forward and backward, channels-first.
//!
//! The batch is split into one contiguous range of images per worker thread; each thread walks its
//! range in chunks of images whose patch matrices, side by side, have at least [`CHUNK_COLUMNS`]
//! columns: layers with many output positions go image by image, straight into their output,
//! and small ones (down to one position per image in the VAE decoder) still get a product wide
//! enough to be efficient. Weight and bias gradients are summed per thread and then added in
//! thread order.

use super::activation::Activation;
use super::conv::{add_into, optional_parts};
use super::gemm::{matmul, Layout};
use super::im2col::{col2im, im2col, ConvGeometry};
use crate::float::Float;
use crate::threads;

/// Least width (columns) of the patch matrix one thread works on at a time: per-image products
/// were as fast as wider ones from 64 columns on, and need no gathering or scattering copies
/// (`examples/gemm_shapes.rs`).
pub const CHUNK_COLUMNS: usize = 256;

fn chunk_images(positions: usize) -> usize {
    (CHUNK_COLUMNS / positions.max(1)).max(1)
}

/// Gathers plane `row` of each image in `images` (each `rows × len`) side by side:
/// `dst[row][j·len + i] = images[j][row·len + i]`.
/// Images `first..first + count` of `src` (each `rows × len`) as one `rows × count·len` matrix:
/// the images themselves for a single one, else gathered side by side into `buf`.
fn planes_side_by_side<'a, E: Float>(
    src: &'a [E],
    first: usize,
    count: usize,
    rows: usize,
    len: usize,
    buf: &'a mut [E],
) -> &'a [E] {
    if count == 1 {
        return &src[first * rows * len..(first + 1) * rows * len];
    }
    gather_planes(src, first, count, rows, len, buf);
    &buf[..rows * count * len]
}

fn gather_planes<E: Float>(
    src: &[E],
    first: usize,
    count: usize,
    rows: usize,
    len: usize,
    dst: &mut [E],
) {
    let ld = count * len;
    for j in 0..count {
        let img = &src[(first + j) * rows * len..(first + j + 1) * rows * len];
        for r in 0..rows {
            dst[r * ld + j * len..r * ld + (j + 1) * len]
                .copy_from_slice(&img[r * len..(r + 1) * len]);
        }
    }
}

/// The inverse of [`gather_planes`]: `dst[j][row·len + i] = src[row][j·len + i]`.
/// `out = a · b` for `a` (rows × kp, row-major) and `b` (kp × count·pos, row-major), where `out`
/// holds `count` planes of rows × pos (one per image): written straight into `out` for a single
/// image, otherwise through `tmp` (rows × count·pos) and a scatter into the planes.
fn matmul_planes<E: Float>(
    (rows, kp): (usize, usize),
    count: usize,
    pos: usize,
    a: &[E],
    b: &[E],
    tmp: &mut [E],
    out: &mut [E],
) {
    let m = count * pos;
    let dst: &mut [E] = if count == 1 { out } else { &mut *tmp };
    matmul(
        (rows, m, kp),
        dst,
        Layout::row_major(m),
        false,
        a,
        Layout::row_major(kp),
        b,
        Layout::row_major(m),
    );
    if count > 1 {
        scatter_planes(tmp, count, rows, pos, out);
    }
}

fn scatter_planes<E: Float>(src: &[E], count: usize, rows: usize, len: usize, dst: &mut [E]) {
    let ld = count * len;
    for j in 0..count {
        let img = &mut dst[j * rows * len..(j + 1) * rows * len];
        for r in 0..rows {
            img[r * len..(r + 1) * len]
                .copy_from_slice(&src[r * ld + j * len..r * ld + (j + 1) * len]);
        }
    }
}

/// `y = act(conv_transpose2d(x, w) + b)` for a batch of images.
///
/// `g` is the geometry of the *adjoint* convolution, the one from the output back to the input:
/// `g.channels × g.height × g.width` is the output image (`O × H' × W'`), `g.out_h × g.out_w` the
/// input's spatial size. `x`: `n × I × g.out_h × g.out_w`; `w`: `I × O × k × k`; `b`: `O`.
pub fn conv_transpose2d_forward<E: Float>(
    g: &ConvGeometry,
    x: &[E],
    w: &[E],
    b: &[E],
    act: Activation,
    y: &mut [E],
) {
    let (kp, pos, o) = (g.patch_len(), g.positions(), g.channels);
    assert_eq!(b.len(), o);
    let ci = w.len() / kp;
    assert_eq!(w.len(), ci * kp);
    let n = x.len() / (ci * pos);
    assert_eq!(x.len(), n * ci * pos);
    assert_eq!(y.len(), n * g.input_len());
    let ranges = threads::ranges(n, threads::num_threads());
    let parts = threads::split_mut(y, &ranges, g.input_len());
    threads::map(ranges.into_iter().zip(parts).collect(), |(range, y)| {
        let nb = chunk_images(pos).min(range.len());
        let mut scratch = Vec::<E>::new();
        let mut cols = vec![E::ZERO; kp * nb * pos];
        let mut xc = if nb > 1 {
            vec![E::ZERO; ci * nb * pos]
        } else {
            Vec::new()
        };
        let mut i = range.start;
        while i < range.end {
            let count = nb.min(range.end - i);
            let m = count * pos;
            let xc = planes_side_by_side(x, i, count, ci, pos, &mut xc);
            // cols (kp × m) = wᵀ (kp × ci) · xc (ci × m)
            matmul(
                (kp, m, ci),
                &mut cols,
                Layout::row_major(m),
                false,
                w,
                Layout::col_major(kp),
                xc,
                Layout::row_major(m),
            );
            for j in 0..count {
                let k0 = (i - range.start + j) * g.input_len();
                let img = &mut y[k0..k0 + g.input_len()];
                col2im(g, &cols, m, j * pos, img, &mut scratch);
                let plane = g.height * g.width;
                for (c, bias) in b.iter().enumerate() {
                    img[c * plane..(c + 1) * plane]
                        .iter_mut()
                        .for_each(|v| *v += *bias);
                }
                act.apply(img);
            }
            i += count;
        }
    });
}

/// Gradients of [`conv_transpose2d_forward`] (before its activation): given `dy`, adds `∂/∂w`
/// into `dw`, `∂/∂b` into `db`, and writes `∂/∂x` into `dx` when it is given.
pub fn conv_transpose2d_backward<E: Float>(
    g: &ConvGeometry,
    x: &[E],
    w: &[E],
    dy: &[E],
    dx: Option<&mut [E]>,
    dw: &mut [E],
    db: &mut [E],
) {
    let (kp, pos, o) = (g.patch_len(), g.positions(), g.channels);
    let ci = w.len() / kp;
    let n = x.len() / (ci * pos);
    assert_eq!(dy.len(), n * g.input_len());
    assert_eq!(dw.len(), w.len());
    let ranges = threads::ranges(n, threads::num_threads());
    let dx_parts = optional_parts(dx, &ranges, ci * pos);
    let partials = threads::map(
        ranges.into_iter().zip(dx_parts).collect(),
        |(range, mut dx)| {
            let nb = chunk_images(pos).min(range.len());
            let mut scratch = Vec::<E>::new();
            let mut pdw = vec![E::ZERO; w.len()];
            let mut pdb = vec![E::ZERO; o];
            let mut dcols = vec![E::ZERO; kp * nb * pos];
            let mut xc = if nb > 1 {
                vec![E::ZERO; ci * nb * pos]
            } else {
                Vec::new()
            };
            let mut dxc = if nb > 1 && dx.is_some() {
                vec![E::ZERO; ci * nb * pos]
            } else {
                Vec::new()
            };
            let plane = g.height * g.width;
            let mut i = range.start;
            while i < range.end {
                let count = nb.min(range.end - i);
                let m = count * pos;
                for j in 0..count {
                    let img = &dy[(i + j) * g.input_len()..(i + j + 1) * g.input_len()];
                    im2col(g, img, &mut dcols, m, j * pos, &mut scratch);
                    for c in 0..o {
                        let mut s = E::ZERO;
                        for v in &img[c * plane..(c + 1) * plane] {
                            s += *v;
                        }
                        pdb[c] += s;
                    }
                }
                let xc = planes_side_by_side(x, i, count, ci, pos, &mut xc);
                // dwᵀ (kp × ci) += dcols (kp × m) · xcᵀ (m × ci)
                matmul(
                    (kp, ci, m),
                    &mut pdw,
                    Layout::col_major(kp),
                    true,
                    &dcols,
                    Layout::row_major(m),
                    xc,
                    Layout::col_major(m),
                );
                if let Some(dx) = dx.as_deref_mut() {
                    let out =
                        &mut dx[(i - range.start) * ci * pos..(i - range.start + count) * ci * pos];
                    // dxc (ci × m) = w (ci × kp) · dcols (kp × m)
                    matmul_planes((ci, kp), count, pos, w, &dcols, &mut dxc, out);
                }
                i += count;
            }
            (pdw, pdb)
        },
    );
    for (pdw, pdb) in partials {
        add_into(dw, &pdw);
        add_into(db, &pdb);
    }
}
