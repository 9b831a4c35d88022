//! Comparing two agents over repetitions: for the early return, the AUC and the final return,
//! the difference A − B with a 95 % percentile-bootstrap interval and a two-sided permutation
//! p-value.
//!
//! When both agents ran the same set of seeds, repetitions are paired by seed: the difference is
//! the mean of the per-seed differences, its interval the bootstrap of that mean, and the test
//! the sign-flip permutation of the per-seed differences. Otherwise the samples are independent:
//! the difference of the means, a bootstrap resampling each agent on its own, and the
//! label-permutation test. See [`crate::permutation`] for when a test is exact.

use crate::agent_summary::AgentSummary;
use crate::estimate::Estimate;
use crate::learning::Learned;
use crate::permutation::{self, PermutationTest};
use crate::stats;
use crate::streams::Streams;
use crate::verdict::{self, Tost, Word};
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
    /// `true` when `p_value` enumerates every rearrangement.
    pub exact: bool,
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
    /// Whether the pairs share random streams (set by [`crate::generate`]).
    pub streams: Option<Streams>,
    /// The verdict on the window return (set by [`add_verdicts`]).
    pub verdict: Option<Verdict>,
}

/// The verdict on a comparison's window return: the tests and the word (see
/// [`crate::verdict`]).
#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    /// The window, in words (A's; B's too when it differs).
    pub window: String,
    /// Pairs (paired) or repetitions of A and B together (unpaired) with a window return.
    pub n: usize,
    /// A − B of the window return (mean of the per-seed differences when paired).
    pub difference: f64,
    /// The 90 % Student-t interval of the difference (paired t, or Welch's t when unpaired):
    /// `[lo, hi]`; `None` with fewer than two values a side.
    pub interval90: Option<[f64; 2]>,
    /// The two-sided permutation p-value (exact sign flips when paired, up to 20 pairs).
    pub p_value: f64,
    /// `true` when `p_value` enumerates every rearrangement.
    pub exact: bool,
    /// The smallest p-value the exact test can give with these pairs (2 / 2ⁿ), when paired.
    pub smallest_p: Option<f64>,
    /// `p_value` adjusted by Holm's method across the comparisons of the report.
    pub holm_p: f64,
    /// Comparisons in the Holm family.
    pub family: usize,
    /// TOST within ±Δ (only with `--sesoi` and at least two values a side).
    pub tost: Option<Tost>,
    /// The word: `better`, `worse`, `equivalent` or `inconclusive`.
    pub word: Word,
    /// What B's learning check says.
    pub b_learned: Learned,
    /// The verdict as the summary prints it: the word where B learned, else `no verdict: B did
    /// not learn` (or why else there is none).
    pub shaping_verdict: String,
    /// Caveats (window in the warm-up, too few pairs for p < 0.05, …).
    pub notes: Vec<String>,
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
    let diff = |what: &str, ea: &Estimate, eb: &Estimate| {
        difference((a, b), what, (ea, eb), seeds.as_deref(), resamples, seed)
    };
    let (early_return, _) = diff("early", &a.early_return, &b.early_return);
    let (auc, _) = diff("auc", &a.auc, &b.auc);
    let (final_return, test) = diff("final", &a.final_return, &b.final_return);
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
        streams: None,
        verdict: None,
    }
}

/// A − B of one number, `ea` of agent `a` against `eb` of agent `b` (`what` names it in the
/// seeds of its draws), paired by `seeds` when given: the difference with its bootstrap
/// interval and the permutation test it was tested with.
fn difference(
    (a, b): (&AgentSummary, &AgentSummary),
    what: &str,
    (ea, eb): (&Estimate, &Estimate),
    seeds: Option<&[u64]>,
    resamples: usize,
    seed: u64,
) -> (Difference, PermutationTest) {
    let key =
        |part: &str| stats::derive_seed(seed, &format!("{} - {}/{what}/{part}", a.name, b.name));
    let (interval, test, per_seed) = match seeds {
        Some(seeds) => {
            let d = paired(a, b, ea, eb, seeds);
            let values = finite(&d);
            (
                stats::bootstrap_ci(&values, resamples, key("interval")),
                permutation::sign_flip_with(
                    &values,
                    (resamples as u64).max(permutation::EXACT_SIGN_FLIPS),
                    resamples,
                    key("test"),
                ),
                Some(d),
            )
        }
        None => {
            let (x, y) = (finite(&ea.per_repetition), finite(&eb.per_repetition));
            (
                stats::bootstrap_diff_ci(&x, &y, resamples, key("interval")),
                permutation::label_permutation(&x, &y, resamples, key("test")),
                None,
            )
        }
    };
    let interval = interval.unwrap_or(stats::Interval {
        mean: f64::NAN,
        lo: f64::NAN,
        hi: f64::NAN,
    });
    let difference = Difference {
        difference: interval.mean,
        lo: interval.lo,
        hi: interval.hi,
        p_value: test.p_value,
        exact: test.exact,
        per_seed,
    };
    (difference, test)
}

/// The finite values of `xs`.
fn finite(xs: &[f64]) -> Vec<f64> {
    xs.iter().copied().filter(|x| x.is_finite()).collect()
}

/// Sets the verdict of every comparison of a report on the window return: Holm's correction
/// over the comparisons' permutation p-values, TOST within ±`sesoi` when given, the word, and
/// the verdict gated on B's learning check. `agents` are the report's agents (A and B of each
/// comparison among them).
pub fn add_verdicts(comparisons: &mut [Comparison], agents: &[AgentSummary], sesoi: Option<f64>) {
    let holm = verdict::holm(
        &comparisons
            .iter()
            .map(|c| c.early_return.p_value)
            .collect::<Vec<_>>(),
    );
    let family = comparisons.len();
    for (c, holm_p) in comparisons.iter_mut().zip(holm) {
        let find = |name: &str| agents.iter().find(|a| a.name == name);
        let (Some(a), Some(b)) = (find(&c.a), find(&c.b)) else {
            continue;
        };
        c.verdict = Some(window_verdict(c, (a, b), (holm_p, family), sesoi));
    }
}

/// The verdict on comparison `c` of agents `a` and `b`, whose Holm-adjusted p-value is
/// `holm_p` in a family of `family` comparisons, with TOST within ±`sesoi` when given.
fn window_verdict(
    c: &Comparison,
    (a, b): (&AgentSummary, &AgentSummary),
    (holm_p, family): (f64, usize),
    sesoi: Option<f64>,
) -> Verdict {
    // The per-seed differences (paired), or A's and B's window returns (unpaired).
    let (d, x, y): (Vec<f64>, Vec<f64>, Vec<f64>) = match &c.early_return.per_seed {
        Some(d) => (finite(d), Vec::new(), Vec::new()),
        None => (
            Vec::new(),
            finite(&a.early_return.per_repetition),
            finite(&b.early_return.per_repetition),
        ),
    };
    let run_tost = |delta: f64| {
        if c.paired {
            verdict::tost_paired(&d, delta)
        } else {
            verdict::tost_unpaired(&x, &y, delta)
        }
    };
    let tost = sesoi.and_then(run_tost);
    let difference = c.early_return.difference;
    let word = verdict::classify(difference, holm_p, tost.map(|t| t.equivalent));
    let smallest_p = c.paired.then(|| verdict::smallest_sign_flip_p(d.len()));
    Verdict {
        window: window_words(a, b),
        n: if c.paired { d.len() } else { x.len() + y.len() },
        difference,
        interval90: run_tost(f64::INFINITY).map(|t| [t.lo90, t.hi90]),
        p_value: c.early_return.p_value,
        exact: c.early_return.exact,
        smallest_p,
        holm_p,
        family,
        tost,
        word,
        b_learned: b.learning.learned,
        shaping_verdict: shaping_verdict(word, a, b),
        notes: notes(c, (a, b), (smallest_p, d.len()), sesoi, tost.is_some()),
    }
}

/// The window of a verdict in words: A's, or A's and B's when they differ.
fn window_words(a: &AgentSummary, b: &AgentSummary) -> String {
    if a.window.words == b.window.words {
        a.window.words.clone()
    } else {
        format!("A: {}; B: {}", a.window.words, b.window.words)
    }
}

/// The verdict as the summary prints it: `word` where B learned and the window is not inside
/// a warm-up, else `no verdict` and why.
fn shaping_verdict(word: Word, a: &AgentSummary, b: &AgentSummary) -> String {
    if [a, b].iter().any(|s| s.window.inside_warmup) {
        return "no verdict: the window lies inside the warm-up".to_string();
    }
    match b.learning.learned {
        Learned::Yes => word.as_str().to_string(),
        Learned::No => "no verdict: B did not learn".to_string(),
        Learned::Unknown => format!(
            "no verdict: B's learning is unknown ({})",
            b.learning.reason
        ),
    }
}

/// The caveats of the verdict on `c` (agents `a` and `b`): too few pairs (`pairs`, whose
/// exact test cannot go below `smallest_p`) for p < 0.05, equivalence not tested (no `sesoi`,
/// or not `tested`), pairs that do not share random streams, and windows reaching into a
/// warm-up.
fn notes(
    c: &Comparison,
    (a, b): (&AgentSummary, &AgentSummary),
    (smallest_p, pairs): (Option<f64>, usize),
    sesoi: Option<f64>,
    tested: bool,
) -> Vec<String> {
    let mut notes = Vec::new();
    if let Some(p) = smallest_p.filter(|_| c.early_return.exact) {
        if p >= verdict::ALPHA {
            notes.push(format!(
                "with {pairs} pairs the smallest exact p is {p:.4}: better or worse cannot be reached"
            ));
        }
    }
    if sesoi.is_none() {
        notes.push("no --sesoi: equivalence not tested".into());
    } else if !tested {
        notes.push("fewer than two values a side: equivalence not tested".into());
    }
    if let Some(s) = &c.streams {
        if c.paired && !s.shared {
            notes.push(format!(
                "pairs do not share random streams ({}): the difference includes two draws of initialisation, exploration and tracks",
                s.reason
            ));
        }
    }
    for s in [a, b] {
        if let Some(flag) = s.window.flag() {
            notes.push(format!("{}: {flag}", s.name));
        }
    }
    notes
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent_summary::summarise;
    use crate::testing::two_agents;
    use crate::window::WindowSpec;

    #[test]
    fn paired_by_seed_by_hand() {
        let [x, y] = two_agents();
        let spec = WindowSpec::Episodes { first: 3 };
        let (s, o) = (summarise(&x, spec, 1000, 7), summarise(&y, spec, 1000, 7));
        let c = compare(&s, &o, 1000, 7);
        assert!(c.paired && c.exact && c.permutations == 4);
        assert_eq!(c.seeds, Some(vec![0, 1]));
        // AUC: x/a 5 and 10, y/a 1 and 2 → per-seed differences 4 and 8.
        assert_eq!(c.auc.per_seed, Some(vec![4.0, 8.0]));
        assert_eq!((c.auc.difference, c.auc.p_value), (6.0, 0.5));
    }
}
