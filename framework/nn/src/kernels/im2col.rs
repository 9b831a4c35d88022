//! Patch unfolding: `im2col` turns one image into the matrix of its convolution patches, `col2im`
//! adds such a matrix back onto an image (the adjoint). Square kernels, one stride and one zero
//! padding for both axes.
//!
//! The patch matrix has one row per `(channel, ky, kx)` — the order of a flattened `O × I × k × k`
//! weight row — and one column per output position `(oy, ox)`. A caller may place several images
//! side by side in one wider matrix: `ld` is its row length, `col0` this image's first column.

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

    /// The output columns `lo..hi` whose input column `ox·stride + kx − padding` is inside the
    /// image, for kernel column `kx`.
    fn valid_columns(&self, kx: usize) -> (usize, usize) {
        let (s, p) = (self.stride, self.padding);
        let lo = if kx >= p { 0 } else { (p - kx).div_ceil(s) };
        let hi = (self.width + p)
            .saturating_sub(kx)
            .div_ceil(s)
            .min(self.out_w);
        (lo.min(hi), hi)
    }
}

/// Writes the patch matrix of image `x` into columns `col0..col0 + positions` of `cols`
/// (rows of length `ld`). `scratch` is reused between calls (strided convolutions only).
///
/// With a stride `s > 1`, each padded input row is first split into its `s` phases (every
/// `s`-th element); a patch row then reads `out_w` consecutive elements of one phase, so every
/// copy is contiguous.
pub fn im2col<E: Float>(
    g: &ConvGeometry,
    x: &[E],
    cols: &mut [E],
    ld: usize,
    col0: usize,
    scratch: &mut Vec<E>,
) {
    assert_eq!(x.len(), g.input_len());
    if g.stride == 1 {
        return im2col_unit_stride(g, x, cols, ld, col0);
    }
    let (k, s, p) = (g.kernel, g.stride, g.padding);
    let (h, w, ow) = (g.height, g.width, g.out_w);
    // Phase `r` of padded row `iy` holds padded[iy][j·s + r] for j < phase_len.
    let phase_len = (w + 2 * p).div_ceil(s);
    let row_len = s * phase_len;
    scratch.clear();
    scratch.resize(g.channels * h * row_len, E::ZERO);
    for (src, dst) in x.chunks_exact(w).zip(scratch.chunks_exact_mut(row_len)) {
        for r in 0..s {
            // Padded positions j ≡ r (mod s) with p ≤ j < p + w, i.e. source index j − p.
            let first = (r + s - p % s) % s;
            if first >= w {
                continue;
            }
            let phase = &mut dst[r * phase_len + (first + p) / s..(r + 1) * phase_len];
            for (d, v) in phase.iter_mut().zip(src[first..].iter().step_by(s)) {
                *d = *v;
            }
        }
    }
    for c in 0..g.channels {
        let plane = &scratch[c * h * row_len..(c + 1) * h * row_len];
        for ky in 0..k {
            for kx in 0..k {
                let row = (c * k + ky) * k + kx;
                let dst_row = &mut cols[row * ld + col0..row * ld + col0 + g.positions()];
                let (phase, shift) = (kx % s, kx / s);
                for oy in 0..g.out_h {
                    let dst = &mut dst_row[oy * ow..(oy + 1) * ow];
                    let iy = (oy * s + ky) as isize - p as isize;
                    if iy < 0 || iy >= h as isize {
                        dst.fill(E::ZERO);
                        continue;
                    }
                    let start = iy as usize * row_len + phase * phase_len + shift;
                    dst.copy_from_slice(&plane[start..start + ow]);
                }
            }
        }
    }
}

fn im2col_unit_stride<E: Float>(g: &ConvGeometry, x: &[E], cols: &mut [E], ld: usize, col0: usize) {
    let (k, p) = (g.kernel, g.padding);
    let (h, w, ow) = (g.height, g.width, g.out_w);
    for c in 0..g.channels {
        let plane = &x[c * h * w..(c + 1) * h * w];
        for ky in 0..k {
            for kx in 0..k {
                let row = (c * k + ky) * k + kx;
                let (lo, hi) = g.valid_columns(kx);
                let dst_row = &mut cols[row * ld + col0..row * ld + col0 + g.positions()];
                for oy in 0..g.out_h {
                    let dst = &mut dst_row[oy * ow..(oy + 1) * ow];
                    let iy = (oy + ky) as isize - p as isize;
                    if iy < 0 || iy >= h as isize {
                        dst.fill(E::ZERO);
                        continue;
                    }
                    let src = &plane[iy as usize * w..(iy as usize + 1) * w];
                    dst[..lo].fill(E::ZERO);
                    dst[hi..].fill(E::ZERO);
                    if hi > lo {
                        let first = lo + kx - p;
                        dst[lo..hi].copy_from_slice(&src[first..first + hi - lo]);
                    }
                }
            }
        }
    }
}

/// Adds columns `col0..col0 + positions` of the patch matrix `cols` (rows of length `ld`) back
/// onto image `x`: the adjoint of [`im2col`]. `scratch` is reused between calls.
///
/// With a stride `s > 1` the sums are gathered in the phase-split layout of [`im2col`]
/// (contiguous adds) and then written back to `x`.
pub fn col2im<E: Float>(
    g: &ConvGeometry,
    cols: &[E],
    ld: usize,
    col0: usize,
    x: &mut [E],
    scratch: &mut Vec<E>,
) {
    assert_eq!(x.len(), g.input_len());
    if g.stride == 1 {
        return col2im_unit_stride(g, cols, ld, col0, x);
    }
    let (k, s, p) = (g.kernel, g.stride, g.padding);
    let (h, w, ow) = (g.height, g.width, g.out_w);
    let phase_len = (w + 2 * p).div_ceil(s);
    let row_len = s * phase_len;
    scratch.clear();
    scratch.resize(g.channels * h * row_len, E::ZERO);
    for c in 0..g.channels {
        let plane = &mut scratch[c * h * row_len..(c + 1) * h * row_len];
        for ky in 0..k {
            for kx in 0..k {
                let row = (c * k + ky) * k + kx;
                let src_row = &cols[row * ld + col0..row * ld + col0 + g.positions()];
                let (phase, shift) = (kx % s, kx / s);
                for oy in 0..g.out_h {
                    let iy = (oy * s + ky) as isize - p as isize;
                    if iy < 0 || iy >= h as isize {
                        continue;
                    }
                    let start = iy as usize * row_len + phase * phase_len + shift;
                    for (d, v) in plane[start..start + ow]
                        .iter_mut()
                        .zip(&src_row[oy * ow..(oy + 1) * ow])
                    {
                        *d += *v;
                    }
                }
            }
        }
    }
    for (dst, src) in x.chunks_exact_mut(w).zip(scratch.chunks_exact(row_len)) {
        for r in 0..s {
            let first = (r + s - p % s) % s;
            if first >= w {
                continue;
            }
            let phase = &src[r * phase_len + (first + p) / s..(r + 1) * phase_len];
            for (d, v) in dst[first..].iter_mut().step_by(s).zip(phase) {
                *d += *v;
            }
        }
    }
}

fn col2im_unit_stride<E: Float>(g: &ConvGeometry, cols: &[E], ld: usize, col0: usize, x: &mut [E]) {
    let (k, p) = (g.kernel, g.padding);
    let (h, w, ow) = (g.height, g.width, g.out_w);
    for c in 0..g.channels {
        let plane = &mut x[c * h * w..(c + 1) * h * w];
        for ky in 0..k {
            for kx in 0..k {
                let row = (c * k + ky) * k + kx;
                let (lo, hi) = g.valid_columns(kx);
                if hi <= lo {
                    continue;
                }
                let src_row = &cols[row * ld + col0..row * ld + col0 + g.positions()];
                for oy in 0..g.out_h {
                    let iy = (oy + ky) as isize - p as isize;
                    if iy < 0 || iy >= h as isize {
                        continue;
                    }
                    let src = &src_row[oy * ow + lo..oy * ow + hi];
                    let dst = &mut plane[iy as usize * w..(iy as usize + 1) * w];
                    let first = lo + kx - p;
                    for (d, v) in dst[first..first + hi - lo].iter_mut().zip(src) {
                        *d += *v;
                    }
                }
            }
        }
    }
}
