//! A report as a whole: its settings, inputs and figures, every agent's numbers and every
//! comparison with its verdict, the methods in words. `summary.json` is a [`Summary`]
//! serialised; `summary.md` is one rendered (module `markdown`).

use crate::agent_summary::AgentSummary;
use crate::compare::Comparison;
use crate::learning;
use crate::window::WindowSpec;
use serde::Serialize;

/// `summary.json`: the settings, the inputs, the figures, every agent's numbers and every
/// pair's comparison.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The run directories read, as given.
    pub inputs: Vec<String>,
    /// Moving-average window (episodes) of the curves.
    pub smooth: usize,
    /// Bootstrap resamples per interval (and the most rearrangements a permutation test
    /// enumerates, else its Monte Carlo draws).
    pub bootstrap_resamples: usize,
    /// The bootstrap seed.
    pub seed: u64,
    /// The confidence level of every interval.
    pub confidence: f64,
    /// The band on the figures: `ci95` or `sd`.
    pub band: String,
    /// How the curves' bands are computed.
    pub band_method: String,
    /// How the table's intervals are computed.
    pub interval_method: String,
    /// The episodes the early return averages with an episode window (`--early K`); `null`
    /// with a decision window (see `window`).
    pub early_episodes: Option<usize>,
    /// The window of the early return.
    pub window: ReportWindow,
    /// Δ of the equivalence tests (`--sesoi`), in return points.
    pub sesoi: Option<f64>,
    /// The agent every comparison is made against (`--baseline`), when given.
    pub baseline: Option<String>,
    /// How the verdicts are reached, in words.
    pub verdict_method: String,
    /// How the learning check is made, in words.
    pub learning_method: String,
    /// How agents are compared.
    pub comparison_method: String,
    /// The figures written (file names in the output directory).
    pub figures: Vec<String>,
    /// Warnings (e.g. stages or rows left out).
    pub warnings: Vec<String>,
    /// One entry per agent.
    pub agents: Vec<AgentSummary>,
    /// One entry per pair of agents (A before B in the order of `agents`).
    pub comparisons: Vec<Comparison>,
}

/// The window of a report's early return.
#[derive(Debug, Clone, Serialize)]
pub struct ReportWindow {
    /// `after_warmup` (the default), `decisions` (`--early-decisions`) or `episodes`
    /// (`--early`).
    pub kind: String,
    /// The window in words, e.g. `episodes starting in decisions 1 000–5 000`.
    pub words: String,
    /// Decisions after the warm-up (`after_warmup`).
    pub decisions_after_warmup: Option<u64>,
    /// First decision (`decisions`).
    pub from_decision: Option<u64>,
    /// The decision after the last (`decisions`).
    pub to_decision: Option<u64>,
}

impl ReportWindow {
    /// The report's window for `spec`, worded for agents with warm-ups `warmups`.
    pub fn new(spec: WindowSpec, warmups: &[u64]) -> ReportWindow {
        let (from, to) = match spec {
            WindowSpec::Decisions { from, to } => (Some(from), Some(to)),
            _ => (None, None),
        };
        ReportWindow {
            kind: spec.kind().into(),
            words: spec.report_words(warmups),
            decisions_after_warmup: match spec {
                WindowSpec::AfterWarmup { decisions } => Some(decisions),
                _ => None,
            },
            from_decision: from,
            to_decision: to,
        }
    }
}

/// The verdicts' method, in words, for a report with Δ `sesoi`.
pub fn verdict_method(sesoi: Option<f64>) -> String {
    let tost = match sesoi {
        Some(d) => format!(
            "otherwise `equivalent` when TOST at α = 0.05 passes, i.e. the 90 % Student-t interval of the difference (paired t of the per-seed differences; Welch's t when unpaired) lies inside ±{d} (--sesoi; not adjusted)"
        ),
        None => "no --sesoi was given, so equivalence is not tested".to_string(),
    };
    format!(
        "on the window return: `better` / `worse` when the Holm-adjusted (across this report's comparisons) two-sided permutation p < 0.05 (exact sign flips of the per-seed differences when paired, up to 20 pairs; label permutation when unpaired) and A − B > 0 / < 0; {tost}; otherwise `inconclusive`. The shaping verdict is the word only where B learned (learning check), else `no verdict`"
    )
}

/// The learning check's method, in words.
pub fn learning_method() -> String {
    format!(
        "per repetition, the mean return of the episodes starting after the warm-up minus that of the episodes starting inside it; the mean over repetitions with its {:.0} % Student-t interval; learned when the interval lies above 0",
        learning::LEVEL * 100.0
    )
}

/// The comparisons' method, in words, for `resamples` resamples.
pub fn comparison_method(resamples: usize) -> String {
    format!(
        "difference A − B with a percentile-bootstrap interval over repetitions and a two-sided permutation test: \
         paired by seed when both agents ran the same seeds (sign flips of the per-seed differences), \
         else unpaired (permutations of the agent labels); exact when there are at most {} sign vectors (paired) or {resamples} splits (unpaired), \
         else {resamples} Monte Carlo draws with p = (1 + count) / (1 + draws)",
        (resamples as u64).max(crate::permutation::EXACT_SIGN_FLIPS)
    )
}
