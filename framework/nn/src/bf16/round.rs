//! f32 → bf16 conversion exactly as `VCVTNE2PS2BF16` (`_mm512_cvtne2ps_pbh`) does it.
//!
//! A bf16 is the upper 16 bits of an f32: sign, the same 8 exponent bits, 7 fraction bits (8
//! significant bits with the implicit one). The instruction, as measured on an AMD EPYC Zen 4
//! (6 400 000 of 6 400 000 values agreed with this model, `bf16-findings.md`) and as Intel
//! documents it:
//! 1. a denormal input is flushed to zero of the same sign first (DAZ);
//! 2. a NaN keeps its sign and upper payload bits and becomes quiet (bit 6 of the bf16 set);
//! 3. anything else is rounded to nearest, ties to even, on the upper 16 bits; a value close
//!    enough to `±f32::MAX` rounds to `±∞`.

/// `x` with a denormal (subnormal) value replaced by zero of the same sign; every other value
/// (zeros, normals, infinities, NaN) unchanged. The DAZ/FTZ rule of the bf16 instructions.
#[inline(always)]
pub fn flush_denormal(x: f32) -> f32 {
    let bits = x.to_bits();
    if bits & 0x7f80_0000 == 0 {
        f32::from_bits(bits & 0x8000_0000)
    } else {
        x
    }
}

/// The bf16 (as its 16 bits) nearest to `x`, ties to even, after flushing a denormal `x` to
/// zero; a NaN stays a (quiet) NaN.
#[inline(always)]
pub fn to_bf16_bits(x: f32) -> u16 {
    let bits = flush_denormal(x).to_bits();
    if bits & 0x7fff_ffff > 0x7f80_0000 {
        // NaN: keep the sign and the upper payload, set the quiet bit.
        return ((bits >> 16) as u16) | 0x0040;
    }
    // Round to nearest even on bit 16: add 0x7fff plus the bit that would become the last one.
    // Cannot overflow u32: the largest non-NaN pattern is 0xff80_0000 (−∞).
    let rounded = bits + 0x7fff + ((bits >> 16) & 1);
    (rounded >> 16) as u16
}

/// The f32 whose upper 16 bits are `b` and lower 16 bits zero: the exact value of a bf16.
#[inline(always)]
pub fn bf16_bits_to_f32(b: u16) -> f32 {
    f32::from_bits((b as u32) << 16)
}

/// `x` rounded to bf16 and back to f32: the value the bf16 instructions compute with.
#[inline(always)]
pub fn round_to_bf16(x: f32) -> f32 {
    bf16_bits_to_f32(to_bf16_bits(x))
}

/// Rounds every value of `src` to bf16 bits into `dst` (same length), with [`to_bf16_bits`].
pub fn to_bf16_slice(src: &[f32], dst: &mut [u16]) {
    assert_eq!(src.len(), dst.len(), "to_bf16_slice: lengths differ");
    dst.iter_mut()
        .zip(src)
        .for_each(|(d, &s)| *d = to_bf16_bits(s));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The f32 with these bits.
    fn f(bits: u32) -> f32 {
        f32::from_bits(bits)
    }

    #[test]
    fn exact_values_are_kept() {
        // 1.0 = 0x3f80_0000, −2.5 = 0xc020_0000, 0.0 and −0.0.
        assert_eq!(to_bf16_bits(1.0), 0x3f80);
        assert_eq!(to_bf16_bits(-2.5), 0xc020);
        assert_eq!(to_bf16_bits(0.0), 0x0000);
        assert_eq!(to_bf16_bits(-0.0), 0x8000);
        assert_eq!(round_to_bf16(-2.5), -2.5);
    }

    #[test]
    fn below_half_rounds_down_above_half_rounds_up() {
        // 1 + 2^-8 + 2^-16 (0x3f80_8001): above the half-way point 0x3f80_8000 → 0x3f81.
        assert_eq!(to_bf16_bits(f(0x3f80_8001)), 0x3f81);
        // 0x3f80_7fff: just below half-way → 0x3f80.
        assert_eq!(to_bf16_bits(f(0x3f80_7fff)), 0x3f80);
    }

    #[test]
    fn ties_go_to_even_both_ways() {
        // 0x3f80_8000 = 1 + 2^-8, exactly between 0x3f80 (even) and 0x3f81 (odd): down to 0x3f80.
        assert_eq!(to_bf16_bits(f(0x3f80_8000)), 0x3f80);
        assert_eq!(round_to_bf16(1.0 + 1.0 / 256.0), 1.0);
        // 0x3f81_8000, between 0x3f81 (odd) and 0x3f82 (even): up to 0x3f82.
        assert_eq!(to_bf16_bits(f(0x3f81_8000)), 0x3f82);
        // Negative ties behave the same on the magnitude.
        assert_eq!(to_bf16_bits(f(0xbf80_8000)), 0xbf80);
        assert_eq!(to_bf16_bits(f(0xbf81_8000)), 0xbf82);
        // A carry through the fraction into the exponent: 0x3fff_8000 (odd 0x3fff) → 0x4000 = 2.
        assert_eq!(to_bf16_bits(f(0x3fff_8000)), 0x4000);
    }

    #[test]
    fn denormal_inputs_are_flushed_to_signed_zero_first() {
        // The largest denormal, 0x007f_ffff, would round up to 0x0080 (the smallest normal)
        // without the flush; with it, +0.
        assert_eq!(to_bf16_bits(f(0x007f_ffff)), 0x0000);
        assert_eq!(to_bf16_bits(f(0x8000_0001)), 0x8000);
        assert_eq!(to_bf16_bits(f(0x807f_ffff)), 0x8000);
        // The smallest normal is kept.
        assert_eq!(to_bf16_bits(f(0x0080_0000)), 0x0080);
        assert_eq!(flush_denormal(f(0x0040_0000)).to_bits(), 0);
        assert_eq!(flush_denormal(f(0x0080_0000)).to_bits(), 0x0080_0000);
    }

    #[test]
    fn nan_stays_a_quiet_nan_and_infinities_stay() {
        // A quiet NaN with payload: upper bits kept.
        assert_eq!(to_bf16_bits(f(0x7fc0_1234)), 0x7fc0);
        // A signalling NaN whose payload is only in the low bits (0x7f80_0001): rounding would
        // turn it into ∞ (0x7f80); the model keeps a NaN by setting the quiet bit.
        assert_eq!(to_bf16_bits(f(0x7f80_0001)), 0x7fc0);
        assert_eq!(to_bf16_bits(f(0xff80_0001)), 0xffc0);
        // A signalling NaN with upper payload bits keeps them and gains the quiet bit.
        assert_eq!(to_bf16_bits(f(0x7f81_0000)), 0x7fc1);
        assert!(round_to_bf16(f32::NAN).is_nan());
        assert_eq!(to_bf16_bits(f32::INFINITY), 0x7f80);
        assert_eq!(to_bf16_bits(f32::NEG_INFINITY), 0xff80);
    }

    #[test]
    fn values_near_f32_max_round_to_infinity() {
        // f32::MAX = 0x7f7f_ffff lies above the half-way point between bf16's largest finite
        // 0x7f7f and the next pattern 0x7f80 (= ∞): it rounds to ∞.
        assert_eq!(to_bf16_bits(f32::MAX), 0x7f80);
        assert_eq!(to_bf16_bits(f32::MIN), 0xff80);
        // 0x7f7f_8000 is the tie; 0x7f7f is odd, so it also goes up to ∞.
        assert_eq!(to_bf16_bits(f(0x7f7f_8000)), 0x7f80);
        // Just below the tie stays the largest finite bf16, 3.3895e38.
        assert_eq!(to_bf16_bits(f(0x7f7f_7fff)), 0x7f7f);
        assert!(round_to_bf16(f(0x7f7f_7fff)).is_finite());
    }

    #[test]
    fn slices_round_element_by_element() {
        let src = [1.0, f(0x3f80_8000), f(0x3f81_8000), f(0x0000_0001)];
        let mut dst = [0u16; 4];
        to_bf16_slice(&src, &mut dst);
        assert_eq!(dst, [0x3f80, 0x3f80, 0x3f82, 0x0000]);
    }
}
