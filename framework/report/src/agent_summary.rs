//! The report's numbers for one agent: repetitions, seeds, episodes, early (window), final and
//! area-under-curve returns with 95 % bootstrap intervals over repetitions, the window and the
//! learning check, training throughput and shaping diagnostics.

use crate::agents::Agent;
use crate::data::StageRun;
use crate::estimate::{final_window, Estimate};
use crate::learning::{self, Learning};
use crate::shaping::{self, Shaping};
use crate::stats;
use crate::throughput::{self, Throughput};
use crate::window::{self, AgentWindow, WindowSpec};
use serde::Serialize;

/// The report's numbers for one agent (one label, pooled over repetitions and run
/// directories).
#[derive(Debug, Clone, Serialize)]
pub struct AgentSummary {
    /// The agent's label: `<scenario>/<stage>`.
    pub name: String,
    /// The scenario part of the label.
    pub scenario: String,
    /// The Train stage's name.
    pub stage: String,
    /// Number of repetitions.
    pub repetitions: usize,
    /// The stage directory of each repetition.
    pub sources: Vec<String>,
    /// The seed of each repetition (`null` where the run directory does not record it).
    pub seeds: Vec<Option<u64>>,
    /// Episodes done by each repetition.
    pub episodes_per_repetition: Vec<u64>,
    /// Mean training return of each repetition's episodes in the window (see `window`; NaN,
    /// `null` in JSON, for a repetition without an episode in it).
    pub early_return: Estimate,
    /// The window of `early_return`: its words, decisions, episodes and warm-up.
    pub window: AgentWindow,
    /// The learning check: post-warm-up minus warm-up mean return.
    pub learning: Learning,
    /// Mean training return of each repetition's last 10 % of episodes (at least one).
    pub final_return: Estimate,
    /// Mean return of each repetition's last greedy evaluation, when every repetition has one.
    pub final_eval_return: Option<Estimate>,
    /// Area under the learning curve: each repetition's mean training return over all its
    /// episodes.
    pub auc: Estimate,
    /// Training throughput.
    pub throughput: Throughput,
    /// Shaping diagnostics, for a shaped stage.
    pub shaping: Option<Shaping>,
}

/// Summarises one agent's repetitions, the early return over the window `spec`; intervals use
/// `resamples` bootstrap resamples seeded from `seed` and the agent's label.
pub fn summarise(agent: &Agent, spec: WindowSpec, resamples: usize, seed: u64) -> AgentSummary {
    let name = &agent.label;
    let reps = &agent.reps;
    let returns = |r: &StageRun| r.episodes.iter().map(|e| e.ret).collect::<Vec<_>>();
    let finals: Vec<f64> = reps
        .iter()
        .map(|r| {
            let rets = returns(r);
            stats::mean(&rets[rets.len() - final_window(rets.len())..])
        })
        .collect();
    let earlies: Vec<f64> = reps
        .iter()
        .map(|r| {
            let sel = window::select(r, spec);
            stats::mean(&sel.iter().map(|&i| r.episodes[i].ret).collect::<Vec<_>>())
        })
        .collect();
    let aucs: Vec<f64> = reps.iter().map(|r| stats::mean(&returns(r))).collect();
    let final_evals: Option<Vec<f64>> = reps
        .iter()
        .map(|r| r.evals.last().map(|e| e.mean_return))
        .collect();
    let estimate = |what: &str, values: Vec<f64>| {
        Estimate::new(
            values,
            resamples,
            stats::derive_seed(seed, &format!("{name}/{what}")),
        )
    };

    AgentSummary {
        name: name.clone(),
        scenario: agent.scenario.clone(),
        stage: agent.stage.clone(),
        repetitions: reps.len(),
        sources: reps.iter().map(|r| r.dir.display().to_string()).collect(),
        seeds: reps.iter().map(|r| r.provenance.seed).collect(),
        episodes_per_repetition: reps.iter().map(|r| r.episodes.len() as u64).collect(),
        early_return: estimate("early", earlies),
        window: window::agent_window(reps, spec),
        learning: learning::check(agent),
        final_return: estimate("final", finals),
        final_eval_return: final_evals.map(|v| estimate("final_eval", v)),
        auc: estimate("auc", aucs),
        throughput: throughput::throughput(reps),
        shaping: shaping::summarise(agent, resamples, seed),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::two_agents;

    #[test]
    fn summary_by_hand() {
        // 11 episodes each: the final window is the last 2.
        let [agent, _] = two_agents();
        let spec = WindowSpec::Episodes { first: 3 };
        let s = summarise(&agent, spec, 1000, 7);
        assert_eq!(
            (s.name.as_str(), s.scenario.as_str(), s.stage.as_str()),
            ("x/a", "x", "a")
        );
        assert_eq!(s.repetitions, 2);
        assert_eq!(s.seeds, vec![Some(0), Some(1)]);
        assert_eq!(s.episodes_per_repetition, vec![11, 11]);
        assert_eq!(s.early_return.per_repetition, vec![1.0, 10.0]);
        assert_eq!(s.final_return.per_repetition, vec![9.5, 10.0]);
        assert_eq!(s.auc.per_repetition, vec![5.0, 10.0]);
        assert_eq!(s.auc.mean, 7.5);
        assert!(s.final_eval_return.is_none(), "no evaluations");
        assert!(s.shaping.is_none(), "not shaped");
        // 220 steps in 1.1 + 3.3 s; env time 11 * 5 * (0.01 + 0.03) = 2.2 s, agent 0.88 s;
        // frames: decisions × ActionRepeat 2.
        let t = &s.throughput;
        assert!((t.steps_per_s - 220.0 / 4.4).abs() < 1e-9, "{t:?}");
        assert!((t.frames_per_s - 440.0 / 4.4).abs() < 1e-9, "{t:?}");
        let names: Vec<&str> = t.components.iter().map(|c| c.component.as_str()).collect();
        assert_eq!(names, ["env", "agent", "other"], "no shaper times recorded");
        assert!((t.components[0].time_s - 2.2).abs() < 1e-9);
        assert!((t.components[0].share - 0.5).abs() < 1e-9);
        assert!((t.components[0].steps_per_s.unwrap() - 100.0).abs() < 1e-9);
        assert!((t.components[1].time_s - 0.88).abs() < 1e-9);
        assert!((t.components[2].share - (1.0 - 0.5 - 0.2)).abs() < 1e-9);
    }
}
