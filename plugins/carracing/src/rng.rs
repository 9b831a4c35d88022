//! numpy's default random stream, bit for bit: `Generator(PCG64(SeedSequence(seed)))`.
//!
//! Gymnasium seeds its environments with `np.random.default_rng`-style generators; CarRacing draws
//! its track checkpoints from one. To reproduce Gymnasium's tracks for a given seed we reproduce
//! numpy's `SeedSequence` entropy mixing, the PCG64 (XSL-RR 128/64) generator and
//! `Generator.uniform`.

const INIT_A: u32 = 0x43B0_D7E5;
const MULT_A: u32 = 0x931E_8875;
const INIT_B: u32 = 0x8B51_F9DD;
const MULT_B: u32 = 0x58F3_8DED;
const MIX_MULT_L: u32 = 0xCA01_F9DD;
const MIX_MULT_R: u32 = 0x4973_F715;
const POOL_SIZE: usize = 4;
const PCG_MULT: u128 = 0x2360_ED05_1FC6_5DA4_4385_DF64_9FCC_F645;

/// numpy's `SeedSequence(seed).generate_state(4, uint64)`: the four 64-bit words PCG64 is seeded with.
pub fn seed_sequence_state(seed: u64) -> [u64; 4] {
    // Entropy: the seed as little-endian 32-bit words (0 gives one zero word).
    let mut entropy = vec![seed as u32];
    if seed >> 32 != 0 {
        entropy.push((seed >> 32) as u32);
    }
    let mut hash_const = INIT_A;
    let mut hashmix = |value: u32| -> u32 {
        let mut v = value ^ hash_const;
        hash_const = hash_const.wrapping_mul(MULT_A);
        v = v.wrapping_mul(hash_const);
        v ^ (v >> 16)
    };
    let mix = |x: u32, y: u32| -> u32 {
        let r = MIX_MULT_L
            .wrapping_mul(x)
            .wrapping_sub(MIX_MULT_R.wrapping_mul(y));
        r ^ (r >> 16)
    };
    let mut pool = [0u32; POOL_SIZE];
    for (i, p) in pool.iter_mut().enumerate() {
        *p = hashmix(entropy.get(i).copied().unwrap_or(0));
    }
    for src in 0..POOL_SIZE {
        for dst in 0..POOL_SIZE {
            if src != dst {
                let h = hashmix(pool[src]);
                pool[dst] = mix(pool[dst], h);
            }
        }
    }
    for &word in entropy.iter().skip(POOL_SIZE) {
        for p in pool.iter_mut() {
            let h = hashmix(word);
            *p = mix(*p, h);
        }
    }
    let mut hash_const_b = INIT_B;
    let mut words = [0u32; 8];
    for (i, w) in words.iter_mut().enumerate() {
        let mut v = pool[i % POOL_SIZE] ^ hash_const_b;
        hash_const_b = hash_const_b.wrapping_mul(MULT_B);
        v = v.wrapping_mul(hash_const_b);
        *w = v ^ (v >> 16);
    }
    let mut out = [0u64; 4];
    for (k, o) in out.iter_mut().enumerate() {
        *o = words[2 * k] as u64 | (words[2 * k + 1] as u64) << 32;
    }
    out
}

/// numpy's `Generator(PCG64(SeedSequence(seed)))`, restricted to what CarRacing draws.
#[derive(Debug, Clone)]
pub struct NumpyRng {
    state: u128,
    inc: u128,
    /// numpy's PCG64 hands out 32-bit values in pairs from one 64-bit draw.
    spare_u32: Option<u32>,
}

impl NumpyRng {
    /// The generator numpy builds for `seed` (Gymnasium's `np_random` after `reset(seed=seed)`).
    pub fn new(seed: u64) -> NumpyRng {
        let s = seed_sequence_state(seed);
        let init_state = (s[0] as u128) << 64 | s[1] as u128;
        let init_seq = (s[2] as u128) << 64 | s[3] as u128;
        let mut rng = NumpyRng {
            state: 0,
            inc: init_seq << 1 | 1,
            spare_u32: None,
        };
        rng.advance();
        rng.state = rng.state.wrapping_add(init_state);
        rng.advance();
        rng
    }

    fn advance(&mut self) {
        self.state = self.state.wrapping_mul(PCG_MULT).wrapping_add(self.inc);
    }

    /// The next raw 64-bit output (XSL-RR).
    pub fn next_u64(&mut self) -> u64 {
        self.advance();
        let hi = (self.state >> 64) as u64;
        let lo = self.state as u64;
        (hi ^ lo).rotate_right((self.state >> 122) as u32)
    }

    /// A double in `[0, 1)` with 53 random bits (numpy's `next_double`).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// A 32-bit value: the low half of a fresh 64-bit draw, then its high half (numpy's
    /// buffered `next_uint32`).
    pub fn next_u32(&mut self) -> u32 {
        if let Some(v) = self.spare_u32.take() {
            return v;
        }
        let v = self.next_u64();
        self.spare_u32 = Some((v >> 32) as u32);
        v as u32
    }

    /// `Generator.integers(n)` for `1 <= n <= 2³²` (Lemire's method on 32-bit draws, as numpy
    /// does for ranges that fit 32 bits): what Gymnasium's `Discrete(n).sample()` returns.
    pub fn integers(&mut self, n: u64) -> u64 {
        assert!(
            (1..=1 << 32).contains(&n),
            "integers: n = {n} out of the supported range"
        );
        let rng = (n - 1) as u32;
        if rng == 0 {
            return 0;
        }
        if rng == u32::MAX {
            return self.next_u32() as u64;
        }
        let excl = rng + 1;
        let mut m = self.next_u32() as u64 * excl as u64;
        let mut leftover = m as u32;
        if leftover < excl {
            let threshold = (u32::MAX - rng) % excl;
            while leftover < threshold {
                m = self.next_u32() as u64 * excl as u64;
                leftover = m as u32;
            }
        }
        m >> 32
    }

    /// `Generator.uniform(low, high)`: `low + (high - low) * next_double`.
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.next_f64()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_draws_of_seed0_match_numpy() {
        // numpy 2.4: np.random.Generator(np.random.PCG64(np.random.SeedSequence(0))).uniform(0, 1)
        // gives 0.6369616873214543 for the first draw (the well-known default_rng(0).random()).
        let mut r = NumpyRng::new(0);
        assert_eq!(r.next_f64(), 0.6369616873214543);
        assert_eq!(r.next_f64(), 0.2697867137638703);
        let mut r = NumpyRng::new(42);
        assert_eq!(r.next_f64(), 0.7739560485559633);
        // A seed with two entropy words.
        let mut r = NumpyRng::new((1 << 40) + 5);
        assert_eq!(r.next_f64(), 0.004739459374490829);
    }

    #[test]
    fn integers_match_numpy() {
        // numpy 2.4: [int(np.random.default_rng(3).integers(5)) for _ in range(12)]
        let mut r = NumpyRng::new(3);
        let got: Vec<u64> = (0..12).map(|_| r.integers(5)).collect();
        assert_eq!(got, [4, 0, 0, 1, 0, 4, 4, 2, 0, 0, 1, 2]);
    }
}
