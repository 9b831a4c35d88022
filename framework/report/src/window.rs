//! The window of episodes whose mean return is an agent's window (early) return, and the
//! warm-up it is measured from.
//!
//! By default the window is **in decisions after the warm-up**: each repetition's episodes that
//! start in decisions `[warm-up, warm-up + W)`, where the warm-up is the stage's
//! (`warmup_steps` of its agent in `run.ron`, see [`crate::config::warmup`]) and `W` is
//! `--window-decisions` ([`DEFAULT_WINDOW_DECISIONS`] by default). `--early-decisions A..B`
//! gives the decisions `[A, B)` outright and `--early K` the first K episodes. An episode
//! *starts in* decision `s` when `s` decisions were done before its first one (`start_steps`
//! of [`crate::data::Episode`]). A window with episodes that start inside the warm-up is
//! flagged in every table that uses it.

use crate::data::StageRun;
use serde::Serialize;

/// Decisions after the warm-up that the default window spans.
pub const DEFAULT_WINDOW_DECISIONS: u64 = 4_000;

/// Which episodes the window return averages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WindowSpec {
    /// The episodes that start in decisions `[warm-up, warm-up + decisions)` of their stage.
    AfterWarmup {
        /// The window's length in decisions.
        decisions: u64,
    },
    /// The episodes that start in decisions `[from, to)`.
    Decisions {
        /// The first decision of the window.
        from: u64,
        /// The decision after the window's last.
        to: u64,
    },
    /// The first `first` episodes of each repetition (all of them when it has fewer).
    Episodes {
        /// Episodes in the window.
        first: usize,
    },
}

impl Default for WindowSpec {
    fn default() -> Self {
        WindowSpec::AfterWarmup {
            decisions: DEFAULT_WINDOW_DECISIONS,
        }
    }
}

/// A count with spaces between groups of three digits (`12 000`).
pub fn grouped(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(' ');
        }
        out.push(c);
    }
    out
}

impl WindowSpec {
    /// The decisions `[from, to)` of the window for a stage with `warmup` decisions of
    /// warm-up; `None` for an episode window.
    pub fn decisions(self, warmup: u64) -> Option<(u64, u64)> {
        match self {
            WindowSpec::AfterWarmup { decisions } => Some((warmup, warmup + decisions)),
            WindowSpec::Decisions { from, to } => Some((from, to)),
            WindowSpec::Episodes { .. } => None,
        }
    }

    /// The window in words for a stage with `warmup` decisions of warm-up, e.g. `episodes
    /// starting in decisions 1 000–5 000` or `first 7 episodes`.
    pub fn words(self, warmup: u64) -> String {
        match self.decisions(warmup) {
            Some((from, to)) => format!(
                "episodes starting in decisions {}–{}",
                grouped(from),
                grouped(to)
            ),
            None => match self {
                WindowSpec::Episodes { first } => format!("first {first} episodes"),
                _ => unreachable!("decision windows are handled above"),
            },
        }
    }

    /// The window in words for the whole report: [`WindowSpec::words`] when every agent has
    /// the warm-up `warmups[0]`, else a description that holds for each.
    pub fn report_words(self, warmups: &[u64]) -> String {
        let same = warmups.windows(2).all(|w| w[0] == w[1]);
        match (self, same, warmups.first()) {
            (_, true, Some(&w)) => self.words(w),
            (WindowSpec::AfterWarmup { decisions }, _, _) => format!(
                "episodes starting in the {} decisions after each agent's warm-up",
                grouped(decisions)
            ),
            _ => self.words(0),
        }
    }

    /// The name of the window's kind in `summary.json`: `after_warmup`, `decisions` or
    /// `episodes`.
    pub fn kind(self) -> &'static str {
        match self {
            WindowSpec::AfterWarmup { .. } => "after_warmup",
            WindowSpec::Decisions { .. } => "decisions",
            WindowSpec::Episodes { .. } => "episodes",
        }
    }
}

/// The indices of `rep`'s episodes in the window (in order).
pub fn select(rep: &StageRun, spec: WindowSpec) -> Vec<usize> {
    let warmup = rep.provenance.warmup;
    match spec.decisions(warmup) {
        Some((from, to)) => rep
            .episodes
            .iter()
            .enumerate()
            .filter(|(_, e)| e.start_steps >= from as f64 && e.start_steps < to as f64)
            .map(|(i, _)| i)
            .collect(),
        None => {
            let WindowSpec::Episodes { first } = spec else {
                unreachable!("decision windows are handled above")
            };
            (0..first.max(1).min(rep.episodes.len())).collect()
        }
    }
}

/// Indices of `rep`'s episodes that start inside its warm-up (before decision `warmup`).
pub fn warmup_episodes(rep: &StageRun) -> Vec<usize> {
    let w = rep.provenance.warmup as f64;
    (0..rep.episodes.len())
        .filter(|&i| rep.episodes[i].start_steps < w)
        .collect()
}

/// One agent's window: what it is and how many episodes fall in it.
#[derive(Debug, Clone, Serialize)]
pub struct AgentWindow {
    /// The window in words for this agent.
    pub words: String,
    /// The window's first decision (decision windows only).
    pub from_decision: Option<u64>,
    /// The decision after the window (decision windows only).
    pub to_decision: Option<u64>,
    /// The agent's warm-up in decisions (the first repetition's; see `warmup_source`).
    pub warmup_decisions: u64,
    /// Where the warm-up came from (`warmup_steps in run.ron`, `Dqn default …`, `agent
    /// without a warm-up`).
    pub warmup_source: String,
    /// Episodes in the window, per repetition.
    pub episodes_per_repetition: Vec<u64>,
    /// Episodes of the window that start inside the warm-up, over all repetitions.
    pub episodes_in_warmup: u64,
    /// `true` when every episode of the window starts inside the warm-up (the window lies
    /// inside it: uniform random actions, equal for every agent by construction).
    pub inside_warmup: bool,
}

impl AgentWindow {
    /// The flag printed beside the window in tables, when some of its episodes start inside
    /// the warm-up.
    pub fn flag(&self) -> Option<String> {
        let total: u64 = self.episodes_per_repetition.iter().sum();
        if self.inside_warmup {
            Some(format!(
                "⚠ inside the warm-up (all {total} episodes start before decision {})",
                grouped(self.warmup_decisions)
            ))
        } else if self.episodes_in_warmup > 0 {
            Some(format!(
                "⚠ {} of {total} episodes start inside the warm-up (before decision {})",
                self.episodes_in_warmup,
                grouped(self.warmup_decisions)
            ))
        } else {
            None
        }
    }
}

/// The window of an agent with repetitions `reps`.
pub fn agent_window(reps: &[StageRun], spec: WindowSpec) -> AgentWindow {
    let first = reps.first().map(|r| &r.provenance);
    let warmup = first.map_or(0, |p| p.warmup);
    let decisions = spec.decisions(warmup);
    let (mut per_rep, mut in_warmup) = (Vec::new(), 0u64);
    for rep in reps {
        let sel = select(rep, spec);
        let w = rep.provenance.warmup as f64;
        in_warmup += sel
            .iter()
            .filter(|&&i| rep.episodes[i].start_steps < w)
            .count() as u64;
        per_rep.push(sel.len() as u64);
    }
    let total: u64 = per_rep.iter().sum();
    AgentWindow {
        words: spec.words(warmup),
        from_decision: decisions.map(|d| d.0),
        to_decision: decisions.map(|d| d.1),
        warmup_decisions: warmup,
        warmup_source: first
            .map_or(crate::config::WarmupSource::None, |p| p.warmup_source)
            .words()
            .into(),
        episodes_per_repetition: per_rep,
        episodes_in_warmup: in_warmup,
        inside_warmup: total > 0 && in_warmup == total,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::run;

    #[test]
    fn windows_by_hand() {
        // Episodes start at 0, 100, …, 900; warm-up 250: episodes 0–2 start inside it.
        let r = run(&[0.0; 10], 250);
        let after = WindowSpec::AfterWarmup { decisions: 400 };
        // [250, 650): starts 300, 400, 500, 600.
        assert_eq!(select(&r, after), vec![3, 4, 5, 6]);
        assert_eq!(after.words(250), "episodes starting in decisions 250–650");
        let abs = WindowSpec::Decisions { from: 0, to: 300 };
        assert_eq!(select(&r, abs), vec![0, 1, 2]);
        assert_eq!(select(&r, WindowSpec::Episodes { first: 2 }), vec![0, 1]);
        assert_eq!(select(&r, WindowSpec::Episodes { first: 99 }).len(), 10);
        assert_eq!(warmup_episodes(&r), vec![0, 1, 2]);
        let w = agent_window(&[r.clone(), r.clone()], abs);
        assert!(w.inside_warmup && w.episodes_in_warmup == 6, "{w:?}");
        assert!(w.flag().unwrap().contains("inside the warm-up"), "{w:?}");
        let w = agent_window(
            std::slice::from_ref(&r),
            WindowSpec::Decisions { from: 200, to: 400 },
        );
        assert_eq!((w.episodes_in_warmup, w.inside_warmup), (1, false));
        assert_eq!(
            w.flag().unwrap(),
            "⚠ 1 of 2 episodes start inside the warm-up (before decision 250)"
        );
        assert!(agent_window(&[r], after).flag().is_none());
        assert_eq!(grouped(1_000), "1 000");
        assert_eq!(grouped(12_345_678), "12 345 678");
        assert_eq!(grouped(999), "999");
        assert_eq!(
            WindowSpec::default().report_words(&[1000, 1000]),
            "episodes starting in decisions 1 000–5 000"
        );
        assert_eq!(
            WindowSpec::default().report_words(&[1000, 500]),
            "episodes starting in the 4 000 decisions after each agent's warm-up"
        );
    }
}
