//! Verdicts on comparisons: Holm's correction across the comparisons of one report, the
//! two one-sided tests (TOST) of equivalence within ±Δ, and the word each comparison gets.
//!
//! For a comparison A − B of the window return (per-seed differences `d` when paired):
//! - the difference test is the exact two-sided sign-flip permutation test of `d` (see
//!   [`crate::permutation`]; the label permutation when unpaired), its p-values adjusted by
//!   [`holm`] across the report's comparisons;
//! - the equivalence test is TOST at α = 0.05 with the Student-t distribution: paired t of `d`
//!   (Welch's t when unpaired); it passes when the 90 % t interval of the difference lies
//!   inside (−Δ, Δ), Δ being `--sesoi`. It is not adjusted (each equivalence claim is tested
//!   at its own level);
//! - the word ([`classify`]): `better` when the Holm-adjusted p < 0.05 and the mean
//!   difference is positive, `worse` when it is negative; otherwise `equivalent` when TOST
//!   passes; otherwise `inconclusive`.

use crate::stats::{self, Interval};
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, StudentsT};

/// The significance level of the difference and equivalence tests.
pub const ALPHA: f64 = 0.05;

/// Holm's step-down adjustment of `p` (in the given order): with the p-values sorted
/// ascending, the i-th (from 0) becomes `max over j ≤ i of min(1, (m − j) · p_(j))`.
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
    let mut adjusted = vec![0.0; m];
    let mut running: f64 = 0.0;
    for (rank, &i) in order.iter().enumerate() {
        running = running.max(((m - rank) as f64 * p[i]).min(1.0));
        adjusted[i] = running;
    }
    adjusted
}

/// The outcome of a TOST of equivalence within ±Δ.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Tost {
    /// Δ, the smallest effect of interest.
    pub sesoi: f64,
    /// The mean difference.
    pub difference: f64,
    /// Lower bound of the 90 % Student-t interval of the difference.
    pub lo90: f64,
    /// Upper bound of the 90 % Student-t interval of the difference.
    pub hi90: f64,
    /// Degrees of freedom of the t distribution (n − 1 paired, Welch–Satterthwaite unpaired).
    pub df: f64,
    /// The larger of the two one-sided p-values (H0: difference ≤ −Δ, H0: difference ≥ Δ).
    pub p_value: f64,
    /// `true` when `p_value` < 0.05, i.e. the 90 % interval lies inside (−Δ, Δ).
    pub equivalent: bool,
}

/// TOST for a difference with estimate `m`, standard error `se` and `df` degrees of freedom.
fn tost(m: f64, se: f64, df: f64, delta: f64) -> Tost {
    let (lo90, hi90, p_value) = if se > 0.0 {
        let t = StudentsT::new(0.0, 1.0, df).expect("df > 0");
        let half = t.inverse_cdf(1.0 - ALPHA) * se;
        let p_lower = 1.0 - t.cdf((m + delta) / se);
        let p_upper = t.cdf((m - delta) / se);
        (m - half, m + half, p_lower.max(p_upper))
    } else {
        // No spread: the difference is known exactly.
        (m, m, if m.abs() < delta { 0.0 } else { 1.0 })
    };
    Tost {
        sesoi: delta,
        difference: m,
        lo90,
        hi90,
        df,
        p_value,
        equivalent: p_value < ALPHA,
    }
}

/// TOST of the paired differences `d` within ±`delta` (paired t, n − 1 degrees of freedom);
/// `None` with fewer than two differences.
pub fn tost_paired(d: &[f64], delta: f64) -> Option<Tost> {
    let n = d.len();
    if n < 2 {
        return None;
    }
    let se = stats::sample_std(d) / (n as f64).sqrt();
    Some(tost(stats::mean(d), se, (n - 1) as f64, delta))
}

/// TOST of `mean(x) − mean(y)` of independent samples within ±`delta` (Welch's t); `None`
/// when either has fewer than two values.
pub fn tost_unpaired(x: &[f64], y: &[f64], delta: f64) -> Option<Tost> {
    let (nx, ny) = (x.len() as f64, y.len() as f64);
    if nx < 2.0 || ny < 2.0 {
        return None;
    }
    let (vx, vy) = (
        stats::sample_std(x).powi(2) / nx,
        stats::sample_std(y).powi(2) / ny,
    );
    let se = (vx + vy).sqrt();
    let df = if vx + vy > 0.0 {
        (vx + vy).powi(2) / (vx * vx / (nx - 1.0) + vy * vy / (ny - 1.0))
    } else {
        nx + ny - 2.0
    };
    Some(tost(stats::mean(x) - stats::mean(y), se, df, delta))
}

/// The Student-t interval of the mean of `xs` at `level` (e.g. 0.95); the value itself with
/// one value, `None` when empty.
pub fn t_interval_at(xs: &[f64], level: f64) -> Option<Interval> {
    let n = xs.len();
    let m = stats::mean(xs);
    match n {
        0 => None,
        1 => Some(Interval {
            mean: m,
            lo: m,
            hi: m,
        }),
        _ => {
            let half = stats::t_quantile(0.5 + level / 2.0, (n - 1) as f64) * stats::sample_std(xs)
                / (n as f64).sqrt();
            Some(Interval {
                mean: m,
                lo: m - half,
                hi: m + half,
            })
        }
    }
}

/// The verdict on a comparison A − B.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Word {
    /// A's mean is higher, with Holm-adjusted p < 0.05.
    Better,
    /// A's mean is lower, with Holm-adjusted p < 0.05.
    Worse,
    /// Not different at 0.05 after Holm, and TOST shows the difference is inside ±Δ.
    Equivalent,
    /// Neither: the data do not decide.
    Inconclusive,
}

impl Word {
    /// The word as printed.
    pub fn as_str(self) -> &'static str {
        match self {
            Word::Better => "better",
            Word::Worse => "worse",
            Word::Equivalent => "equivalent",
            Word::Inconclusive => "inconclusive",
        }
    }
}

/// The word for a comparison with mean difference `difference`, Holm-adjusted p-value
/// `holm_p` and TOST outcome `equivalent` (`None` when TOST was not run: no `--sesoi`, or too
/// few repetitions).
pub fn classify(difference: f64, holm_p: f64, equivalent: Option<bool>) -> Word {
    if holm_p < ALPHA && difference > 0.0 {
        Word::Better
    } else if holm_p < ALPHA && difference < 0.0 {
        Word::Worse
    } else if equivalent == Some(true) {
        Word::Equivalent
    } else {
        Word::Inconclusive
    }
}

/// The smallest two-sided p-value an exact sign-flip test of `n` pairs can give: 2 / 2ⁿ (1
/// with no pairs).
pub fn smallest_sign_flip_p(n: usize) -> f64 {
    if n == 0 {
        1.0
    } else {
        (2.0 / 2f64.powi(n as i32)).min(1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn holm_by_hand() {
        // Sorted: 0.01 × 3 = 0.03; 0.03 × 2 = 0.06; 0.04 × 1 = 0.04, raised to 0.06.
        let got = holm(&[0.01, 0.04, 0.03]);
        let want = [0.03, 0.06, 0.06];
        for (g, w) in got.iter().zip(want) {
            assert!(close(*g, w, 1e-12), "{got:?}");
        }
        // Capped at 1, one p-value unchanged, none at all.
        assert_eq!(holm(&[0.5, 0.6]), vec![1.0, 1.0]);
        assert_eq!(holm(&[0.02]), vec![0.02]);
        assert!(holm(&[]).is_empty());
        // Ties: 0.02 × 2 = 0.04 for both.
        assert_eq!(holm(&[0.02, 0.02]), vec![0.04, 0.04]);
    }

    #[test]
    fn tost_by_hand() {
        // d = 1, 2, 3, 4: mean 2.5, s = √(5/3), se = s/2 = 0.645497, df 3,
        // t(0.95, 3) = 2.353363 → 90 % interval 2.5 ± 1.519090.
        let d = [1.0, 2.0, 3.0, 4.0];
        let t = tost_paired(&d, 5.0).unwrap();
        let se = (5.0_f64 / 3.0).sqrt() / 2.0;
        assert!(close(t.lo90, 2.5 - 2.353_363_435 * se, 1e-6), "{t:?}");
        assert!(close(t.hi90, 2.5 + 2.353_363_435 * se, 1e-6), "{t:?}");
        assert!(close(t.lo90, 0.980_910, 1e-6) && close(t.hi90, 4.019_090, 1e-6));
        // The binding one-sided test is H0: diff ≥ 5, t = (2.5 − 5)/se = −√15; with 3 df the
        // t CDF is 1/2 + (u/(1 + u²) + atan u)/π at u = t/√3 = −√5:
        // p = 1/2 − (√5/6 + atan √5)/π = 0.015233.
        let s5 = 5.0_f64.sqrt();
        let p = 0.5 - (s5 / 6.0 + s5.atan()) / std::f64::consts::PI;
        assert!(close(p, 0.015_233, 1e-6), "{p}");
        assert!(close(t.p_value, p, 1e-9), "{t:?} vs {p}");
        assert!(t.equivalent);
        // Δ = 3: the interval reaches 4.02 > 3. t = −0.5/se, u = −1/√5:
        // p = 1/2 − ((1/√5)/(1.2) + atan(1/√5))/π = 0.247513.
        let t3 = tost_paired(&d, 3.0).unwrap();
        let u = 1.0 / s5;
        let p3 = 0.5 - (u / 1.2 + u.atan()) / std::f64::consts::PI;
        assert!(close(p3, 0.247_513, 1e-6), "{p3}");
        assert!(close(t3.p_value, p3, 1e-9) && !t3.equivalent, "{t3:?}");
        // Constant differences: inside or outside, exactly.
        assert!(tost_paired(&[1.0, 1.0, 1.0], 2.0).unwrap().equivalent);
        assert!(!tost_paired(&[3.0, 3.0], 2.0).unwrap().equivalent);
        assert_eq!(tost_paired(&[1.0], 2.0), None);
    }

    #[test]
    fn welch_tost_by_hand() {
        // x = 1, 3 (mean 2, var 2), y = 0, 0, 3 (mean 1, var 3): var/n = 1 and 1, se = √2,
        // df = 4 / (1/1 + 1/2) = 8/3.
        let t = tost_unpaired(&[1.0, 3.0], &[0.0, 0.0, 3.0], 10.0).unwrap();
        assert!(close(t.difference, 1.0, 1e-12));
        assert!(close(t.df, 8.0 / 3.0, 1e-12), "{t:?}");
        let half = StudentsT::new(0.0, 1.0, 8.0 / 3.0)
            .unwrap()
            .inverse_cdf(0.95)
            * 2f64.sqrt();
        assert!(close(t.hi90 - t.lo90, 2.0 * half, 1e-9), "{t:?}");
        assert!(tost_unpaired(&[1.0], &[1.0, 2.0], 1.0).is_none());
    }

    #[test]
    fn classification_by_hand() {
        assert_eq!(classify(2.0, 0.01, None), Word::Better);
        assert_eq!(classify(-2.0, 0.049, Some(false)), Word::Worse);
        // Significance comes first: a significant small difference is better, not equivalent.
        assert_eq!(classify(0.5, 0.01, Some(true)), Word::Better);
        assert_eq!(classify(0.5, 0.06, Some(true)), Word::Equivalent);
        assert_eq!(classify(0.5, 0.05, Some(false)), Word::Inconclusive);
        assert_eq!(classify(5.0, 0.2, None), Word::Inconclusive);
        assert_eq!(Word::Equivalent.as_str(), "equivalent");
        // Five pairs: the smallest exact p is 2/32 = 0.0625, above 0.05.
        assert_eq!(smallest_sign_flip_p(5), 0.0625);
        assert_eq!(smallest_sign_flip_p(8), 2.0 / 256.0);
        let ci = t_interval_at(&[1.0, 2.0, 3.0, 4.0], 0.90).unwrap();
        assert!(close(ci.lo, 0.980_910, 1e-6), "{ci:?}");
    }
}
