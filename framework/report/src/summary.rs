//! The numbers of a report, per agent: repetitions, episodes, final and area-under-curve returns
//! with 95 % bootstrap intervals over repetitions, and training throughput split by component;
//! rendered as `summary.json` and `summary.md`.

use crate::data::StageRun;
use crate::stats::{self, Interval};
use serde::Serialize;

/// The fraction of a repetition's last episodes whose mean return is its final return.
pub const FINAL_FRACTION: f64 = 0.1;

/// An estimate over repetitions: the mean and its 95 % percentile-bootstrap interval, and the
/// per-repetition values it is computed from.
#[derive(Debug, Clone, Serialize)]
pub struct Estimate {
    /// Mean over repetitions.
    pub mean: f64,
    /// Lower bound of the 95 % bootstrap interval.
    pub lo: f64,
    /// Upper bound of the 95 % bootstrap interval.
    pub hi: f64,
    /// One value per repetition, in the order of [`AgentSummary::sources`].
    pub per_repetition: Vec<f64>,
}

impl Estimate {
    fn new(values: Vec<f64>, resamples: usize, seed: u64) -> Estimate {
        let Interval { mean, lo, hi } =
            stats::bootstrap_ci(&values, resamples, seed).unwrap_or(Interval {
                mean: f64::NAN,
                lo: f64::NAN,
                hi: f64::NAN,
            });
        Estimate {
            mean,
            lo,
            hi,
            per_repetition: values,
        }
    }
}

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
    /// Env steps per second of this component's time alone (total env steps / time), `None`
    /// when no time was recorded.
    pub steps_per_s: Option<f64>,
}

/// Training throughput of one agent.
#[derive(Debug, Clone, Serialize)]
pub struct Throughput {
    /// Env steps, summed over repetitions.
    pub env_steps: f64,
    /// Wall time, seconds, summed over repetitions (each repetition's own clock).
    pub wall_time_s: f64,
    /// `env_steps / wall_time_s`: the steps per second of one repetition.
    pub steps_per_s: f64,
    /// The split by component, where `episodes.csv` records it (`env_time_s`, `shaper_time_s`,
    /// `agent_time_s`), then `other`.
    pub components: Vec<ComponentTime>,
}

/// The report's numbers for one agent (one Train stage name, pooled over repetitions and run
/// directories).
#[derive(Debug, Clone, Serialize)]
pub struct AgentSummary {
    /// The agent (stage) name.
    pub name: String,
    /// Number of repetitions.
    pub repetitions: usize,
    /// The stage directory of each repetition.
    pub sources: Vec<String>,
    /// Episodes done by each repetition.
    pub episodes_per_repetition: Vec<u64>,
    /// Mean training return of each repetition's last 10 % of episodes (at least one).
    pub final_return: Estimate,
    /// Mean return of each repetition's last greedy evaluation, when every repetition has one.
    pub final_eval_return: Option<Estimate>,
    /// Area under the learning curve: each repetition's mean training return over all episodes.
    pub auc: Estimate,
    /// Training throughput.
    pub throughput: Throughput,
}

/// The episodes a repetition's final return averages: the last 10 %, at least one.
pub fn final_window(episodes: usize) -> usize {
    ((episodes as f64 * FINAL_FRACTION).ceil() as usize).clamp(1, episodes.max(1))
}

/// Summarises one agent's repetitions; intervals use `resamples` bootstrap resamples seeded
/// from `seed` and the agent's name.
pub fn summarise(name: &str, reps: &[StageRun], resamples: usize, seed: u64) -> AgentSummary {
    let finals: Vec<f64> = reps
        .iter()
        .map(|r| {
            let k = final_window(r.episodes.len());
            let rets: Vec<f64> = r.episodes[r.episodes.len() - k..]
                .iter()
                .map(|e| e.ret)
                .collect();
            stats::mean(&rets)
        })
        .collect();
    let aucs: Vec<f64> = reps
        .iter()
        .map(|r| stats::mean(&r.episodes.iter().map(|e| e.ret).collect::<Vec<_>>()))
        .collect();
    let final_evals: Option<Vec<f64>> = reps
        .iter()
        .map(|r| r.evals.last().map(|e| e.mean_return))
        .collect();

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
    let mut components = Vec::new();
    let mut accounted = 0.0;
    for (component, get) in [
        (
            "env",
            (|e: &crate::data::Episode| e.env_time_s) as fn(&crate::data::Episode) -> Option<f64>,
        ),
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
            steps_per_s: (time_s > 0.0).then(|| env_steps / time_s),
        });
    }
    if !components.is_empty() {
        let time_s = (wall - accounted).max(0.0);
        components.push(ComponentTime {
            component: "other".into(),
            time_s,
            share: time_s / wall,
            steps_per_s: (time_s > 0.0).then(|| env_steps / time_s),
        });
    }

    AgentSummary {
        name: name.to_string(),
        repetitions: reps.len(),
        sources: reps.iter().map(|r| r.dir.display().to_string()).collect(),
        episodes_per_repetition: reps.iter().map(|r| r.episodes.len() as u64).collect(),
        final_return: Estimate::new(
            finals,
            resamples,
            stats::derive_seed(seed, &format!("{name}/final")),
        ),
        final_eval_return: final_evals.map(|v| {
            Estimate::new(
                v,
                resamples,
                stats::derive_seed(seed, &format!("{name}/final_eval")),
            )
        }),
        auc: Estimate::new(
            aucs,
            resamples,
            stats::derive_seed(seed, &format!("{name}/auc")),
        ),
        throughput: Throughput {
            env_steps,
            wall_time_s: wall,
            steps_per_s: env_steps / wall,
            components,
        },
    }
}

/// `summary.json`: the settings, the inputs, the figures and every agent's numbers.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The run directories read, as given.
    pub inputs: Vec<String>,
    /// Moving-average window (episodes) of the curves.
    pub smooth: usize,
    /// Bootstrap resamples per interval.
    pub bootstrap_resamples: usize,
    /// The bootstrap seed.
    pub seed: u64,
    /// The confidence level of every interval.
    pub confidence: f64,
    /// How the curves' bands are computed.
    pub band_method: String,
    /// How the table's intervals are computed.
    pub interval_method: String,
    /// The figures written (file names in the output directory).
    pub figures: Vec<String>,
    /// Warnings (e.g. stages left out).
    pub warnings: Vec<String>,
    /// One entry per agent.
    pub agents: Vec<AgentSummary>,
}

fn ci(e: &Estimate) -> String {
    if e.per_repetition.len() < 2 {
        format!("{:.2} (one repetition, no interval)", e.mean)
    } else {
        format!("{:.2} [{:.2}, {:.2}]", e.mean, e.lo, e.hi)
    }
}

fn range(v: &[u64]) -> String {
    let (lo, hi) = (
        v.iter().min().copied().unwrap_or(0),
        v.iter().max().copied().unwrap_or(0),
    );
    if lo == hi {
        format!("{lo}")
    } else {
        format!("{lo}–{hi}")
    }
}

/// Renders `summary.md`.
pub fn markdown(s: &Summary) -> String {
    use std::fmt::Write;
    let mut md = String::new();
    let _ = writeln!(md, "# rlrt report\n");
    let _ = writeln!(md, "## Returns\n");
    let _ = writeln!(
        md,
        "| Agent | Repetitions | Episodes per repetition | Final return (last 10 % of episodes) | Final eval return | AUC (mean return over all episodes) |"
    );
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|");
    for a in &s.agents {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} |",
            a.name,
            a.repetitions,
            range(&a.episodes_per_repetition),
            ci(&a.final_return),
            a.final_eval_return.as_ref().map_or("—".to_string(), ci),
            ci(&a.auc)
        );
    }
    let _ = writeln!(
        md,
        "\nIntervals: {:.0} % {} ({} resamples, seed {}).\n",
        s.confidence * 100.0,
        s.interval_method,
        s.bootstrap_resamples,
        s.seed
    );
    let _ = writeln!(md, "## Training throughput\n");
    let _ = writeln!(
        md,
        "| Agent | Env steps | Wall time (s) | Env steps/s | Env | Shaper | Agent | Other |"
    );
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|---:|---:|");
    for a in &s.agents {
        let t = &a.throughput;
        let part = |name: &str| {
            t.components
                .iter()
                .find(|c| c.component == name)
                .map_or("—".to_string(), |c| match c.steps_per_s {
                    Some(sps) => format!("{:.1} % ({sps:.0} steps/s)", c.share * 100.0),
                    None => format!("{:.1} %", c.share * 100.0),
                })
        };
        let _ = writeln!(
            md,
            "| {} | {:.0} | {:.2} | {:.1} | {} | {} | {} | {} |",
            a.name,
            t.env_steps,
            t.wall_time_s,
            t.steps_per_s,
            part("env"),
            part("shaper"),
            part("agent"),
            part("other")
        );
    }
    let _ = writeln!(
        md,
        "\nEnv steps/s = total env steps / total wall time of the Train stage, summed over repetitions \
         (each repetition's own clock, so parallel repetitions do not inflate it). Component columns: \
         share of the wall time, and env steps per second of that component's time alone; \
         `other` is evaluation, logging, checkpoints and resets.\n"
    );
    if !s.figures.is_empty() {
        let _ = writeln!(md, "## Figures\n");
        let _ = writeln!(
            md,
            "Mean over repetitions with a {:.0} % band ({}); training returns smoothed by a moving average of {} episodes; \
             curves end where the shortest repetition ends.\n",
            s.confidence * 100.0,
            s.band_method,
            s.smooth
        );
        for f in &s.figures {
            let _ = writeln!(md, "![{f}]({f})\n");
        }
    }
    let _ = writeln!(md, "## Inputs\n");
    for i in &s.inputs {
        let _ = writeln!(md, "- `{i}`");
    }
    for a in &s.agents {
        let _ = writeln!(
            md,
            "- {}: {}",
            a.name,
            a.sources
                .iter()
                .map(|p| format!("`{p}`"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if !s.warnings.is_empty() {
        let _ = writeln!(md, "\n## Warnings\n");
        for w in &s.warnings {
            let _ = writeln!(md, "- {w}");
        }
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rep(rets: &[f64], step_time: f64) -> StageRun {
        StageRun {
            stage: "a".into(),
            dir: "d".into(),
            episodes: rets
                .iter()
                .enumerate()
                .map(|(i, &r)| crate::data::Episode {
                    episode: (i + 1) as f64,
                    env_steps: 10.0 * (i + 1) as f64,
                    wall_time_s: step_time * 10.0 * (i + 1) as f64,
                    ret: r,
                    env_time_s: Some(step_time * 5.0),
                    shaper_time_s: None,
                    agent_time_s: Some(step_time * 2.0),
                })
                .collect(),
            evals: Vec::new(),
        }
    }

    #[test]
    fn summary_by_hand() {
        // 11 episodes each: the final window is the last 2.
        let a = rep(
            &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0],
            0.01,
        );
        let b = rep(&[10.0; 11], 0.03);
        let s = summarise("a", &[a, b], 1000, 7);
        assert_eq!(s.repetitions, 2);
        assert_eq!(s.episodes_per_repetition, vec![11, 11]);
        assert_eq!(s.final_return.per_repetition, vec![9.5, 10.0]);
        assert_eq!(s.auc.per_repetition, vec![5.0, 10.0]);
        assert_eq!(s.auc.mean, 7.5);
        assert!(s.final_eval_return.is_none(), "no evaluations");
        // 220 steps in 1.1 + 3.3 s; env time 11 * 5 * (0.01 + 0.03) = 2.2 s, agent 0.88 s.
        let t = &s.throughput;
        assert!((t.steps_per_s - 220.0 / 4.4).abs() < 1e-9, "{t:?}");
        let names: Vec<&str> = t.components.iter().map(|c| c.component.as_str()).collect();
        assert_eq!(names, ["env", "agent", "other"], "no shaper times recorded");
        assert!((t.components[0].time_s - 2.2).abs() < 1e-9);
        assert!((t.components[0].share - 0.5).abs() < 1e-9);
        assert!((t.components[0].steps_per_s.unwrap() - 100.0).abs() < 1e-9);
        assert!((t.components[1].time_s - 0.88).abs() < 1e-9);
        assert!((t.components[2].share - (1.0 - 0.5 - 0.2)).abs() < 1e-9);
        let md = markdown(&Summary {
            inputs: vec!["runs/x".into()],
            smooth: 10,
            bootstrap_resamples: 1000,
            seed: 7,
            confidence: 0.95,
            band_method: "t".into(),
            interval_method: "bootstrap".into(),
            figures: vec!["f.png".into()],
            warnings: vec![],
            agents: vec![s.clone()],
        });
        let row = format!(
            "| a | 2 | 11 | 9.75 [{:.2}, {:.2}] | — | 7.50 [{:.2}, {:.2}] |",
            s.final_return.lo, s.final_return.hi, s.auc.lo, s.auc.hi
        );
        assert!(md.contains(&row), "{row}\n{md}");
        assert!(md.contains("| a | 220 | 4.40 | 50.0 | 50.0 % (100 steps/s) | — | 20.0 % (250 steps/s) | 30.0 % (167 steps/s) |"), "{md}");
        assert!(
            md.contains("![f.png](f.png)") && md.contains("- `runs/x`"),
            "{md}"
        );
    }

    #[test]
    fn final_window_is_ten_percent_at_least_one() {
        assert_eq!(final_window(1), 1);
        assert_eq!(final_window(9), 1);
        assert_eq!(final_window(10), 1);
        assert_eq!(final_window(11), 2);
        assert_eq!(final_window(100), 10);
        assert_eq!(final_window(0), 1);
    }
}
