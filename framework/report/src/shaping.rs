//! Diagnostics of a shaped Train stage (one with a `shaping.csv` or a non-empty
//! `shaped_return` column): how large the shaping is next to the return, episode by episode.
//!
//! An episode's shaping Σ F is `shaped_return − return` from `episodes.csv` (or, where that cell
//! is empty, the `shaping` column of `shaping.csv` for the same episode number), and its ratio
//! is Σ F / |return|. Episodes with a zero return have no ratio.

use crate::agents::Agent;
use crate::curves::{Band, BandKind};
use crate::data::StageRun;
use crate::estimate::{final_window, Estimate};
use crate::stats;
use serde::Serialize;
use std::collections::HashMap;

/// The shaping of one shaped agent.
#[derive(Debug, Clone, Serialize)]
pub struct Shaping {
    /// The figure of Σ F / |return| per episode (file name in the output directory).
    pub figure: String,
    /// Each repetition's mean Σ F / |return| over its episodes, with the bootstrap interval
    /// (here and below, a repetition without a single ratio is left out).
    pub ratio: Estimate,
    /// The same over each repetition's last 10 % of episodes (at least one).
    pub final_ratio: Estimate,
    /// Each repetition's mean Σ F per episode.
    pub mean_shaping: Estimate,
    /// Episodes without a ratio (zero return, or no shaping recorded), over all repetitions.
    pub episodes_without_ratio: u64,
}

/// `true` when the stage ran with a shaper.
pub fn is_shaped(rep: &StageRun) -> bool {
    rep.shaping_log.is_some() || rep.episodes.iter().any(|e| e.shaped_return.is_some())
}

/// Σ F of each episode, when recorded.
pub fn shaping_per_episode(rep: &StageRun) -> Vec<Option<f64>> {
    let log: HashMap<u64, f64> = rep
        .shaping_log
        .iter()
        .flatten()
        .map(|&(e, f)| (e as u64, f))
        .collect();
    rep.episodes
        .iter()
        .map(|e| {
            e.shaped_return
                .map(|s| s - e.ret)
                .or_else(|| log.get(&(e.episode as u64)).copied())
        })
        .collect()
}

/// Σ F / |return| of each episode, when there is one.
pub fn ratio_per_episode(rep: &StageRun) -> Vec<Option<f64>> {
    shaping_per_episode(rep)
        .into_iter()
        .zip(&rep.episodes)
        .map(|(f, e)| f.map(|f| f / e.ret.abs()).filter(|r| r.is_finite()))
        .collect()
}

/// The file name of an agent's shaping figure: `shaping_ratio_<label>.png`, with every
/// character other than letters, digits, `-`, `_` and `.` replaced by `_`.
pub fn figure_name(label: &str) -> String {
    let safe: String = label
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("shaping_ratio_{safe}.png")
}

/// The mean Σ F / |return| over repetitions at each episode (to the longest repetition's end,
/// points where no repetition has a ratio left out), with a band of `kind`.
pub fn ratio_curve(agent: &Agent, kind: BandKind) -> Band {
    let ratios: Vec<Vec<Option<f64>>> = agent.reps.iter().map(ratio_per_episode).collect();
    let mut band = Band::new(kind, agent.reps.len());
    let longest = ratios.iter().map(Vec::len).max().unwrap_or(0);
    for i in 0..longest {
        let values: Vec<f64> = ratios
            .iter()
            .filter_map(|r| r.get(i).copied().flatten())
            .collect();
        let x = agent
            .reps
            .iter()
            .find_map(|r| r.episodes.get(i).map(|e| e.episode))
            .unwrap_or((i + 1) as f64);
        band.push(x, &values);
    }
    band.warmup_end = crate::curves::warmup_mark(&agent.reps, |r, i| r.episodes[i].episode);
    band
}

/// The shaping summary of `agent`, `None` when none of its repetitions is shaped; intervals use
/// `resamples` bootstrap resamples seeded from `seed` and the label.
pub fn summarise(agent: &Agent, resamples: usize, seed: u64) -> Option<Shaping> {
    if !agent.reps.iter().any(is_shaped) {
        return None;
    }
    let mut without = 0u64;
    let (mut ratio, mut final_ratio, mut mean_shaping) = (Vec::new(), Vec::new(), Vec::new());
    for rep in &agent.reps {
        let r = ratio_per_episode(rep);
        without += r.iter().filter(|x| x.is_none()).count() as u64;
        let k = final_window(r.len());
        let finite =
            |xs: &[Option<f64>]| stats::mean(&xs.iter().flatten().copied().collect::<Vec<_>>());
        ratio.push(finite(&r));
        final_ratio.push(finite(&r[r.len() - k..]));
        mean_shaping.push(finite(&shaping_per_episode(rep)));
    }
    let estimate = |what: &str, values: Vec<f64>| {
        let values: Vec<f64> = values.into_iter().filter(|v| v.is_finite()).collect();
        Estimate::new(
            values,
            resamples,
            stats::derive_seed(seed, &format!("{}/{what}", agent.label)),
        )
    };
    Some(Shaping {
        figure: figure_name(&agent.label),
        ratio: estimate("shaping_ratio", ratio),
        final_ratio: estimate("final_shaping_ratio", final_ratio),
        mean_shaping: estimate("mean_shaping", mean_shaping),
        episodes_without_ratio: without,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::Episode;

    fn rep(rows: &[(f64, Option<f64>)], log: Option<Vec<(f64, f64)>>) -> StageRun {
        StageRun {
            stage: "g".into(),
            dir: "d".into(),
            episodes: rows
                .iter()
                .enumerate()
                .map(|(i, &(ret, shaped_return))| Episode {
                    episode: (i + 1) as f64,
                    env_steps: (i + 1) as f64,
                    start_steps: i as f64,
                    wall_time_s: (i + 1) as f64,
                    ret,
                    shaped_return,
                    frames: None,
                    env_time_s: None,
                    shaper_time_s: None,
                    agent_time_s: None,
                })
                .collect(),
            evals: vec![],
            shaping_log: log,
            provenance: Default::default(),
            fingerprint: 0,
        }
    }

    #[test]
    fn ratios_by_hand() {
        let a = rep(
            &[(-10.0, Some(-9.0)), (0.0, Some(1.0)), (4.0, Some(2.0))],
            None,
        );
        assert!(is_shaped(&a));
        assert_eq!(
            ratio_per_episode(&a),
            vec![Some(0.1), None, Some(-0.5)],
            "Σ F / |return|; none for a zero return"
        );
        // From shaping.csv where the column is empty.
        let b = rep(&[(-10.0, None), (5.0, None)], Some(vec![(2.0, 1.0)]));
        assert_eq!(ratio_per_episode(&b), vec![None, Some(0.2)]);
        assert!(!is_shaped(&rep(&[(1.0, None)], None)));
        let agent = Agent {
            label: "lpsa/ground".into(),
            scenario: "lpsa".into(),
            stage: "ground".into(),
            reps: vec![
                a.clone(),
                rep(
                    &[(-10.0, Some(-7.0)), (2.0, Some(3.0)), (4.0, Some(4.0))],
                    None,
                ),
            ],
        };
        let band = ratio_curve(&agent, BandKind::Ci95);
        assert_eq!(band.x, vec![1.0, 2.0, 3.0]);
        assert_eq!(band.mean, vec![0.2, 0.5, -0.25]);
        let s = summarise(&agent, 100, 0).unwrap();
        assert_eq!(s.figure, "shaping_ratio_lpsa_ground.png");
        assert_eq!(s.episodes_without_ratio, 1);
        assert_eq!(
            s.ratio.per_repetition,
            vec![(0.1 - 0.5) / 2.0, (0.3 + 0.5 + 0.0) / 3.0]
        );
        assert_eq!(s.final_ratio.per_repetition, vec![-0.5, 0.0]);
        assert_eq!(
            s.mean_shaping.per_repetition,
            vec![(1.0 + 1.0 - 2.0) / 3.0, 4.0 / 3.0]
        );
    }
}
