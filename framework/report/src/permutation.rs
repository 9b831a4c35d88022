//! Two-sided permutation tests over repetitions: the sign-flip test of paired differences and
//! the label-permutation test of two independent samples.
//!
//! Both enumerate every rearrangement when there are at most `resamples` of them (the p-value is
//! then exact: the share of rearrangements whose statistic is at least the observed one, the
//! observed arrangement included), and otherwise draw `resamples` random ones from a ChaCha8
//! stream seeded with `seed`, with p = (1 + count) / (1 + resamples).

use rand::{Rng, SeedableRng};
use serde::Serialize;

/// The outcome of a permutation test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PermutationTest {
    /// The two-sided p-value.
    pub p_value: f64,
    /// `true` when every rearrangement was enumerated.
    pub exact: bool,
    /// Rearrangements enumerated (exact) or drawn (Monte Carlo).
    pub permutations: u64,
}

/// `t` at least as extreme as `observed` (both ≥ 0), allowing for rounding in sums taken in
/// another order.
fn at_least(t: f64, observed: f64) -> bool {
    t + 1e-9 * (1.0 + observed.abs()) >= observed
}

/// The most sign vectors a comparison enumerates however few `--bootstrap` resamples are asked
/// for: 2²⁰, so up to 20 pairs are always tested exactly.
pub const EXACT_SIGN_FLIPS: u64 = 1 << 20;

/// The sign-flip test of H0 "the differences are symmetric about 0": statistic |Σ dᵢ|, null
/// distribution over the 2ⁿ sign vectors. With no differences the p-value is 1.
pub fn sign_flip(d: &[f64], resamples: usize, seed: u64) -> PermutationTest {
    sign_flip_with(d, resamples as u64, resamples, seed)
}

/// [`sign_flip`], enumerating every sign vector when there are at most `exact_limit` of them
/// (else `resamples` Monte Carlo draws).
pub fn sign_flip_with(d: &[f64], exact_limit: u64, resamples: usize, seed: u64) -> PermutationTest {
    let n = d.len();
    let observed = d.iter().sum::<f64>().abs();
    let flipped = |signs: &dyn Fn(usize) -> bool| {
        d.iter()
            .enumerate()
            .map(|(i, x)| if signs(i) { -x } else { *x })
            .sum::<f64>()
            .abs()
    };
    if n < 63 && (1u64 << n) <= exact_limit.max(1) {
        let total = 1u64 << n;
        let count = (0..total)
            .filter(|mask| at_least(flipped(&|i| mask >> i & 1 == 1), observed))
            .count();
        return PermutationTest {
            p_value: count as f64 / total as f64,
            exact: true,
            permutations: total,
        };
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut count = 0usize;
    for _ in 0..resamples {
        let signs: Vec<bool> = (0..n).map(|_| rng.gen()).collect();
        if at_least(flipped(&|i| signs[i]), observed) {
            count += 1;
        }
    }
    PermutationTest {
        p_value: (1 + count) as f64 / (1 + resamples) as f64,
        exact: false,
        permutations: resamples as u64,
    }
}

/// n choose k (0 when k > n), saturating at `u64::MAX`.
pub fn binomial(n: u64, k: u64) -> u64 {
    if k > n {
        return 0;
    }
    let k = k.min(n - k);
    let mut c: u128 = 1;
    for i in 0..k {
        c = c * (n - i) as u128 / (i + 1) as u128;
        if c > u64::MAX as u128 {
            return u64::MAX;
        }
    }
    c as u64
}

/// The label-permutation test of H0 "x and y come from one distribution": statistic
/// |mean(x) − mean(y)|, null distribution over the C(nx + ny, nx) ways to split the pooled
/// values into groups of nx and ny. With an empty group the p-value is 1.
pub fn label_permutation(x: &[f64], y: &[f64], resamples: usize, seed: u64) -> PermutationTest {
    let (nx, ny) = (x.len(), y.len());
    let pooled: Vec<f64> = x.iter().chain(y).copied().collect();
    let n = pooled.len();
    let total_sum: f64 = pooled.iter().sum();
    let stat = |sum_x: f64| (sum_x / nx as f64 - (total_sum - sum_x) / ny as f64).abs();
    if nx == 0 || ny == 0 {
        return PermutationTest {
            p_value: 1.0,
            exact: true,
            permutations: 1,
        };
    }
    let observed = stat(x.iter().sum());
    let splits = binomial(n as u64, nx as u64);
    if n < 64 && splits <= resamples.max(1) as u64 {
        // Every nx-element subset of the pooled indices, as bit masks in increasing order
        // (Gosper's hack).
        let mut count = 0u64;
        let mut mask: u64 = (1u64 << nx) - 1;
        let limit: u64 = 1u64 << n;
        while mask < limit {
            let sum: f64 = (0..n)
                .filter(|i| mask >> i & 1 == 1)
                .map(|i| pooled[i])
                .sum();
            if at_least(stat(sum), observed) {
                count += 1;
            }
            let c = mask & mask.wrapping_neg();
            let r = mask + c;
            mask = (((r ^ mask) >> 2) / c) | r;
        }
        return PermutationTest {
            p_value: count as f64 / splits as f64,
            exact: true,
            permutations: splits,
        };
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut idx: Vec<usize> = (0..n).collect();
    let mut count = 0usize;
    for _ in 0..resamples {
        // A partial Fisher–Yates shuffle: the first nx indices are a uniform random subset.
        for i in 0..nx {
            let j = rng.gen_range(i..n);
            idx.swap(i, j);
        }
        let sum: f64 = idx[..nx].iter().map(|&i| pooled[i]).sum();
        if at_least(stat(sum), observed) {
            count += 1;
        }
    }
    PermutationTest {
        p_value: (1 + count) as f64 / (1 + resamples) as f64,
        exact: false,
        permutations: resamples as u64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sign_flip_exact_by_hand() {
        // All four differences positive and distinct: only all-plus and all-minus reach |Σ| = 10.
        let t = sign_flip(&[1.0, 2.0, 3.0, 4.0], 10_000, 0);
        assert_eq!((t.p_value, t.exact, t.permutations), (2.0 / 16.0, true, 16));
        // A zero difference: its sign does not matter, so four vectors reach |Σ| = 6.
        assert_eq!(
            sign_flip(&[0.0, 3.0, 2.0, 1.0], 10_000, 0).p_value,
            4.0 / 16.0
        );
        // Symmetric differences: Σ = 0, every vector is as extreme.
        assert_eq!(sign_flip(&[1.0, -1.0], 10_000, 0).p_value, 1.0);
        assert_eq!(sign_flip(&[], 10_000, 0).p_value, 1.0);
    }

    #[test]
    fn sign_flip_monte_carlo_is_seeded_and_close_to_exact() {
        let d: Vec<f64> = (0..20).map(|i| (i as f64 - 6.0) * 0.3).collect();
        let a = sign_flip(&d, 5000, 1);
        assert!(!a.exact && a.permutations == 5000);
        assert_eq!(a, sign_flip(&d, 5000, 1));
        // With fewer than 2^20 resamples it is Monte Carlo; 2^20 exactly gives the exact value.
        let exact = sign_flip(&d, 1 << 20, 1);
        assert!(exact.exact);
        assert!(
            (a.p_value - exact.p_value).abs() < 0.03,
            "{a:?} vs {exact:?}"
        );
    }

    #[test]
    fn label_permutation_exact_by_hand() {
        // x = {3, 4}, y = {1, 2}: of the C(4, 2) = 6 splits, {3, 4} | {1, 2} and its mirror
        // reach |mean difference| = 2.
        let t = label_permutation(&[3.0, 4.0], &[1.0, 2.0], 10_000, 0);
        assert_eq!((t.p_value, t.exact, t.permutations), (2.0 / 6.0, true, 6));
        assert_eq!(label_permutation(&[1.0], &[], 10_000, 0).p_value, 1.0);
        let mc = label_permutation(&[3.0, 4.0, 5.0, 6.0], &[1.0, 2.0, 0.0, 1.0], 20, 3);
        assert!(!mc.exact && mc.p_value > 0.0 && mc.p_value <= 1.0);
        assert_eq!(binomial(7, 3), 35);
        assert_eq!((binomial(4, 0), binomial(3, 4)), (1, 0));
        assert_eq!(binomial(200, 100), u64::MAX);
    }
}
