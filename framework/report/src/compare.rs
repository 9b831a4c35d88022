//! Comparing two agents over repetitions: for the early return, the AUC and the final return,
//! the difference A − B with a 95 % percentile-bootstrap interval and a two-sided permutation
//! p-value.
//!
//! When both agents ran the same set of seeds, repetitions are paired by seed: the difference is
//! the mean of the per-seed differences, its interval the bootstrap of that mean, and the test
//! the sign-flip permutation of the per-seed differences. Otherwise the samples are independent:
//! the difference of the means, a bootstrap resampling each agent on its own, and the
//! label-permutation test. See [`crate::permutation`] for when a test is exact.

use crate::permutation::{self, PermutationTest};
use crate::stats;
use crate::summary::{AgentSummary, Estimate};
use serde::Serialize;

/// The difference A − B of one number.
#[derive(Debug, Clone, Serialize)]
pub struct Difference {
    /// A − B: the mean of the per-seed differences (paired), or of A minus the mean of B.
    pub difference: f64,
    /// Lower bound of the 95 % bootstrap interval.
    pub lo: f64,
    /// Upper bound of the 95 % bootstrap interval.
    pub hi: f64,
    /// The two-sided permutation-test p-value.
    pub p_value: f64,
    /// The per-seed differences A − B, in the order of [`Comparison::seeds`] (paired only).
    pub per_seed: Option<Vec<f64>>,
}

/// Agent A against agent B.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// Agent A's label.
    pub a: String,
    /// Agent B's label.
    pub b: String,
    /// `true` when the repetitions are paired by seed.
    pub paired: bool,
    /// The seeds, in increasing order, when paired.
    pub seeds: Option<Vec<u64>>,
    /// The test, in words (`sign-flip permutation of the per-seed differences` or
    /// `label permutation`).
    pub test: String,
    /// `true` when the p-values enumerate every rearrangement.
    pub exact: bool,
    /// Rearrangements per p-value (all of them when exact, else the Monte Carlo draws).
    pub permutations: u64,
    /// Mean return over the first episodes (`early_episodes` of the summary).
    pub early_return: Difference,
    /// Mean return over all episodes.
    pub auc: Difference,
    /// Mean return over the last 10 % of episodes.
    pub final_return: Difference,
}

/// The seeds both agents ran, in increasing order, when they ran the same set.
fn common_seeds(a: &AgentSummary, b: &AgentSummary) -> Option<Vec<u64>> {
    let distinct = |s: &AgentSummary| {
        let seeds: Option<Vec<u64>> = s.seeds.iter().copied().collect();
        let mut seeds = seeds?;
        seeds.sort_unstable();
        let n = seeds.len();
        seeds.dedup();
        (seeds.len() == n).then_some(seeds)
    };
    let (sa, sb) = (distinct(a)?, distinct(b)?);
    (sa == sb).then_some(sa)
}

/// A's values minus B's, seed by seed (in the order of `seeds`).
fn paired(
    a: &AgentSummary,
    b: &AgentSummary,
    ea: &Estimate,
    eb: &Estimate,
    seeds: &[u64],
) -> Vec<f64> {
    let at = |s: &AgentSummary, e: &Estimate, seed: u64| {
        let i = s
            .seeds
            .iter()
            .position(|x| *x == Some(seed))
            .expect("a common seed");
        e.per_repetition[i]
    };
    seeds
        .iter()
        .map(|&seed| at(a, ea, seed) - at(b, eb, seed))
        .collect()
}

/// Compares `a` with `b`; intervals and Monte Carlo tests use `resamples` draws seeded from
/// `seed` and the two labels.
pub fn compare(a: &AgentSummary, b: &AgentSummary, resamples: usize, seed: u64) -> Comparison {
    let seeds = common_seeds(a, b);
    let mut test = PermutationTest {
        p_value: 1.0,
        exact: true,
        permutations: 1,
    };
    let mut diff = |what: &str, ea: &Estimate, eb: &Estimate| {
        let key = |part: &str| {
            stats::derive_seed(seed, &format!("{} - {}/{what}/{part}", a.name, b.name))
        };
        let (interval, t, per_seed) = match &seeds {
            Some(seeds) => {
                let d = paired(a, b, ea, eb, seeds);
                (
                    stats::bootstrap_ci(&d, resamples, key("interval")),
                    permutation::sign_flip(&d, resamples, key("test")),
                    Some(d),
                )
            }
            None => (
                stats::bootstrap_diff_ci(
                    &ea.per_repetition,
                    &eb.per_repetition,
                    resamples,
                    key("interval"),
                ),
                permutation::label_permutation(
                    &ea.per_repetition,
                    &eb.per_repetition,
                    resamples,
                    key("test"),
                ),
                None,
            ),
        };
        test = t;
        let interval = interval.unwrap_or(stats::Interval {
            mean: f64::NAN,
            lo: f64::NAN,
            hi: f64::NAN,
        });
        Difference {
            difference: interval.mean,
            lo: interval.lo,
            hi: interval.hi,
            p_value: t.p_value,
            per_seed,
        }
    };
    let early_return = diff("early", &a.early_return, &b.early_return);
    let auc = diff("auc", &a.auc, &b.auc);
    let final_return = diff("final", &a.final_return, &b.final_return);
    Comparison {
        a: a.name.clone(),
        b: b.name.clone(),
        paired: seeds.is_some(),
        test: if seeds.is_some() {
            "sign-flip permutation of the per-seed differences".into()
        } else {
            "label permutation".into()
        },
        seeds,
        exact: test.exact,
        permutations: test.permutations,
        early_return,
        auc,
        final_return,
    }
}
