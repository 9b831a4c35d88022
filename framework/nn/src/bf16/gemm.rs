//! The bf16 matrix product `dst (m×n) = [dst +] lhs (m×k) · rhs (k×n)` with f32 accumulation,
//! one accumulator per output element, in the order of `VDPBF16PS`.
//!
//! Both operands are rounded to bf16 ([`super::round`]) while they are packed: `lhs` row by row
//! (`k` rounded up to an even length with a zero), `rhs` in blocks of 16 columns, each pair of
//! rows `(2p, 2p + 1)` interleaved so that one lane's two elements sit together, as the
//! instruction reads them. Every output element is then
//! `dot(dst or +0, lhs row, rhs column)` of [`super::dot::dot`]: the pairs in order of `k`, the
//! odd element of each pair first. The emulated and the AVX512-BF16 kernels compute exactly
//! that, so they give the same bits.

use super::dot::{dot_pair, pair};
use super::isa::Isa;
use super::round::{flush_denormal, to_bf16_slice};
use crate::kernels::gemm::Layout;

/// Columns per block: the 16 f32 lanes of one 512-bit register.
pub(crate) const LANES: usize = 16;

/// The operands of one product, packed as bf16 bits.
pub(crate) struct Packed {
    /// `m` rows of `2·pairs` bf16 values (the lhs rows, zero-padded to an even length).
    pub(crate) lhs: Vec<u16>,
    /// `⌈n / 16⌉` blocks of `pairs` × 16 lanes × 2 bf16 values: element `2·lane + parity` of
    /// pair `p` is `rhs[2p + parity][16·block + lane]` (zero past the edges).
    pub(crate) rhs: Vec<u16>,
    /// `⌈k / 2⌉`.
    pub(crate) pairs: usize,
}

/// Rounds `src` to bf16 bits into `dst` with the instruction for `isa` (the conversion
/// instruction on AVX512-BF16, the model elsewhere: the same bits).
fn round_into(isa: Isa, src: &[f32], dst: &mut [u16]) {
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx512Bf16 {
        return super::avx512::to_bf16_slice(src, dst);
    }
    let _ = isa;
    to_bf16_slice(src, dst)
}

/// Gathers and rounds both operands (see [`Packed`]).
pub(crate) fn pack(
    isa: Isa,
    (m, n, k): (usize, usize, usize),
    lhs: &[f32],
    lhs_layout: Layout,
    rhs: &[f32],
    rhs_layout: Layout,
) -> Packed {
    let pairs = k.div_ceil(2);
    let width = 2 * pairs;
    let mut gathered = vec![0f32; m * width];
    for (i, row) in gathered.chunks_exact_mut(width.max(1)).enumerate() {
        for (kk, v) in row[..k].iter_mut().enumerate() {
            *v = lhs[i * lhs_layout.row_stride + kk * lhs_layout.col_stride];
        }
    }
    let mut lhs16 = vec![0u16; gathered.len()];
    round_into(isa, &gathered, &mut lhs16);

    let blocks = n.div_ceil(LANES);
    let block_len = pairs * LANES * 2;
    let mut gathered = vec![0f32; blocks * block_len];
    for (b, block) in gathered.chunks_exact_mut(block_len.max(1)).enumerate() {
        let cols = (n - b * LANES).min(LANES);
        for (p, lanes) in block.chunks_exact_mut(LANES * 2).enumerate() {
            for parity in 0..2 {
                let kk = 2 * p + parity;
                if kk >= k {
                    continue;
                }
                for lane in 0..cols {
                    let j = b * LANES + lane;
                    lanes[2 * lane + parity] =
                        rhs[kk * rhs_layout.row_stride + j * rhs_layout.col_stride];
                }
            }
        }
    }
    let mut rhs16 = vec![0u16; gathered.len()];
    round_into(isa, &gathered, &mut rhs16);
    Packed {
        lhs: lhs16,
        rhs: rhs16,
        pairs,
    }
}

/// 16 accumulator lanes `acc` += one packed lhs row (`row`, `2·pairs` values) times one packed
/// rhs block (`block`), with the lane model of [`dot_pair`].
#[inline(always)]
pub(crate) fn block_emulated(acc: &mut [f32; LANES], row: &[u16], block: &[u16]) {
    for (p, lanes) in block.chunks_exact(2 * LANES).enumerate() {
        let a = pair(row[2 * p], row[2 * p + 1]);
        for (l, acc) in acc.iter_mut().enumerate() {
            *acc = dot_pair(*acc, a, pair(lanes[2 * l], lanes[2 * l + 1]));
        }
    }
}

/// `dst (m×n) = [dst +] lhs (m×k) · rhs (k×n)` with bf16 operands and f32 accumulation on
/// `isa` (`Emulated` or `Avx512Bf16`; both give the same bits). With `accumulate` false the
/// accumulators start at +0, else at `dst` (a denormal `dst` read as zero, as the instruction
/// does). The caller checks the slice lengths.
#[allow(clippy::too_many_arguments)]
pub(crate) fn matmul_bf16(
    isa: Isa,
    (m, n, k): (usize, usize, usize),
    dst: &mut [f32],
    dst_layout: Layout,
    accumulate: bool,
    lhs: &[f32],
    lhs_layout: Layout,
    rhs: &[f32],
    rhs_layout: Layout,
) {
    debug_assert!(isa.is_bf16(), "matmul_bf16 on the f32 path");
    let packed = pack(isa, (m, n, k), lhs, lhs_layout, rhs, rhs_layout);
    let width = 2 * packed.pairs;
    let block_len = packed.pairs * LANES * 2;
    let at = |i: usize, j: usize| i * dst_layout.row_stride + j * dst_layout.col_stride;
    let mut acc = [[0f32; LANES]; ROWS];
    for b in 0..n.div_ceil(LANES) {
        let block = &packed.rhs[b * block_len..(b + 1) * block_len];
        let cols = (n - b * LANES).min(LANES);
        for i0 in (0..m).step_by(ROWS) {
            let rows = ROWS.min(m - i0);
            for (r, acc) in acc[..rows].iter_mut().enumerate() {
                *acc = [0f32; LANES];
                if accumulate {
                    for (l, a) in acc[..cols].iter_mut().enumerate() {
                        *a = flush_denormal(dst[at(i0 + r, b * LANES + l)]);
                    }
                }
            }
            let lhs_rows = &packed.lhs[i0 * width..(i0 + rows) * width];
            run_rows(isa, &mut acc[..rows], lhs_rows, width, block);
            for (r, acc) in acc[..rows].iter().enumerate() {
                for (l, a) in acc[..cols].iter().enumerate() {
                    dst[at(i0 + r, b * LANES + l)] = *a;
                }
            }
        }
    }
}

/// Rows of the lhs multiplied by one rhs block at a time: independent accumulators the
/// AVX512-BF16 kernel interleaves (one `VDPBF16PS` chain alone waits on its latency).
pub(crate) const ROWS: usize = 8;

/// `acc[r]` += packed lhs row `r` of `rows` (each `width` values) times `block`, on `isa`.
#[inline]
fn run_rows(isa: Isa, acc: &mut [[f32; LANES]], rows: &[u16], width: usize, block: &[u16]) {
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx512Bf16 {
        return super::avx512::rows(acc, rows, width, block);
    }
    let _ = isa;
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2.
        return unsafe { rows_emulated_avx2(acc, rows, width, block) };
    }
    rows_emulated(acc, rows, width, block)
}

/// The emulated kernel on every row (plain IEEE f32 arithmetic: the bits do not depend on the
/// instructions the compiler picks, only its speed does).
#[inline(always)]
fn rows_emulated(acc: &mut [[f32; LANES]], rows: &[u16], width: usize, block: &[u16]) {
    for (acc, row) in acc.iter_mut().zip(rows.chunks_exact(width.max(1))) {
        block_emulated(acc, row, block);
    }
}

/// [`rows_emulated`] compiled for AVX2 (wider vectors for the 16 lanes; same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn rows_emulated_avx2(acc: &mut [[f32; LANES]], rows: &[u16], width: usize, block: &[u16]) {
    rows_emulated(acc, rows, width, block)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bf16::dot::dot;
    use crate::bf16::round::to_bf16_bits;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Every output element is the lane model's `dot` of the rounded row and column, in every
    /// layout, with and without accumulation, for sizes around the 16-column blocks and odd k.
    #[test]
    fn every_element_is_the_lane_models_dot_product() {
        let mut r = ChaCha8Rng::seed_from_u64(3);
        for &(m, n, k) in &[(1, 1, 1), (3, 17, 5), (5, 16, 8), (2, 33, 7), (4, 3, 0)] {
            let lhs: Vec<f32> = (0..m * k).map(|_| r.gen_range(-2.0..2.0)).collect();
            let rhs: Vec<f32> = (0..k * n).map(|_| r.gen_range(-2.0..2.0)).collect();
            let init: Vec<f32> = (0..m * n).map(|_| r.gen_range(-1.0..1.0)).collect();
            for (ll, rl, dl) in [
                (
                    Layout::row_major(k),
                    Layout::row_major(n),
                    Layout::row_major(n),
                ),
                (
                    Layout::col_major(m),
                    Layout::col_major(k),
                    Layout::col_major(m),
                ),
            ] {
                for accumulate in [false, true] {
                    let mut dst = init.clone();
                    matmul_bf16(
                        Isa::Emulated,
                        (m, n, k),
                        &mut dst,
                        dl,
                        accumulate,
                        &lhs,
                        ll,
                        &rhs,
                        rl,
                    );
                    for i in 0..m {
                        let a: Vec<u16> = (0..k)
                            .map(|kk| to_bf16_bits(lhs[i * ll.row_stride + kk * ll.col_stride]))
                            .collect();
                        for j in 0..n {
                            let b: Vec<u16> = (0..k)
                                .map(|kk| to_bf16_bits(rhs[kk * rl.row_stride + j * rl.col_stride]))
                                .collect();
                            let d = i * dl.row_stride + j * dl.col_stride;
                            let start = if accumulate { init[d] } else { 0.0 };
                            let want = dot(start, &a, &b);
                            assert_eq!(dst[d].to_bits(), want.to_bits(), "{m}x{n}x{k} ({i},{j})");
                        }
                    }
                }
            }
        }
    }
}
