//! The AVX512-BF16 kernels: the bf16 rounding on `VCVTNE2PS2BF16` and the 16-lane block of
//! [`super::gemm`] on `VDPBF16PS`. Called only where [`super::isa::has_avx512bf16`] holds
//! (checked again here, so a wrong call fails loudly instead of executing an illegal
//! instruction).

use core::arch::x86_64::{
    __m512bh, __m512i, _mm512_cvtne2ps_pbh, _mm512_dpbf16_ps, _mm512_loadu_ps, _mm512_loadu_si512,
    _mm512_set1_epi32, _mm512_setzero_ps, _mm512_storeu_ps, _mm512_storeu_si512,
};

use super::gemm::{LANES, ROWS};
use super::isa::has_avx512bf16;
use super::round::to_bf16_bits;

/// Rounds `src` to bf16 bits into `dst` (same length) with `VCVTNE2PS2BF16`, 32 values at a
/// time; a tail of fewer than 32 goes through the model [`to_bf16_bits`] (the same bits).
pub(crate) fn to_bf16_slice(src: &[f32], dst: &mut [u16]) {
    assert_eq!(src.len(), dst.len(), "to_bf16_slice: lengths differ");
    assert!(
        has_avx512bf16(),
        "AVX512-BF16 kernel called on a CPU without it"
    );
    // SAFETY: the CPU has avx512f and avx512bf16 (asserted above).
    unsafe { to_bf16_slice_avx512(src, dst) }
}

#[target_feature(enable = "avx512f,avx512bf16")]
unsafe fn to_bf16_slice_avx512(src: &[f32], dst: &mut [u16]) {
    let whole = src.len() / 32 * 32;
    for (s, d) in src[..whole]
        .chunks_exact(32)
        .zip(dst[..whole].chunks_exact_mut(32))
    {
        // SAFETY: `s` holds 32 f32 and `d` 32 u16 (64 bytes); unaligned loads and stores.
        unsafe {
            let lo = _mm512_loadu_ps(s.as_ptr());
            let hi = _mm512_loadu_ps(s.as_ptr().add(16));
            // The second operand fills elements 0..16, the first 16..32.
            let packed: __m512bh = _mm512_cvtne2ps_pbh(hi, lo);
            let bits: __m512i = core::mem::transmute::<__m512bh, __m512i>(packed);
            _mm512_storeu_si512(d.as_mut_ptr().cast(), bits);
        }
    }
    for (d, &s) in dst[whole..].iter_mut().zip(&src[whole..]) {
        *d = to_bf16_bits(s);
    }
}

/// `acc[r]` (16 lanes each) += packed lhs row `r` of `rows` (each `width` bf16 values, at
/// most [`ROWS`] rows) times a packed rhs block (layouts of [`super::gemm::Packed`]): one
/// `VDPBF16PS` per row and pair of `k`, the rows' chains interleaved.
pub(crate) fn rows(acc: &mut [[f32; LANES]], rows: &[u16], width: usize, block: &[u16]) {
    assert!(
        has_avx512bf16(),
        "AVX512-BF16 kernel called on a CPU without it"
    );
    let pairs = block.len() / (2 * LANES);
    assert!(acc.len() <= ROWS, "rows: more than ROWS rows");
    assert!(width >= 2 * pairs, "rows: lhs rows too short");
    assert!(rows.len() >= acc.len() * width, "rows: lhs too short");
    // SAFETY: the CPU has avx512f and avx512bf16; the lengths are checked above.
    unsafe {
        match acc.len() {
            8 => rows_avx512::<8>(acc, rows, width, block, pairs),
            n => {
                for (r, acc) in acc.iter_mut().enumerate().take(n) {
                    let row = &rows[r * width..(r + 1) * width];
                    rows_avx512::<1>(core::slice::from_mut(acc), row, width, block, pairs);
                }
            }
        }
    }
}

#[target_feature(enable = "avx512f,avx512bf16")]
unsafe fn rows_avx512<const R: usize>(
    acc: &mut [[f32; LANES]],
    rows: &[u16],
    width: usize,
    block: &[u16],
    pairs: usize,
) {
    // SAFETY (whole body): `acc` holds R rows of 16 f32; pair `p` of row `r` is 2 u16 at
    // `r·width + 2p` and of `block` 32 u16 at `32p`, all inside the slices for `p < pairs`
    // (checked by the caller).
    unsafe {
        let mut v = [_mm512_setzero_ps(); R];
        for (r, v) in v.iter_mut().enumerate() {
            *v = _mm512_loadu_ps(acc[r].as_ptr());
        }
        let lhs = rows.as_ptr().cast::<u32>();
        for p in 0..pairs {
            let b = _mm512_loadu_si512(block.as_ptr().add(32 * p).cast());
            let b = core::mem::transmute::<__m512i, __m512bh>(b);
            for (r, v) in v.iter_mut().enumerate() {
                // The pair (row[2p], row[2p + 1]) as one little-endian u32, broadcast.
                let a = lhs.byte_add(2 * (r * width + 2 * p)).read_unaligned();
                let a = core::mem::transmute::<__m512i, __m512bh>(_mm512_set1_epi32(a as i32));
                *v = _mm512_dpbf16_ps(*v, a, b);
            }
        }
        for (r, v) in v.iter().enumerate() {
            _mm512_storeu_ps(acc[r].as_mut_ptr(), *v);
        }
    }
}
