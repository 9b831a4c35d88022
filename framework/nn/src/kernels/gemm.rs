//! A bounds-checked matrix product on slices, backed by the `gemm` crate (AVX-512 with `x86-v4`).
//!
//! `gemm` is layout-sensitive: a row-major destination with a column-major right operand runs at
//! about half speed, so callers pick the orientation (`C` or `Cᵀ`) that avoids it.

use crate::bf16::gemm::matmul_bf16;
use crate::bf16::Isa;
use crate::float::Float;

/// How a matrix lies in its slice: element `(i, j)` is at `i * row_stride + j * col_stride`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Distance between consecutive rows.
    pub row_stride: usize,
    /// Distance between consecutive columns.
    pub col_stride: usize,
}

impl Layout {
    /// A row-major matrix with `cols` columns.
    pub fn row_major(cols: usize) -> Layout {
        Layout {
            row_stride: cols,
            col_stride: 1,
        }
    }

    /// A column-major matrix with `rows` rows (the transpose of a row-major `cols × rows` one).
    pub fn col_major(rows: usize) -> Layout {
        Layout {
            row_stride: 1,
            col_stride: rows,
        }
    }

    fn extent(self, rows: usize, cols: usize) -> usize {
        if rows == 0 || cols == 0 {
            0
        } else {
            (rows - 1) * self.row_stride + (cols - 1) * self.col_stride + 1
        }
    }
}

/// `dst (m×n) = [dst +] lhs (m×k) · rhs (k×n)` in f32 (or f64), single-threaded (callers split
/// the work): [`matmul_on`] with [`Isa::F32`].
#[allow(clippy::too_many_arguments)]
pub fn matmul<E: Float>(
    dims: (usize, usize, usize),
    dst: &mut [E],
    dst_layout: Layout,
    accumulate: bool,
    lhs: &[E],
    lhs_layout: Layout,
    rhs: &[E],
    rhs_layout: Layout,
) {
    matmul_on(
        Isa::F32,
        dims,
        dst,
        dst_layout,
        accumulate,
        lhs,
        lhs_layout,
        rhs,
        rhs_layout,
    )
}

/// `dst (m×n) = [dst +] lhs (m×k) · rhs (k×n)` on the product path `isa`, single-threaded
/// (callers split the work): [`Isa::F32`] on the `gemm` crate in the element type; a bf16 path
/// with bf16 operands and f32 accumulation ([`crate::bf16`]), for `f32` elements only.
///
/// With `accumulate` false, `dst` is overwritten. Panics if a slice is too short for its layout,
/// or on a bf16 path with elements other than `f32` (layers refuse that configuration).
#[allow(clippy::too_many_arguments)]
pub fn matmul_on<E: Float>(
    isa: Isa,
    (m, n, k): (usize, usize, usize),
    dst: &mut [E],
    dst_layout: Layout,
    accumulate: bool,
    lhs: &[E],
    lhs_layout: Layout,
    rhs: &[E],
    rhs_layout: Layout,
) {
    assert!(
        dst.len() >= dst_layout.extent(m, n),
        "matmul: dst too short"
    );
    assert!(
        lhs.len() >= lhs_layout.extent(m, k),
        "matmul: lhs too short"
    );
    assert!(
        rhs.len() >= rhs_layout.extent(k, n),
        "matmul: rhs too short"
    );
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            for i in 0..m {
                for j in 0..n {
                    dst[i * dst_layout.row_stride + j * dst_layout.col_stride] = E::ZERO;
                }
            }
        }
        return;
    }
    if isa.is_bf16() {
        let (Some(dst), Some(lhs), Some(rhs)) =
            (E::as_f32_mut(dst), E::as_f32(lhs), E::as_f32(rhs))
        else {
            panic!("bf16 products take f32 elements");
        };
        return matmul_bf16(
            isa,
            (m, n, k),
            dst,
            dst_layout,
            accumulate,
            lhs,
            lhs_layout,
            rhs,
            rhs_layout,
        );
    }
    // SAFETY: the asserts above keep every element the product touches inside the slices, and
    // `dst` is borrowed mutably so it cannot alias `lhs` or `rhs`.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            dst_layout.col_stride as isize,
            dst_layout.row_stride as isize,
            accumulate,
            lhs.as_ptr(),
            lhs_layout.col_stride as isize,
            lhs_layout.row_stride as isize,
            rhs.as_ptr(),
            rhs_layout.col_stride as isize,
            rhs_layout.row_stride as isize,
            E::ONE,
            E::ONE,
            false,
            false,
            false,
            gemm::Parallelism::None,
        )
    }
}
