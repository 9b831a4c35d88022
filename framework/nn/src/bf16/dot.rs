//! The bf16 dot-product accumulate `VDPBF16PS` (`_mm512_dpbf16_ps`), lane by lane.
//!
//! The instruction takes 16 f32 accumulator lanes and two vectors of 32 bf16 each; bf16 elements
//! `2j` and `2j + 1` of each vector belong to lane `j` (element `2j` is the low half of the
//! lane's 32 bits). Per lane, as Intel's pseudocode says and as measured on an AMD EPYC Zen 4
//! (3 200 000 of 3 200 000 lanes agreed bit for bit, `bf16-findings.md`):
//!
//! ```text
//! acc = acc + a[2j+1]·b[2j+1]      // the odd pair first
//! acc = acc + a[2j]·b[2j]
//! ```
//!
//! Each product of two bf16 values is exact in f32 (8 × 8 significant bits fit in 24); each
//! addition is an ordinary f32 addition rounded to nearest even. Denormal inputs (the bf16
//! operands and the accumulator) are read as zero and denormal results written as zero (DAZ,
//! FTZ). The model also flushes a product that falls into the denormal range before adding it:
//! such products cannot arise from bf16 values rounded by [`super::round`] unless their exponents
//! sum below −126, and the measurement did not exercise them, so that one rule is the model's
//! choice, not a measured fact.

use super::round::flush_denormal;

/// One lane's pair of bf16 values as the instruction holds them: `even` (element `2j`) in the
/// low 16 bits, `odd` (element `2j + 1`) in the high 16 bits.
#[inline(always)]
pub fn pair(even: u16, odd: u16) -> u32 {
    (even as u32) | ((odd as u32) << 16)
}

/// The product of two bf16 values (their bits), denormal operands read as zero and a denormal
/// product flushed: exact whenever it is a normal f32.
#[inline(always)]
fn product(a: f32, b: f32) -> f32 {
    flush_denormal(flush_denormal(a) * flush_denormal(b))
}

/// One lane of `VDPBF16PS`: `acc + a_odd·b_odd`, rounded, then `+ a_even·b_even`, rounded, with
/// the denormal rules of the module docs. `a` and `b` are [`pair`]s.
#[inline(always)]
pub fn dot_pair(acc: f32, a: u32, b: u32) -> f32 {
    let odd = product(
        f32::from_bits(a & 0xffff_0000),
        f32::from_bits(b & 0xffff_0000),
    );
    let even = product(f32::from_bits(a << 16), f32::from_bits(b << 16));
    let acc = flush_denormal(flush_denormal(acc) + odd);
    flush_denormal(acc + even)
}

/// The whole instruction: `VDPBF16PS acc, a, b` on 16 lanes, each a [`dot_pair`] of lane `j`'s
/// accumulator with the bf16 elements `2j`, `2j + 1` of `a` and `b` (given as bits).
pub fn dpbf16_ps(acc: [f32; 16], a: &[u16; 32], b: &[u16; 32]) -> [f32; 16] {
    let mut out = acc;
    for (j, o) in out.iter_mut().enumerate() {
        *o = dot_pair(
            *o,
            pair(a[2 * j], a[2 * j + 1]),
            pair(b[2 * j], b[2 * j + 1]),
        );
    }
    out
}

/// `acc + Σ a[i]·b[i]` as one accumulator lane of a bf16 matrix product computes it: the
/// elements taken two at a time from the start (`(a[0], a[1])`, `(a[2], a[3])`, …), each pair
/// by [`dot_pair`] (so `a[1]·b[1]` is added before `a[0]·b[0]`), an odd last element paired with
/// a zero. `a` and `b` are bf16 bits of the same length.
pub fn dot(acc: f32, a: &[u16], b: &[u16]) -> f32 {
    assert_eq!(a.len(), b.len(), "dot: lengths differ");
    let mut acc = acc;
    let (a_pairs, b_pairs) = (a.chunks(2), b.chunks(2));
    for (ap, bp) in a_pairs.zip(b_pairs) {
        let odd = |p: &[u16]| p.get(1).copied().unwrap_or(0);
        acc = dot_pair(acc, pair(ap[0], odd(ap)), pair(bp[0], odd(bp)));
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bf16::round::to_bf16_bits;

    fn bf(x: f32) -> u16 {
        let b = to_bf16_bits(x);
        assert_eq!(
            f32::from_bits((b as u32) << 16),
            x,
            "{x} is not a bf16 value"
        );
        b
    }

    /// One lane: `acc + a1·b1 + a0·b0` in the instruction's order.
    fn lane(acc: f32, (a0, b0): (f32, f32), (a1, b1): (f32, f32)) -> f32 {
        dot_pair(acc, pair(bf(a0), bf(a1)), pair(bf(b0), bf(b1)))
    }

    #[test]
    fn exact_sums_are_exact() {
        // 0.5 + 1.5·2 + (−0.25)·4 = 2.5
        assert_eq!(lane(0.5, (-0.25, 4.0), (1.5, 2.0)), 2.5);
    }

    #[test]
    fn the_odd_pair_is_added_first_and_the_order_shows() {
        let tiny = 2f32.powi(-15); // tiny·tiny = 2^-30, far below half an ulp of 1 (2^-24)
                                   // Odd pair first: (1 + (−1)·1) = 0, then 0 + 2^-30 = 2^-30 (0x3080_0000).
        let odd_first = lane(1.0, (tiny, tiny), (-1.0, 1.0));
        assert_eq!(odd_first.to_bits(), 0x3080_0000);
        // The same products with the roles of the elements swapped: (1 + 2^-30) rounds to 1,
        // then 1 − 1 = 0. The instruction's order is observable in the result.
        let even_first = lane(1.0, (-1.0, 1.0), (tiny, tiny));
        assert_eq!(even_first.to_bits(), 0x0000_0000);
    }

    #[test]
    fn every_addition_rounds_to_nearest_even() {
        let h = 2f32.powi(-12); // h·h = 2^-24, exactly half an ulp of 1.0
                                // 1 + 2^-24 is a tie, rounds to even (1.0); twice. One rounding of the exact sum
                                // 1 + 2^-23 would give 0x3f80_0001 instead.
        assert_eq!(lane(1.0, (h, h), (h, h)).to_bits(), 0x3f80_0000);
        // From an odd accumulator 1 + 2^-23 (0x3f80_0001) the tie goes up to 0x3f80_0002, and
        // the second tie (0x3f80_0002 + 2^-24) goes down to the even 0x3f80_0002.
        let odd = f32::from_bits(0x3f80_0001);
        assert_eq!(lane(odd, (h, h), (h, h)).to_bits(), 0x3f80_0002);
    }

    #[test]
    fn denormal_accumulators_and_partial_sums_are_flushed() {
        let m = 2f32.powi(-63); // m·m = 2^-126, the smallest normal f32
                                // A denormal accumulator (2^-130) is read as zero: 0 + 0·0 + 0·0 = +0.
        let denormal = f32::from_bits(0x0008_0000);
        assert_eq!(lane(denormal, (0.0, 0.0), (0.0, 0.0)).to_bits(), 0);
        // 1.5·2^-126 − 2^-126 = 2^-127 is denormal and flushed to +0; then + 2^-126.
        // Without the flush the result would be 1.5·2^-126 (0x00c0_0000).
        let acc = f32::from_bits(0x00c0_0000);
        assert_eq!(lane(acc, (m, m), (-m, m)).to_bits(), 0x0080_0000);
        // A result that ends denormal is written as zero of its sign: 2^-126 − 1.5·2^-126.
        let acc = f32::from_bits(0x0080_0000);
        let r = lane(acc, (-m, 1.5 * m), (0.0, 0.0));
        assert_eq!(r.to_bits(), 0x8000_0000);
    }

    #[test]
    fn denormal_bf16_operands_are_read_as_zero() {
        // 0x0040 is a denormal bf16 (2^-127); times 2^100 it would be 2^-27 if not flushed.
        let big = bf(2f32.powi(100));
        let r = dot_pair(1.0, pair(0x0040, 0), pair(big, 0));
        assert_eq!(r, 1.0);
    }

    #[test]
    fn infinities_and_nan_propagate_and_sums_overflow_to_infinity() {
        assert_eq!(lane(1.0, (f32::INFINITY, 1.0), (0.0, 0.0)), f32::INFINITY);
        assert!(lane(f32::INFINITY, (f32::NEG_INFINITY, 1.0), (0.0, 0.0)).is_nan());
        assert!(lane(f32::NAN, (1.0, 1.0), (1.0, 1.0)).is_nan());
        // f32::MAX + (largest finite bf16)·1 overflows to +∞.
        let big = f32::from_bits(0x7f7f_0000);
        assert_eq!(lane(f32::MAX, (0.0, 0.0), (big, 1.0)), f32::INFINITY);
    }

    #[test]
    fn the_instruction_applies_the_lane_rule_to_all_16_lanes() {
        let mut a = [0u16; 32];
        let mut b = [0u16; 32];
        let mut acc = [0f32; 16];
        for j in 0..16 {
            a[2 * j] = bf(j as f32);
            a[2 * j + 1] = bf(1.0);
            b[2 * j] = bf(2.0);
            b[2 * j + 1] = bf(-(j as f32));
            acc[j] = 0.5;
        }
        // 0.5 + 1·(−j) + j·2 = 0.5 + j.
        let out = dpbf16_ps(acc, &a, &b);
        for (j, v) in out.iter().enumerate() {
            assert_eq!(*v, 0.5 + j as f32, "lane {j}");
        }
    }

    #[test]
    fn a_dot_product_pairs_from_the_start_and_pads_an_odd_tail_with_zero() {
        let tiny = bf(2f32.powi(-15));
        let (one, minus) = (bf(1.0), bf(-1.0));
        let small = bf(2f32.powi(-10));
        // a·b over three elements from acc 1: the first pair adds −1·1 before tiny·tiny
        // (→ 2^-30), the odd tail 2^-10·2^-10 (paired with 0·0) then adds 2^-20. Taking the
        // first pair in element order would give 2^-20 alone.
        let a = [tiny, minus, small];
        let b = [tiny, one, small];
        let want = 2f32.powi(-20) + 2f32.powi(-30);
        assert_eq!(dot(1.0, &a, &b), want);
        assert_eq!(dot(3.0, &[], &[]), 3.0);
    }
}
