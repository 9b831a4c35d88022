//! Learning curves over repetitions: per agent, the mean of the (smoothed) training return with
//! a band (a 95 % Student-t interval or ±1 SD over repetitions) at each episode and on a common
//! wall-time grid, and the same for greedy evaluations.

use crate::agents::Agent;
use crate::data::StageRun;
use crate::stats;

/// Points on the wall-time grid of [`AgentCurves::by_wall_time`].
pub const TIME_GRID_POINTS: usize = 200;

/// What the band around a mean curve shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BandKind {
    /// The 95 % Student-t confidence interval of the mean over repetitions.
    #[default]
    Ci95,
    /// The mean ± one sample standard deviation over repetitions.
    Sd,
}

impl BandKind {
    /// The band's name on the command line and in `summary.json`: `ci95` or `sd`.
    pub fn name(self) -> &'static str {
        match self {
            BandKind::Ci95 => "ci95",
            BandKind::Sd => "sd",
        }
    }

    /// The band in words, for figures and `summary.md` (`95 % CI`, `±1 SD`).
    pub fn words(self) -> &'static str {
        match self {
            BandKind::Ci95 => "95 % CI",
            BandKind::Sd => "±1 SD",
        }
    }

    /// How the band is computed, in a sentence's worth of words.
    pub fn method(self) -> &'static str {
        match self {
            BandKind::Ci95 => "Student-t 95 % interval of the mean over repetitions at each point",
            BandKind::Sd => "mean ± one sample standard deviation over repetitions at each point",
        }
    }

    fn interval(self, values: &[f64]) -> Option<stats::Interval> {
        match self {
            BandKind::Ci95 => stats::t_interval(values),
            BandKind::Sd => stats::sd_interval(values),
        }
    }
}

/// A mean curve with a band: `mean[i]`, `lo[i]`, `hi[i]` at `x[i]`.
#[derive(Debug, Clone, Default)]
pub struct Band {
    /// The x values (increasing).
    pub x: Vec<f64>,
    /// The mean over repetitions at each x.
    pub mean: Vec<f64>,
    /// Lower bound of the band at each x (the mean when there is one repetition).
    pub lo: Vec<f64>,
    /// Upper bound of the band at each x.
    pub hi: Vec<f64>,
    /// The number of repetitions behind every point.
    pub repetitions: usize,
    /// What the band shows.
    pub kind: BandKind,
}

impl Band {
    /// An empty band of `kind` over `repetitions` repetitions.
    pub fn new(kind: BandKind, repetitions: usize) -> Band {
        Band {
            repetitions,
            kind,
            ..Band::default()
        }
    }

    /// Adds the point at `x` for the repetitions' `values` (none when `values` is empty).
    pub fn push(&mut self, x: f64, values: &[f64]) {
        if let Some(ci) = self.kind.interval(values) {
            self.x.push(x);
            self.mean.push(ci.mean);
            self.lo.push(ci.lo);
            self.hi.push(ci.hi);
        }
    }

    /// `true` when the band has no points.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
}

/// One agent's curves.
#[derive(Debug, Clone)]
pub struct AgentCurves {
    /// The agent's label.
    pub name: String,
    /// Smoothed training return vs episode, up to the shortest repetition's episode count.
    pub by_episode: Band,
    /// Smoothed training return vs wall time (seconds), sampled on a common grid from the latest
    /// first episode to the earliest last episode over repetitions.
    pub by_wall_time: Band,
    /// Greedy evaluation mean return vs training episode, up to the fewest evaluations of a
    /// repetition (no smoothing); empty when no repetition has `eval.csv` rows.
    pub eval_by_episode: Band,
}

/// Computes an agent's curves (bands of `kind`), smoothing returns with a trailing moving
/// average of `smooth` episodes.
pub fn agent_curves(agent: &Agent, smooth: usize, kind: BandKind) -> AgentCurves {
    curves_of(&agent.label, &agent.reps, smooth, kind)
}

fn curves_of(name: &str, reps: &[StageRun], smooth: usize, kind: BandKind) -> AgentCurves {
    let smoothed: Vec<Vec<f64>> = reps
        .iter()
        .map(|r| {
            let rets: Vec<f64> = r.episodes.iter().map(|e| e.ret).collect();
            stats::moving_average(&rets, smooth)
        })
        .collect();

    let mut by_episode = Band::new(kind, reps.len());
    let common = smoothed.iter().map(Vec::len).min().unwrap_or(0);
    for i in 0..common {
        let values: Vec<f64> = smoothed.iter().map(|s| s[i]).collect();
        by_episode.push(reps[0].episodes[i].episode, &values);
    }

    let mut by_wall_time = Band::new(kind, reps.len());
    let first = reps
        .iter()
        .filter_map(|r| r.episodes.first().map(|e| e.wall_time_s))
        .fold(f64::NEG_INFINITY, f64::max);
    let last = reps
        .iter()
        .filter_map(|r| r.episodes.last().map(|e| e.wall_time_s))
        .fold(f64::INFINITY, f64::min);
    if first.is_finite() && last.is_finite() {
        let grid = stats::grid(first, last.max(first), TIME_GRID_POINTS);
        let sampled: Vec<Vec<Option<f64>>> = reps
            .iter()
            .zip(&smoothed)
            .map(|(r, s)| {
                let t: Vec<f64> = r.episodes.iter().map(|e| e.wall_time_s).collect();
                stats::step_at(&t, s, &grid)
            })
            .collect();
        for (g, &t) in grid.iter().enumerate() {
            let values: Option<Vec<f64>> = sampled.iter().map(|s| s[g]).collect();
            if let Some(values) = values {
                by_wall_time.push(t, &values);
            }
        }
    }

    let with_evals: Vec<&StageRun> = reps.iter().filter(|r| !r.evals.is_empty()).collect();
    let mut eval_by_episode = Band::new(kind, with_evals.len());
    let common = with_evals.iter().map(|r| r.evals.len()).min().unwrap_or(0);
    for i in 0..common {
        let values: Vec<f64> = with_evals.iter().map(|r| r.evals[i].mean_return).collect();
        let x = stats::mean(
            &with_evals
                .iter()
                .map(|r| r.evals[i].episode)
                .collect::<Vec<_>>(),
        );
        eval_by_episode.push(x, &values);
    }

    AgentCurves {
        name: name.to_string(),
        by_episode,
        by_wall_time,
        eval_by_episode,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{Episode, Evaluation};
    use std::path::PathBuf;

    fn run(rets: &[f64], dt: f64) -> StageRun {
        StageRun {
            stage: "a".into(),
            dir: PathBuf::from("x"),
            episodes: rets
                .iter()
                .enumerate()
                .map(|(i, &r)| Episode {
                    episode: (i + 1) as f64,
                    env_steps: 10.0 * (i + 1) as f64,
                    wall_time_s: dt * (i + 1) as f64,
                    ret: r,
                    shaped_return: None,
                    frames: None,
                    env_time_s: None,
                    shaper_time_s: None,
                    agent_time_s: None,
                })
                .collect(),
            evals: vec![Evaluation {
                episode: 2.0,
                env_steps: 20.0,
                wall_time_s: 2.0 * dt,
                mean_return: rets[1],
            }],
            shaping_log: None,
            provenance: Default::default(),
            fingerprint: 0,
        }
    }

    #[test]
    fn episode_curve_is_the_mean_of_smoothed_returns_over_the_common_range() {
        let reps = [run(&[1.0, 3.0, 5.0], 1.0), run(&[3.0, 5.0, 7.0, 9.0], 1.0)];
        let c = curves_of("a", &reps, 2, BandKind::Ci95);
        // Smoothed: [1, 2, 4] and [3, 4, 6, 8]; common range 3 episodes.
        assert_eq!(c.by_episode.x, vec![1.0, 2.0, 3.0]);
        assert_eq!(c.by_episode.mean, vec![2.0, 3.0, 5.0]);
        let ci = stats::t_interval(&[4.0, 6.0]).unwrap();
        assert_eq!((c.by_episode.lo[2], c.by_episode.hi[2]), (ci.lo, ci.hi));
        assert_eq!(c.eval_by_episode.x, vec![2.0]);
        assert_eq!(c.eval_by_episode.mean, vec![4.0]);
    }

    #[test]
    fn wall_time_curve_uses_the_common_time_range() {
        // Episodes end at 1, 2, 3 s and at 0.5, 1.0, 1.5, 2.0 s: the grid runs from 1 to 2 s.
        let reps = [run(&[1.0, 3.0, 5.0], 1.0), run(&[3.0, 5.0, 7.0, 9.0], 0.5)];
        let c = curves_of("a", &reps, 1, BandKind::Ci95);
        let w = &c.by_wall_time;
        assert_eq!(w.x.len(), TIME_GRID_POINTS);
        assert_eq!((w.x[0], *w.x.last().unwrap()), (1.0, 2.0));
        // At 1 s: 1 and 5 → 3; at 2 s: 3 and 9 → 6.
        assert_eq!((w.mean[0], *w.mean.last().unwrap()), (3.0, 6.0));
    }

    #[test]
    fn sd_bands_are_one_standard_deviation_wide() {
        let reps = [run(&[1.0, 3.0], 1.0), run(&[3.0, 7.0], 1.0)];
        let c = curves_of("a", &reps, 1, BandKind::Sd);
        let b = &c.by_episode;
        let s = stats::sample_std(&[3.0, 7.0]);
        assert_eq!((b.mean[1], b.lo[1], b.hi[1]), (5.0, 5.0 - s, 5.0 + s));
        assert_eq!(b.kind, BandKind::Sd);
    }
}
