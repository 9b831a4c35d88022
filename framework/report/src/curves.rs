//! Learning curves over repetitions: per agent, the mean of the (smoothed) training return with
//! a band (a 95 % percentile-bootstrap or Student-t interval, or ±1 SD, over repetitions) at each
//! episode and on common wall-time and decision grids, and the same for greedy evaluations.
//! Curves run to each repetition's end: each point records how many repetitions it averages.

use crate::agents::Agent;
use crate::data::StageRun;
use crate::stats;

/// Points on the wall-time grid of [`AgentCurves::by_wall_time`].
pub const TIME_GRID_POINTS: usize = 200;

/// Bootstrap resamples per point of a `boot95` band.
pub const BAND_RESAMPLES: usize = 2_000;

/// What the band around a mean curve shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BandKind {
    /// The 95 % percentile-bootstrap interval of the mean over repetitions: the tables' method.
    #[default]
    Boot95,
    /// The 95 % Student-t confidence interval of the mean over repetitions.
    Ci95,
    /// The mean ± one sample standard deviation over repetitions.
    Sd,
}

impl BandKind {
    /// The band's name on the command line and in `summary.json`: `boot95`, `ci95` or `sd`.
    pub fn name(self) -> &'static str {
        match self {
            BandKind::Boot95 => "boot95",
            BandKind::Ci95 => "ci95",
            BandKind::Sd => "sd",
        }
    }

    /// The band in words, for figures and `summary.md` (`95 % bootstrap CI`, `95 % Student-t
    /// CI`, `±1 SD`).
    pub fn words(self) -> &'static str {
        match self {
            BandKind::Boot95 => "95 % percentile-bootstrap CI",
            BandKind::Ci95 => "95 % Student-t CI",
            BandKind::Sd => "±1 SD",
        }
    }

    /// How the band is computed, in a sentence's worth of words.
    pub fn method(self) -> &'static str {
        match self {
            BandKind::Boot95 => "percentile-bootstrap 95 % interval of the mean over repetitions at each point (2 000 resamples, seed 0), the method of the tables",
            BandKind::Ci95 => "Student-t 95 % interval of the mean over repetitions at each point",
            BandKind::Sd => "mean ± one sample standard deviation over repetitions at each point",
        }
    }

    fn interval(self, values: &[f64]) -> Option<stats::Interval> {
        match self {
            BandKind::Boot95 => stats::bootstrap_ci(values, BAND_RESAMPLES, 0),
            BandKind::Ci95 => stats::t_interval(values),
            BandKind::Sd => stats::sd_interval(values),
        }
    }
}

/// A mean curve with a band: `mean[i]`, `lo[i]`, `hi[i]` at `x[i]`, over `counts[i]`
/// repetitions.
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
    /// The repetitions behind each point (curves run to each repetition's end, so this falls
    /// where repetitions end).
    pub counts: Vec<usize>,
    /// The number of repetitions of the agent (the most behind any point).
    pub repetitions: usize,
    /// What the band shows.
    pub kind: BandKind,
    /// Where the warm-up ends on this curve's x axis (the mean over repetitions), when the
    /// agent has one.
    pub warmup_end: Option<f64>,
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
            self.counts.push(values.len());
        }
    }

    /// `true` when the band has no points.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// The points where the number of repetitions falls: `(index, repetitions from there on)`.
    pub fn drops(&self) -> Vec<(usize, usize)> {
        (1..self.counts.len())
            .filter(|&i| self.counts[i] < self.counts[i - 1])
            .map(|i| (i, self.counts[i]))
            .collect()
    }
}

/// One agent's curves.
#[derive(Debug, Clone)]
pub struct AgentCurves {
    /// The agent's label.
    pub name: String,
    /// Smoothed training return vs episode, to each repetition's last episode.
    pub by_episode: Band,
    /// Smoothed training return vs wall time (seconds), sampled on a grid from the latest
    /// first episode to the latest last episode over repetitions (each repetition counted up to
    /// its own last episode).
    pub by_wall_time: Band,
    /// Smoothed training return vs decisions (env steps at the end of each episode), on a grid
    /// like `by_wall_time`'s.
    pub by_decisions: Band,
    /// Greedy evaluation mean return vs training episode, to each repetition's last
    /// evaluation (no smoothing); empty when no repetition has `eval.csv` rows.
    pub eval_by_episode: Band,
}

/// Computes an agent's curves (bands of `kind`), smoothing returns with a trailing moving
/// average of `smooth` episodes.
pub fn agent_curves(agent: &Agent, smooth: usize, kind: BandKind) -> AgentCurves {
    curves_of(&agent.label, &agent.reps, smooth, kind)
}

/// The index of the first episode of `rep` that starts after its warm-up, when it has a
/// warm-up and such an episode.
pub fn first_after_warmup(rep: &StageRun) -> Option<usize> {
    let w = rep.provenance.warmup as f64;
    if w <= 0.0 {
        return None;
    }
    rep.episodes.iter().position(|e| e.start_steps >= w)
}

/// The mean over repetitions of `at(rep, index of its first post-warm-up episode)`, over the
/// repetitions that have one.
pub fn warmup_mark(reps: &[StageRun], at: impl Fn(&StageRun, usize) -> f64) -> Option<f64> {
    let xs: Vec<f64> = reps
        .iter()
        .filter_map(|r| first_after_warmup(r).map(|i| at(r, i)))
        .collect();
    (!xs.is_empty()).then(|| stats::mean(&xs))
}

/// The mean curve of step functions `(t, y)` (one per repetition) on a grid from the latest
/// first t to the latest last t; each repetition counts from its first to its last t.
fn on_grid(series: &[(Vec<f64>, &Vec<f64>)], kind: BandKind, repetitions: usize) -> Band {
    let mut band = Band::new(kind, repetitions);
    let first = series
        .iter()
        .filter_map(|(t, _)| t.first().copied())
        .fold(f64::NEG_INFINITY, f64::max);
    let last = series
        .iter()
        .filter_map(|(t, _)| t.last().copied())
        .fold(f64::NEG_INFINITY, f64::max);
    if !(first.is_finite() && last.is_finite()) {
        return band;
    }
    let grid = stats::grid(first, last.max(first), TIME_GRID_POINTS);
    let sampled: Vec<Vec<Option<f64>>> = series
        .iter()
        .map(|(t, y)| {
            let end = t.last().copied().unwrap_or(f64::NEG_INFINITY);
            stats::step_at(t, y, &grid)
                .into_iter()
                .zip(&grid)
                .map(|(v, &g)| v.filter(|_| g <= end))
                .collect()
        })
        .collect();
    for (g, &t) in grid.iter().enumerate() {
        let values: Vec<f64> = sampled.iter().filter_map(|s| s[g]).collect();
        band.push(t, &values);
    }
    band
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
    let longest = smoothed.iter().map(Vec::len).max().unwrap_or(0);
    for i in 0..longest {
        let values: Vec<f64> = smoothed.iter().filter_map(|s| s.get(i).copied()).collect();
        let x = reps
            .iter()
            .find_map(|r| r.episodes.get(i).map(|e| e.episode))
            .unwrap_or((i + 1) as f64);
        by_episode.push(x, &values);
    }
    by_episode.warmup_end = warmup_mark(reps, |r, i| r.episodes[i].episode);

    let column = |f: fn(&crate::data::Episode) -> f64| -> Vec<(Vec<f64>, &Vec<f64>)> {
        reps.iter()
            .zip(&smoothed)
            .map(|(r, s)| (r.episodes.iter().map(f).collect(), s))
            .collect()
    };
    let mut by_wall_time = on_grid(&column(|e| e.wall_time_s), kind, reps.len());
    by_wall_time.warmup_end = warmup_mark(reps, |r, i| {
        if i == 0 {
            0.0
        } else {
            r.episodes[i - 1].wall_time_s
        }
    });
    let mut by_decisions = on_grid(&column(|e| e.env_steps), kind, reps.len());
    by_decisions.warmup_end = reps
        .iter()
        .map(|r| r.provenance.warmup)
        .filter(|&w| w > 0)
        .map(|w| w as f64)
        .reduce(f64::max);

    let with_evals: Vec<&StageRun> = reps.iter().filter(|r| !r.evals.is_empty()).collect();
    let mut eval_by_episode = Band::new(kind, with_evals.len());
    let most = with_evals.iter().map(|r| r.evals.len()).max().unwrap_or(0);
    for i in 0..most {
        let present: Vec<&&StageRun> = with_evals.iter().filter(|r| r.evals.len() > i).collect();
        let values: Vec<f64> = present.iter().map(|r| r.evals[i].mean_return).collect();
        let x = stats::mean(
            &present
                .iter()
                .map(|r| r.evals[i].episode)
                .collect::<Vec<_>>(),
        );
        eval_by_episode.push(x, &values);
    }
    eval_by_episode.warmup_end = by_episode.warmup_end;

    AgentCurves {
        name: name.to_string(),
        by_episode,
        by_wall_time,
        by_decisions,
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
                    start_steps: 10.0 * i as f64,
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
    fn episode_curve_runs_to_each_repetitions_end() {
        let reps = [run(&[1.0, 3.0, 5.0], 1.0), run(&[3.0, 5.0, 7.0, 9.0], 1.0)];
        let c = curves_of("a", &reps, 2, BandKind::Ci95);
        // Smoothed: [1, 2, 4] and [3, 4, 6, 8]; the fourth point has the longer one alone.
        assert_eq!(c.by_episode.x, vec![1.0, 2.0, 3.0, 4.0]);
        assert_eq!(c.by_episode.mean, vec![2.0, 3.0, 5.0, 8.0]);
        assert_eq!(c.by_episode.counts, vec![2, 2, 2, 1]);
        assert_eq!(c.by_episode.drops(), vec![(3, 1)]);
        let ci = stats::t_interval(&[4.0, 6.0]).unwrap();
        assert_eq!((c.by_episode.lo[2], c.by_episode.hi[2]), (ci.lo, ci.hi));
        assert_eq!(c.eval_by_episode.x, vec![2.0]);
        assert_eq!(c.eval_by_episode.mean, vec![4.0]);
    }

    #[test]
    fn wall_time_curve_runs_to_the_last_repetitions_end() {
        // Episodes end at 1, 2, 3 s and at 0.5, 1.0, 1.5, 2.0 s: the grid runs from 1 to 3 s,
        // the second repetition counted up to 2 s.
        let reps = [run(&[1.0, 3.0, 5.0], 1.0), run(&[3.0, 5.0, 7.0, 9.0], 0.5)];
        let c = curves_of("a", &reps, 1, BandKind::Ci95);
        let w = &c.by_wall_time;
        assert_eq!(w.x.len(), TIME_GRID_POINTS);
        assert_eq!((w.x[0], *w.x.last().unwrap()), (1.0, 3.0));
        // At 1 s: 1 and 5 → 3; at 3 s: 5 alone.
        assert_eq!((w.mean[0], *w.mean.last().unwrap()), (3.0, 5.0));
        assert_eq!((w.counts[0], *w.counts.last().unwrap()), (2, 1));
        let drop = w.drops();
        assert_eq!(drop.len(), 1);
        assert!(
            w.x[drop[0].0] > 2.0 && w.x[drop[0].0 - 1] <= 2.0,
            "{drop:?}"
        );
        // Decisions: episodes end at 10, 20, 30 and 10, 20, 30, 40 decisions.
        let d = &c.by_decisions;
        assert_eq!((d.x[0], *d.x.last().unwrap()), (10.0, 40.0));
        assert_eq!(*d.mean.last().unwrap(), 9.0);
    }

    #[test]
    fn the_warmup_end_is_marked() {
        let mut reps = [run(&[1.0, 3.0, 5.0], 1.0), run(&[3.0, 5.0, 7.0, 9.0], 1.0)];
        // Episodes start at 0, 10, 20, 30 decisions; warm-up 15: episode 3 is the first after.
        for r in &mut reps {
            r.provenance.warmup = 15;
        }
        let c = curves_of("a", &reps, 1, BandKind::Ci95);
        assert_eq!(c.by_episode.warmup_end, Some(3.0));
        assert_eq!(c.by_decisions.warmup_end, Some(15.0));
        assert_eq!(c.by_wall_time.warmup_end, Some(2.0));
        let none = curves_of("a", &[run(&[1.0, 2.0], 1.0)], 1, BandKind::Ci95);
        assert_eq!(none.by_episode.warmup_end, None);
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
