//! Learning curves over repetitions: per agent, the mean of the (smoothed) training return with
//! a 95 % Student-t band at each episode and on a common wall-time grid, and the same for
//! greedy evaluations.

use crate::data::StageRun;
use crate::stats;

/// Points on the wall-time grid of [`AgentCurves::by_wall_time`].
pub const TIME_GRID_POINTS: usize = 200;

/// A mean curve with a confidence band: `mean[i]`, `lo[i]`, `hi[i]` at `x[i]`.
#[derive(Debug, Clone, Default)]
pub struct Band {
    /// The x values (increasing).
    pub x: Vec<f64>,
    /// The mean over repetitions at each x.
    pub mean: Vec<f64>,
    /// Lower bound of the 95 % t-interval at each x (the mean when there is one repetition).
    pub lo: Vec<f64>,
    /// Upper bound of the 95 % t-interval at each x.
    pub hi: Vec<f64>,
    /// The number of repetitions behind every point.
    pub repetitions: usize,
}

impl Band {
    fn push(&mut self, x: f64, values: &[f64]) {
        if let Some(ci) = stats::t_interval(values) {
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
    /// The agent (stage) name.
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

/// Computes an agent's curves from its repetitions, smoothing returns with a trailing moving
/// average of `smooth` episodes.
pub fn agent_curves(name: &str, reps: &[StageRun], smooth: usize) -> AgentCurves {
    let smoothed: Vec<Vec<f64>> = reps
        .iter()
        .map(|r| {
            let rets: Vec<f64> = r.episodes.iter().map(|e| e.ret).collect();
            stats::moving_average(&rets, smooth)
        })
        .collect();

    let mut by_episode = Band {
        repetitions: reps.len(),
        ..Band::default()
    };
    let common = smoothed.iter().map(Vec::len).min().unwrap_or(0);
    for i in 0..common {
        let values: Vec<f64> = smoothed.iter().map(|s| s[i]).collect();
        by_episode.push(reps[0].episodes[i].episode, &values);
    }

    let mut by_wall_time = Band {
        repetitions: reps.len(),
        ..Band::default()
    };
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
    let mut eval_by_episode = Band {
        repetitions: with_evals.len(),
        ..Band::default()
    };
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
        }
    }

    #[test]
    fn episode_curve_is_the_mean_of_smoothed_returns_over_the_common_range() {
        let reps = [run(&[1.0, 3.0, 5.0], 1.0), run(&[3.0, 5.0, 7.0, 9.0], 1.0)];
        let c = agent_curves("a", &reps, 2);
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
        let c = agent_curves("a", &reps, 1);
        let w = &c.by_wall_time;
        assert_eq!(w.x.len(), TIME_GRID_POINTS);
        assert_eq!((w.x[0], *w.x.last().unwrap()), (1.0, 2.0));
        // At 1 s: 1 and 5 → 3; at 2 s: 3 and 9 → 6.
        assert_eq!((w.mean[0], *w.mean.last().unwrap()), (3.0, 6.0));
    }
}
