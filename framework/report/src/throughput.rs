//! Training throughput of an agent (the LPSA paper's Table 2): env frames and agent decisions
//! per second of its Train stages, and the wall time split into env, shaper, agent and other.
//!
//! Decisions are `env_steps` of `episodes.csv`. Frames are its `frames` column (decisions ×
//! action repeat, as the env stepped them) where every row has one, else decisions × the
//! `ActionRepeat(n)` factor of the stage's view in `run.ron` (1 without one).

use crate::data::{Episode, StageRun};
use serde::Serialize;

/// Time spent in one component during training, over all repetitions.
#[derive(Debug, Clone, Serialize)]
pub struct ComponentTime {
    /// `env`, `shaper`, `agent`, or `other` (wall time not in the three: evaluation, logging,
    /// checkpoints, resets).
    pub component: String,
    /// Seconds, summed over repetitions.
    pub time_s: f64,
    /// Fraction of the total wall time.
    pub share: f64,
    /// Env steps (decisions) per second of this component's time alone (total env steps /
    /// time), `None` when no time was recorded.
    pub steps_per_s: Option<f64>,
    /// Env frames per second of this component's time alone, `None` when no time was recorded.
    pub frames_per_s: Option<f64>,
}

/// Training throughput of one agent.
#[derive(Debug, Clone, Serialize)]
pub struct Throughput {
    /// Env steps (agent decisions), summed over repetitions.
    pub env_steps: f64,
    /// Wall time, seconds, summed over repetitions (each repetition's own clock).
    pub wall_time_s: f64,
    /// `env_steps / wall_time_s`: the decisions per second of one repetition.
    pub steps_per_s: f64,
    /// The same as `steps_per_s`, named for the table: agent decisions per second.
    pub decisions_per_s: f64,
    /// Env frames, summed over repetitions.
    pub frames: f64,
    /// `frames / wall_time_s`: the env frames per second of one repetition.
    pub frames_per_s: f64,
    /// Where the frames come from: `frames column`, `decisions × n (ActionRepeat in run.ron)`,
    /// `decisions × 1 (no ActionRepeat in run.ron)`, or both joined by `; ` when repetitions
    /// differ.
    pub frames_source: String,
    /// The split by component, where `episodes.csv` records it (`env_time_s`, `shaper_time_s`,
    /// `agent_time_s`), then `other`.
    pub components: Vec<ComponentTime>,
}

/// A repetition's frames and where they come from.
fn frames(rep: &StageRun) -> (f64, String) {
    let column: Option<Vec<f64>> = rep.episodes.iter().map(|e| e.frames).collect();
    match column {
        Some(f) if !f.is_empty() => (f.iter().sum(), "frames column".into()),
        _ => {
            let n = rep.provenance.action_repeat;
            let decisions = rep.episodes.last().map_or(0.0, |e| e.env_steps);
            let source = if n == 1 {
                "decisions × 1 (no ActionRepeat in run.ron)".to_string()
            } else {
                format!("decisions × {n} (ActionRepeat in run.ron)")
            };
            (decisions * n as f64, source)
        }
    }
}

/// The throughput of an agent's repetitions.
pub fn throughput(reps: &[StageRun]) -> Throughput {
    let env_steps: f64 = reps
        .iter()
        .filter_map(|r| r.episodes.last())
        .map(|e| e.env_steps)
        .sum();
    let wall: f64 = reps
        .iter()
        .filter_map(|r| r.episodes.last())
        .map(|e| e.wall_time_s)
        .sum();
    let mut frames_total = 0.0;
    let mut sources: Vec<String> = Vec::new();
    for r in reps {
        let (f, source) = frames(r);
        frames_total += f;
        if !sources.contains(&source) {
            sources.push(source);
        }
    }
    let per_s = |amount: f64, time_s: f64| (time_s > 0.0).then(|| amount / time_s);
    let mut components = Vec::new();
    let mut accounted = 0.0;
    type Get = fn(&Episode) -> Option<f64>;
    for (component, get) in [
        ("env", (|e: &Episode| e.env_time_s) as Get),
        ("shaper", |e| e.shaper_time_s),
        ("agent", |e| e.agent_time_s),
    ] {
        let times: Vec<f64> = reps
            .iter()
            .flat_map(|r| r.episodes.iter().filter_map(get))
            .collect();
        if times.is_empty() {
            continue;
        }
        let time_s: f64 = times.iter().sum();
        accounted += time_s;
        components.push(ComponentTime {
            component: component.into(),
            time_s,
            share: time_s / wall,
            steps_per_s: per_s(env_steps, time_s),
            frames_per_s: per_s(frames_total, time_s),
        });
    }
    if !components.is_empty() {
        let time_s = (wall - accounted).max(0.0);
        components.push(ComponentTime {
            component: "other".into(),
            time_s,
            share: time_s / wall,
            steps_per_s: per_s(env_steps, time_s),
            frames_per_s: per_s(frames_total, time_s),
        });
    }
    Throughput {
        env_steps,
        wall_time_s: wall,
        steps_per_s: env_steps / wall,
        decisions_per_s: env_steps / wall,
        frames: frames_total,
        frames_per_s: frames_total / wall,
        frames_source: sources.join("; "),
        components,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::Provenance;

    fn rep(frames: Option<f64>, action_repeat: u64) -> StageRun {
        StageRun {
            stage: "a".into(),
            dir: "d".into(),
            episodes: (1..=4)
                .map(|i| Episode {
                    episode: i as f64,
                    env_steps: 10.0 * i as f64,
                    start_steps: 10.0 * (i - 1) as f64,
                    wall_time_s: 0.5 * i as f64,
                    ret: 0.0,
                    shaped_return: None,
                    frames,
                    env_time_s: Some(0.25),
                    shaper_time_s: None,
                    agent_time_s: Some(0.1),
                })
                .collect(),
            evals: vec![],
            shaping_log: None,
            provenance: Provenance {
                action_repeat,
                ..Provenance::default()
            },
            fingerprint: 0,
        }
    }

    #[test]
    fn frames_from_the_column_or_the_action_repeat() {
        // 40 decisions in 2 s; the frames column says 25 per episode (100 in all).
        let t = throughput(&[rep(Some(25.0), 3)]);
        assert_eq!((t.env_steps, t.frames, t.wall_time_s), (40.0, 100.0, 2.0));
        assert_eq!((t.decisions_per_s, t.frames_per_s), (20.0, 50.0));
        assert_eq!(t.frames_source, "frames column");
        // Without the column: decisions × ActionRepeat.
        let t = throughput(&[rep(None, 3)]);
        assert_eq!((t.frames, t.frames_per_s), (120.0, 60.0));
        assert_eq!(t.frames_source, "decisions × 3 (ActionRepeat in run.ron)");
        assert_eq!(t.components[0].component, "env");
        assert_eq!(t.components[0].frames_per_s, Some(120.0));
        assert_eq!(t.components[0].steps_per_s, Some(40.0));
        let t = throughput(&[rep(None, 1), rep(Some(10.0), 1)]);
        assert_eq!(
            t.frames_source,
            "decisions × 1 (no ActionRepeat in run.ron); frames column"
        );
        assert_eq!(t.frames, 80.0);
    }
}
