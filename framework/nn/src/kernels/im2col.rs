//! Patch unfolding: `im2col` turns one image into the matrix of its convolution patches, `col2im`
//! sums such a matrix back into an image (the adjoint). Square kernels, one stride and one zero
//! padding for both axes.
//!
//! The patch matrix has one row per `(channel, ky, kx)` — the order of a flattened `O × I × k × k`
//! weight row — and one column per output position `(oy, ox)`.
//!
//! Both go through the image's *phase planes*: the zero-padded image split by stride phase, so
//! that plane `(c, ry, rx)` holds `padded[c][Y·s + ry][X·s + rx]` at `Y·ws + X`. In that layout
//! every row of a patch-matrix row is one contiguous run of `out_w` elements, `ws` apart. Those
//! runs are short (2–31 elements in the networks here), so they are copied in whole chunks of
//! [`CHUNK`] elements where the buffers have room, instead of one `memcpy` call each: that made
//! `im2col` 2.5–4× faster on the Nature CNN's layers (`examples/im2col_times.rs`).

use crate::float::Float;

/// The shape of a 2-D convolution over one image: input `channels × height × width`, a square
/// `kernel`, `stride` and zero `padding`; output positions `out_h × out_w`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConvGeometry {
    /// Input channels.
    pub channels: usize,
    /// Input height.
    pub height: usize,
    /// Input width.
    pub width: usize,
    /// Kernel size (square).
    pub kernel: usize,
    /// Stride (both axes).
    pub stride: usize,
    /// Zero padding (both axes, both sides).
    pub padding: usize,
    /// Output height, `(height + 2·padding − kernel) / stride + 1`.
    pub out_h: usize,
    /// Output width.
    pub out_w: usize,
}

impl ConvGeometry {
    /// The geometry of a convolution, or an error when the kernel does not fit the padded input.
    pub fn new(
        channels: usize,
        (height, width): (usize, usize),
        kernel: usize,
        stride: usize,
        padding: usize,
    ) -> anyhow::Result<ConvGeometry> {
        anyhow::ensure!(
            kernel > 0 && stride > 0,
            "kernel and stride must be positive"
        );
        anyhow::ensure!(
            height + 2 * padding >= kernel && width + 2 * padding >= kernel,
            "kernel {kernel} larger than the padded input {height}x{width} (padding {padding})"
        );
        Ok(ConvGeometry {
            channels,
            height,
            width,
            kernel,
            stride,
            padding,
            out_h: (height + 2 * padding - kernel) / stride + 1,
            out_w: (width + 2 * padding - kernel) / stride + 1,
        })
    }

    /// Elements of one input image.
    pub fn input_len(&self) -> usize {
        self.channels * self.height * self.width
    }

    /// Rows of the patch matrix: `channels · kernel²`.
    pub fn patch_len(&self) -> usize {
        self.channels * self.kernel * self.kernel
    }

    /// Columns of the patch matrix: output positions.
    pub fn positions(&self) -> usize {
        self.out_h * self.out_w
    }

    /// Rows and columns of each phase plane: the padded size divided by the stride, rounded up.
    fn phase_dims(&self) -> (usize, usize) {
        let (s, p) = (self.stride, self.padding);
        (
            (self.height + 2 * p).div_ceil(s),
            (self.width + 2 * p).div_ceil(s),
        )
    }

    /// Elements of one phase plane.
    fn phase_plane_len(&self) -> usize {
        let (hs, ws) = self.phase_dims();
        hs * ws
    }

    /// Elements of all phase planes of one image, plus [`CHUNK`] of slack for chunked reads.
    fn phase_planes_len(&self) -> usize {
        self.channels * self.stride * self.stride * self.phase_plane_len() + CHUNK
    }

    /// Calls `f(row, start)` for every patch row `(c, ky, kx)` (in order) with the position in the
    /// phase planes where its run for output row 0 starts. No divisions in the loop: they cost
    /// more than the copies on the small layers.
    fn for_each_patch_row(&self, mut f: impl FnMut(usize, usize)) {
        let (s, k) = (self.stride, self.kernel);
        let (_, ws) = self.phase_dims();
        let plane_len = self.phase_plane_len();
        let ky_offsets: Vec<usize> = (0..k)
            .map(|ky| (ky % s) * s * plane_len + (ky / s) * ws)
            .collect();
        let kx_offsets: Vec<usize> = (0..k).map(|kx| (kx % s) * plane_len + kx / s).collect();
        let mut row = 0;
        for c in 0..self.channels {
            let c_offset = c * s * s * plane_len;
            for &ky_offset in &ky_offsets {
                for &kx_offset in &kx_offsets {
                    f(row, c_offset + ky_offset + kx_offset);
                    row += 1;
                }
            }
        }
    }
}

/// Elements a short run is copied in at a time (one 256-bit move for `f32`).
pub const CHUNK: usize = 8;

/// Runs at least this long are copied with `copy_from_slice` (one `memcpy` each).
const LONG_RUN: usize = 32;

/// Where each image row and each column phase lands in the phase planes, computed once per call
/// (divisions cost more than the copies on the small layers).
struct PhaseMap {
    /// Offset of image row `(c, iy)` in the planes, for phase `rx = 0`, in memory order.
    rows: Vec<usize>,
    /// For each column phase `rx`: the first source column, and the offset of its first cell.
    columns: Vec<Option<(usize, usize)>>,
}

impl PhaseMap {
    fn new(g: &ConvGeometry) -> PhaseMap {
        let (s, p, w) = (g.stride, g.padding, g.width);
        let (_, ws) = g.phase_dims();
        let plane_len = g.phase_plane_len();
        let rows = (0..g.channels)
            .flat_map(|c| {
                (0..g.height).map(move |iy| {
                    let (ry, y) = ((iy + p) % s, (iy + p) / s);
                    (c * s + ry) * s * plane_len + y * ws
                })
            })
            .collect();
        let columns = (0..s)
            .map(|rx| {
                // The first source column ix with (ix + p) mod s = rx.
                let first = (rx + s - p % s) % s;
                (first < w).then_some((first, rx * plane_len + (first + p) / s))
            })
            .collect();
        PhaseMap { rows, columns }
    }
}

/// Writes image `x`, zero-padded and split by stride phase, into `planes` (resized to fit).
fn split_phases<E: Float>(g: &ConvGeometry, x: &[E], planes: &mut Vec<E>) {
    let (s, p, w) = (g.stride, g.padding, g.width);
    planes.resize(g.phase_planes_len(), E::ZERO);
    if p > 0 {
        // Only the padding must read as zero; without padding every cell read is written below.
        planes.fill(E::ZERO);
    }
    let map = PhaseMap::new(g);
    for (src, &row) in x.chunks_exact(w).zip(&map.rows) {
        for &(first, offset) in map.columns.iter().flatten() {
            let dst = &mut planes[row + offset..];
            if s == 1 {
                dst[..w].copy_from_slice(src);
            } else {
                for (d, v) in dst.iter_mut().zip(src[first..].iter().step_by(s)) {
                    *d = *v;
                }
            }
        }
    }
}

/// The inverse of [`split_phases`]: writes the in-image cells of `planes` back into `x`.
fn merge_phases<E: Float>(g: &ConvGeometry, planes: &[E], x: &mut [E]) {
    let (s, w) = (g.stride, g.width);
    let map = PhaseMap::new(g);
    for (dst, &row) in x.chunks_exact_mut(w).zip(&map.rows) {
        for &(first, offset) in map.columns.iter().flatten() {
            let src = &planes[row + offset..];
            if s == 1 {
                dst.copy_from_slice(&src[..w]);
            } else {
                for (d, v) in dst[first..].iter_mut().step_by(s).zip(src) {
                    *d = *v;
                }
            }
        }
    }
}

/// Copies `runs` runs of `len` elements, `stride` apart in `src`, back to back into `dst`.
///
/// A short run is copied in whole chunks of [`CHUNK`] elements when both slices have room, which
/// writes up to `CHUNK − 1` elements past its end: into the next run, which is written after it.
#[inline(always)]
fn copy_runs<E: Float>(dst: &mut [E], src: &[E], stride: usize, runs: usize, len: usize) {
    if len == 1 {
        for (r, d) in dst.iter_mut().enumerate() {
            *d = src[r * stride];
        }
        return;
    }
    if len >= LONG_RUN {
        for (r, d) in dst.chunks_exact_mut(len).enumerate() {
            d.copy_from_slice(&src[r * stride..r * stride + len]);
        }
        return;
    }
    let padded = len.next_multiple_of(CHUNK);
    for r in 0..runs {
        let (d0, s0) = (r * len, r * stride);
        if d0 + padded <= dst.len() && s0 + padded <= src.len() {
            for j in (0..padded).step_by(CHUNK) {
                dst[d0 + j..d0 + j + CHUNK].copy_from_slice(&src[s0 + j..s0 + j + CHUNK]);
            }
        } else {
            // Element by element: a `memcpy` call costs more than these few elements.
            for (d, v) in dst[d0..d0 + len].iter_mut().zip(&src[s0..s0 + len]) {
                *d = *v;
            }
        }
    }
}

/// Adds the runs of `src` (back to back, `len` elements each) onto runs `stride` apart in `dst`.
#[inline(always)]
fn add_runs<E: Float>(dst: &mut [E], src: &[E], stride: usize, len: usize) {
    for (r, run) in src.chunks_exact(len).enumerate() {
        for (d, v) in dst[r * stride..r * stride + len].iter_mut().zip(run) {
            *d += *v;
        }
    }
}

/// Writes the patch matrix of image `x` into columns `col0..col0 + positions` of `cols` (rows of
/// length `ld`). `planes` is scratch space, reused between calls.
pub fn im2col<E: Float>(
    g: &ConvGeometry,
    x: &[E],
    cols: &mut [E],
    ld: usize,
    col0: usize,
    planes: &mut Vec<E>,
) {
    assert_eq!(x.len(), g.input_len());
    let pos = g.positions();
    assert!(col0 + pos <= ld && cols.len() >= g.patch_len() * ld);
    split_phases(g, x, planes);
    let (_, ws) = g.phase_dims();
    let (runs, len) = (g.out_h, g.out_w);
    g.for_each_patch_row(|row, start| {
        let dst = &mut cols[row * ld + col0..row * ld + col0 + pos];
        copy_runs(dst, &planes[start..], ws, runs, len);
    });
}

/// Writes into image `x` the sum, over patches, of columns `col0..col0 + positions` of the patch
/// matrix `cols` (rows of length `ld`): the adjoint of [`im2col`]. `planes` is scratch space.
pub fn col2im<E: Float>(
    g: &ConvGeometry,
    cols: &[E],
    ld: usize,
    col0: usize,
    x: &mut [E],
    planes: &mut Vec<E>,
) {
    assert_eq!(x.len(), g.input_len());
    let pos = g.positions();
    assert!(col0 + pos <= ld && cols.len() >= g.patch_len() * ld);
    planes.clear();
    planes.resize(g.phase_planes_len(), E::ZERO);
    let (_, ws) = g.phase_dims();
    let len = g.out_w;
    g.for_each_patch_row(|row, start| {
        let src = &cols[row * ld + col0..row * ld + col0 + pos];
        add_runs(&mut planes[start..], src, ws, len);
    });
    merge_phases(g, planes, x);
}
