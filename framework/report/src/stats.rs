//! Statistics for reports: means, Student-t and bootstrap confidence intervals, ±1 SD bands,
//! moving-average smoothing, and resampling step functions onto a common time grid.

use rand::{Rng, SeedableRng};
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, StudentsT};

/// The confidence level of every interval in a report.
pub const CONFIDENCE: f64 = 0.95;

/// A point estimate with a confidence interval `[lo, hi]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    /// The estimate (the sample mean).
    pub mean: f64,
    /// Lower bound of the interval.
    pub lo: f64,
    /// Upper bound of the interval.
    pub hi: f64,
}

/// The arithmetic mean; `NaN` for an empty sample.
pub fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// The sample standard deviation (divisor `n - 1`); `NaN` for fewer than two values.
pub fn sample_std(xs: &[f64]) -> f64 {
    if xs.len() < 2 {
        return f64::NAN;
    }
    let m = mean(xs);
    (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1) as f64).sqrt()
}

/// The `p` quantile of Student's t with `df` degrees of freedom (`0 < p < 1`, `df > 0`).
pub fn t_quantile(p: f64, df: f64) -> f64 {
    assert!(p > 0.0 && p < 1.0 && df > 0.0, "t_quantile({p}, {df})");
    StudentsT::new(0.0, 1.0, df)
        .expect("df > 0 was checked")
        .inverse_cdf(p)
}

/// The 95 % Student-t interval for the mean of `xs`: mean ± t(0.975, n-1) · s/√n.
/// With one value the interval is that value (no spread is known); `None` when `xs` is empty.
pub fn t_interval(xs: &[f64]) -> Option<Interval> {
    let n = xs.len();
    if n == 0 {
        return None;
    }
    let m = mean(xs);
    if n == 1 {
        return Some(Interval {
            mean: m,
            lo: m,
            hi: m,
        });
    }
    let half =
        t_quantile(0.5 + CONFIDENCE / 2.0, (n - 1) as f64) * sample_std(xs) / (n as f64).sqrt();
    Some(Interval {
        mean: m,
        lo: m - half,
        hi: m + half,
    })
}

/// The mean ± one sample standard deviation of `xs`. With one value the interval is that value;
/// `None` when `xs` is empty.
pub fn sd_interval(xs: &[f64]) -> Option<Interval> {
    let m = mean(xs);
    match xs.len() {
        0 => None,
        1 => Some(Interval {
            mean: m,
            lo: m,
            hi: m,
        }),
        _ => {
            let s = sample_std(xs);
            Some(Interval {
                mean: m,
                lo: m - s,
                hi: m + s,
            })
        }
    }
}

/// The `q` quantile (0 ≤ q ≤ 1) of sorted values, interpolating linearly between order statistics.
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    assert!(!sorted.is_empty());
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let i = pos.floor() as usize;
    let frac = pos - i as f64;
    if i + 1 < sorted.len() {
        sorted[i] * (1.0 - frac) + sorted[i + 1] * frac
    } else {
        sorted[i]
    }
}

/// The 95 % percentile-bootstrap interval for the mean of `xs`: `resamples` resamples with
/// replacement drawn from a ChaCha8 stream seeded with `seed` (so the same inputs and seed give
/// the same interval), the 2.5 % and 97.5 % quantiles of their means. `None` when `xs` is empty.
pub fn bootstrap_ci(xs: &[f64], resamples: usize, seed: u64) -> Option<Interval> {
    let n = xs.len();
    if n == 0 {
        return None;
    }
    let m = mean(xs);
    if n == 1 || resamples == 0 {
        return Some(Interval {
            mean: m,
            lo: m,
            hi: m,
        });
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut means: Vec<f64> = (0..resamples)
        .map(|_| (0..n).map(|_| xs[rng.gen_range(0..n)]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    let alpha = (1.0 - CONFIDENCE) / 2.0;
    Some(Interval {
        mean: m,
        lo: quantile_sorted(&means, alpha),
        hi: quantile_sorted(&means, 1.0 - alpha),
    })
}

/// The 95 % percentile-bootstrap interval for `mean(x) − mean(y)` of two independent samples:
/// each resample draws `x` and `y` with replacement on their own (ChaCha8, seeded with `seed`).
/// `None` when either is empty.
pub fn bootstrap_diff_ci(x: &[f64], y: &[f64], resamples: usize, seed: u64) -> Option<Interval> {
    if x.is_empty() || y.is_empty() {
        return None;
    }
    let m = mean(x) - mean(y);
    if (x.len() == 1 && y.len() == 1) || resamples == 0 {
        return Some(Interval {
            mean: m,
            lo: m,
            hi: m,
        });
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut draw = |xs: &[f64]| -> f64 {
        (0..xs.len())
            .map(|_| xs[rng.gen_range(0..xs.len())])
            .sum::<f64>()
            / xs.len() as f64
    };
    let mut diffs: Vec<f64> = (0..resamples).map(|_| draw(x) - draw(y)).collect();
    diffs.sort_by(f64::total_cmp);
    let alpha = (1.0 - CONFIDENCE) / 2.0;
    Some(Interval {
        mean: m,
        lo: quantile_sorted(&diffs, alpha),
        hi: quantile_sorted(&diffs, 1.0 - alpha),
    })
}

/// Trailing moving average with window `window` (≥ 1): element i is the mean of
/// `xs[i+1-window ..= i]`, or of all values so far while fewer than `window` exist.
pub fn moving_average(xs: &[f64], window: usize) -> Vec<f64> {
    let window = window.max(1);
    let mut out = Vec::with_capacity(xs.len());
    let mut sum = 0.0;
    for i in 0..xs.len() {
        sum += xs[i];
        if i >= window {
            sum -= xs[i - window];
        }
        out.push(sum / (i + 1).min(window) as f64);
    }
    out
}

/// `points` evenly spaced values from `start` to `end` inclusive (one value when `points` is 1
/// or the range is empty).
pub fn grid(start: f64, end: f64, points: usize) -> Vec<f64> {
    if points <= 1 || end <= start {
        return vec![start];
    }
    (0..points)
        .map(|i| start + (end - start) * i as f64 / (points - 1) as f64)
        .collect()
}

/// Samples the step function given by `(x, y)` points (x increasing) at each grid value: the y
/// of the last point with x ≤ t, or `None` before the first point.
pub fn step_at(xs: &[f64], ys: &[f64], grid: &[f64]) -> Vec<Option<f64>> {
    let mut out = Vec::with_capacity(grid.len());
    let mut j = 0;
    for &t in grid {
        while j < xs.len() && xs[j] <= t {
            j += 1;
        }
        out.push(if j == 0 { None } else { Some(ys[j - 1]) });
    }
    out
}

/// A seed for one named quantity, derived from the user's seed, so that every interval in a
/// report is reproducible on its own (independent of the order agents are processed in).
pub fn derive_seed(seed: u64, name: &str) -> u64 {
    // FNV-1a over the name, mixed with the seed.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325 ^ seed.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    for b in name.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn t_quantiles_match_tables() {
        // Two-sided 95 % critical values from standard tables.
        for (df, want) in [
            (1.0, 12.706_204_736),
            (2.0, 4.302_652_730),
            (3.0, 3.182_446_305),
            (4.0, 2.776_445_105),
            (9.0, 2.262_157_163),
            (29.0, 2.045_229_642),
            (1000.0, 1.962_339_081),
        ] {
            let got = t_quantile(0.975, df);
            assert!(close(got, want, 1e-6), "df {df}: {got} vs {want}");
        }
        assert!(close(t_quantile(0.025, 3.0), -3.182_446_305, 1e-6));
        assert!(close(t_quantile(0.5, 5.0), 0.0, 1e-9));
    }

    #[test]
    fn t_interval_of_one_to_four_by_hand() {
        // mean 2.5; s² = (2.25 + 0.25 + 0.25 + 2.25) / 3 = 5/3; s/√4 = 0.645497224;
        // t(0.975, 3) = 3.182446305 → half-width 2.054260.
        let ci = t_interval(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!(ci.mean, 2.5);
        let half = 3.182_446_305 * (5.0_f64 / 3.0).sqrt() / 2.0;
        assert!(close(half, 2.054_260, 1e-6));
        assert!(close(ci.lo, 2.5 - half, 1e-8), "{ci:?}");
        assert!(close(ci.hi, 2.5 + half, 1e-8), "{ci:?}");
        assert_eq!(t_interval(&[]), None);
        let one = t_interval(&[7.0]).unwrap();
        assert_eq!((one.lo, one.mean, one.hi), (7.0, 7.0, 7.0));
    }

    #[test]
    fn bootstrap_by_hand_for_two_values() {
        // Resampling [0, 1] twice gives means 0, 0.5, 0.5, 1 with probabilities 1/4, 1/2, 1/4:
        // the 2.5 % quantile is 0 and the 97.5 % one is 1.
        let ci = bootstrap_ci(&[0.0, 1.0], 4000, 1).unwrap();
        assert_eq!((ci.lo, ci.mean, ci.hi), (0.0, 0.5, 1.0));
        // A constant sample has a degenerate interval.
        let c = bootstrap_ci(&[3.0; 5], 500, 2).unwrap();
        assert_eq!((c.lo, c.mean, c.hi), (3.0, 3.0, 3.0));
    }

    #[test]
    fn bootstrap_is_deterministic_contains_the_mean_and_shrinks() {
        let sample = |n: usize, seed: u64| -> Vec<f64> {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            (0..n).map(|_| rng.gen_range(0.0..10.0)).collect()
        };
        let small = sample(10, 3);
        let a = bootstrap_ci(&small, 2000, 42).unwrap();
        let b = bootstrap_ci(&small, 2000, 42).unwrap();
        assert_eq!(a, b, "same seed, same interval");
        let c = bootstrap_ci(&small, 2000, 43).unwrap();
        assert_ne!(
            (a.lo, a.hi),
            (c.lo, c.hi),
            "another seed, another resampling"
        );
        assert!(a.lo < a.mean && a.mean < a.hi, "{a:?}");
        let big = sample(1000, 3);
        let d = bootstrap_ci(&big, 2000, 42).unwrap();
        assert!(d.lo < d.mean && d.mean < d.hi, "{d:?}");
        assert!(
            d.hi - d.lo < (a.hi - a.lo) / 3.0,
            "100x the data should shrink the interval ~10x: {a:?} vs {d:?}"
        );
        // For a large sample the bootstrap agrees with the t-interval.
        let t = t_interval(&big).unwrap();
        assert!(
            close(d.hi - d.lo, t.hi - t.lo, 0.1 * (t.hi - t.lo)),
            "{d:?} vs {t:?}"
        );
    }

    #[test]
    fn sd_interval_and_unpaired_bootstrap_by_hand() {
        let sd = sd_interval(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        let s = (5.0_f64 / 3.0).sqrt();
        assert_eq!((sd.mean, sd.lo, sd.hi), (2.5, 2.5 - s, 2.5 + s));
        assert_eq!(sd_interval(&[]), None);
        assert_eq!(sd_interval(&[2.0]).unwrap().lo, 2.0);
        // x = [0, 1], y = [0]: resampled differences are 0, 0.5, 0.5, 1 as for bootstrap_ci.
        let d = bootstrap_diff_ci(&[0.0, 1.0], &[0.0], 4000, 1).unwrap();
        assert_eq!((d.lo, d.mean, d.hi), (0.0, 0.5, 1.0));
        let c = bootstrap_diff_ci(&[3.0; 4], &[1.0; 3], 100, 1).unwrap();
        assert_eq!((c.lo, c.mean, c.hi), (2.0, 2.0, 2.0));
        assert_eq!(bootstrap_diff_ci(&[], &[1.0], 10, 1), None);
    }

    #[test]
    fn moving_average_by_hand() {
        let xs = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(moving_average(&xs, 1), xs.to_vec());
        assert_eq!(moving_average(&xs, 2), vec![1.0, 1.5, 2.5, 3.5, 4.5]);
        assert_eq!(moving_average(&xs, 3), vec![1.0, 1.5, 2.0, 3.0, 4.0]);
        assert_eq!(moving_average(&xs, 10), vec![1.0, 1.5, 2.0, 2.5, 3.0]);
        assert!(moving_average(&[], 3).is_empty());
    }

    #[test]
    fn grid_and_step_sampling() {
        assert_eq!(grid(0.0, 1.0, 5), vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        assert_eq!(grid(2.0, 2.0, 5), vec![2.0]);
        let g = [0.0, 0.5, 1.0, 1.5, 2.5];
        assert_eq!(
            step_at(&[0.5, 1.2, 2.0], &[10.0, 20.0, 30.0], &g),
            vec![None, Some(10.0), Some(10.0), Some(20.0), Some(30.0)]
        );
    }

    #[test]
    fn means_and_std() {
        assert_eq!(mean(&[1.0, 2.0, 6.0]), 3.0);
        assert!(mean(&[]).is_nan());
        assert!(close(
            sample_std(&[1.0, 2.0, 3.0, 4.0]),
            (5.0_f64 / 3.0).sqrt(),
            1e-12
        ));
        assert_ne!(derive_seed(0, "a"), derive_seed(0, "b"));
        assert_ne!(derive_seed(0, "a"), derive_seed(1, "a"));
    }
}
