//! The learning check: did an agent's return rise after its warm-up?
//!
//! Per repetition: the mean return of the episodes that start after the warm-up (in decision
//! `warmup_steps` or later) minus the mean return of those that start inside it; then the mean of
//! these differences over repetitions with its 95 % Student-t interval. The agent **learned**
//! when that interval lies above 0. With no warm-up (an agent without one), no episode on one
//! side of it, or fewer than two repetitions, the check cannot say (`unknown`).

use crate::agents::Agent;
use crate::stats;
use crate::verdict::t_interval_at;
use crate::window::warmup_episodes;
use serde::Serialize;

/// The confidence level of the learning check's interval.
pub const LEVEL: f64 = 0.95;

/// What the learning check says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Learned {
    /// The interval lies above 0.
    Yes,
    /// The interval reaches 0 or lies below it.
    No,
    /// The check cannot be made (see [`Learning::reason`]).
    Unknown,
}

/// One agent's learning check.
#[derive(Debug, Clone, Serialize)]
pub struct Learning {
    /// Per repetition (in the order of the agent's sources): post-warm-up mean return minus
    /// warm-up mean return; `null` where a side has no episode.
    pub per_repetition: Vec<Option<f64>>,
    /// Mean over the repetitions that have a value.
    pub mean: f64,
    /// Lower bound of the 95 % Student-t interval of the mean.
    pub lo: f64,
    /// Upper bound of the interval.
    pub hi: f64,
    /// The verdict: `yes`, `no` or `unknown`.
    pub learned: Learned,
    /// Why, in words.
    pub reason: String,
}

/// The learning check of `agent`.
pub fn check(agent: &Agent) -> Learning {
    let per_repetition: Vec<Option<f64>> = agent
        .reps
        .iter()
        .map(|rep| {
            let during: Vec<usize> = warmup_episodes(rep);
            if during.is_empty() || during.len() == rep.episodes.len() {
                return None;
            }
            let ret = |i: &usize| rep.episodes[*i].ret;
            let warm: Vec<f64> = during.iter().map(ret).collect();
            let post: Vec<f64> = (0..rep.episodes.len())
                .filter(|i| !during.contains(i))
                .map(|i| rep.episodes[i].ret)
                .collect();
            Some(stats::mean(&post) - stats::mean(&warm))
        })
        .collect();
    let values: Vec<f64> = per_repetition.iter().flatten().copied().collect();
    let ci = t_interval_at(&values, LEVEL);
    let (mean, lo, hi) = ci.map_or((f64::NAN, f64::NAN, f64::NAN), |c| (c.mean, c.lo, c.hi));
    let warmup = agent.reps.first().map_or(0, |r| r.provenance.warmup);
    let (learned, reason) = if warmup == 0 {
        (
            Learned::Unknown,
            "no warm-up (the agent has none), so nothing to compare with".to_string(),
        )
    } else if values.is_empty() {
        (
            Learned::Unknown,
            "no repetition has episodes both inside and after the warm-up".to_string(),
        )
    } else if values.len() < 2 {
        (
            Learned::Unknown,
            "one repetition with episodes on both sides of the warm-up: no interval".to_string(),
        )
    } else if lo > 0.0 {
        (
            Learned::Yes,
            format!(
                "post-warm-up minus warm-up mean return {mean:.2} [{lo:.2}, {hi:.2}] lies above 0"
            ),
        )
    } else {
        (
            Learned::No,
            format!(
                "post-warm-up minus warm-up mean return {mean:.2} [{lo:.2}, {hi:.2}] does not lie above 0"
            ),
        )
    };
    Learning {
        per_repetition,
        mean,
        lo,
        hi,
        learned,
        reason,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::StageRun;
    use crate::testing::run;

    fn agent(reps: Vec<StageRun>) -> Agent {
        crate::testing::agent("x/g", reps)
    }

    #[test]
    fn learning_by_hand() {
        // Warm-up 200: episodes starting at 0 and 100 are inside it.
        // Rep 1: warm-up mean 0, after (10 + 20)/2 = 15 → 15. Rep 2: 2 → (12 + 14)/2 = 13 → 11.
        let a = agent(vec![
            run(&[0.0, 0.0, 10.0, 20.0], 200),
            run(&[2.0, 2.0, 12.0, 14.0], 200),
        ]);
        let l = check(&a);
        assert_eq!(l.per_repetition, vec![Some(15.0), Some(11.0)]);
        assert_eq!(l.mean, 13.0);
        // s = √8, se = 2, t(0.975, 1) = 12.706205 → 13 ± 25.41: reaches 0.
        assert!((l.lo - (13.0 - 12.706_204_736 * 2.0)).abs() < 1e-6, "{l:?}");
        assert_eq!(l.learned, Learned::No);
        let b = agent(vec![
            run(&[0.0, 0.0, 10.0, 20.0], 200),
            run(&[0.0, 0.0, 10.0, 20.0], 200),
            run(&[1.0, 1.0, 12.0, 20.0], 200),
        ]);
        assert_eq!(check(&b).learned, Learned::Yes);
        assert_eq!(
            check(&agent(vec![run(&[0.0, 1.0], 0)])).learned,
            Learned::Unknown
        );
        let short = check(&agent(vec![run(&[0.0, 1.0], 500), run(&[0.0, 1.0], 500)]));
        assert_eq!(
            (short.learned, short.per_repetition.clone()),
            (Learned::Unknown, vec![None, None])
        );
    }
}
