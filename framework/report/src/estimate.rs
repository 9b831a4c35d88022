//! An estimate over repetitions (a mean with its bootstrap interval and the values it is
//! computed from), and the last episodes of a repetition whose mean is its final return.

use crate::stats::{self, Interval};
use serde::Serialize;

/// The fraction of a repetition's last episodes whose mean return is its final return.
pub const FINAL_FRACTION: f64 = 0.1;

/// An estimate over repetitions: the mean and its 95 % percentile-bootstrap interval, and the
/// per-repetition values it is computed from.
#[derive(Debug, Clone, Serialize)]
pub struct Estimate {
    /// Mean over repetitions.
    pub mean: f64,
    /// Lower bound of the 95 % bootstrap interval.
    pub lo: f64,
    /// Upper bound of the 95 % bootstrap interval.
    pub hi: f64,
    /// One value per repetition, in the order of the agent's repetitions (its `sources`).
    pub per_repetition: Vec<f64>,
}

impl Estimate {
    /// The mean of `values` with its bootstrap interval (`resamples` resamples, seeded `seed`),
    /// over the finite values (a repetition without a value is NaN, `null` in JSON); NaN when
    /// none is finite.
    pub fn new(values: Vec<f64>, resamples: usize, seed: u64) -> Estimate {
        let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        let Interval { mean, lo, hi } =
            stats::bootstrap_ci(&finite, resamples, seed).unwrap_or(Interval {
                mean: f64::NAN,
                lo: f64::NAN,
                hi: f64::NAN,
            });
        Estimate {
            mean,
            lo,
            hi,
            per_repetition: values,
        }
    }
}

/// The episodes a repetition's final return averages: the last 10 %, at least one.
pub fn final_window(episodes: usize) -> usize {
    ((episodes as f64 * FINAL_FRACTION).ceil() as usize).clamp(1, episodes.max(1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn final_window_is_ten_percent_at_least_one() {
        assert_eq!(final_window(1), 1);
        assert_eq!(final_window(9), 1);
        assert_eq!(final_window(10), 1);
        assert_eq!(final_window(11), 2);
        assert_eq!(final_window(100), 10);
        assert_eq!(final_window(0), 1);
    }
}
