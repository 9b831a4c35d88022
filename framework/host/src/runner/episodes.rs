//! `episodes.csv`: one row per training episode, flushed as it happens.
//!
//! The columns are the runner's — [`LEADING_COLUMNS`], then the agent's own
//! ([`Agent::metric_columns`](rlrt_core::Agent::metric_columns), e.g. DQN's `loss, epsilon,
//! mean_q`), then [`TRAILING_COLUMNS`].

use super::checkpoint::Progressed;
use anyhow::Result;
use rlrt_core::metrics::{Cell, MetricsTable};
use rlrt_core::{EpisodeSummary, MetricColumn, Metrics};
use std::collections::VecDeque;
use std::path::Path;

/// The runner's columns before the agent's own. `env_steps` and `length` count the agent's
/// decisions; `shaped_return` is empty without a shaper.
pub const LEADING_COLUMNS: [&str; 6] = [
    "episode",
    "env_steps",
    "wall_time_s",
    "return",
    "length",
    "shaped_return",
];

/// The runner's columns after the agent's own. `env_time_s`, `shaper_time_s` and `agent_time_s`
/// split the episode's wall time by component: env stepping (with the agent's view), the shaper,
/// and the agent (acting, observing, learning). `frames` counts the env frames of the episode
/// (decisions × action repeat, fewer when the episode ends inside a repeat).
pub const TRAILING_COLUMNS: [&str; 5] = [
    "steps_per_s",
    "env_time_s",
    "shaper_time_s",
    "agent_time_s",
    "frames",
];

/// The columns of `episodes.csv` for an agent with the columns `agent`.
pub fn episode_columns(agent: &[MetricColumn]) -> Vec<&'static str> {
    let own = agent.iter().map(|c| c.name);
    LEADING_COLUMNS
        .into_iter()
        .chain(own)
        .chain(TRAILING_COLUMNS)
        .collect()
}

/// What one training episode did.
#[derive(Debug, Default)]
pub(super) struct EpisodeRecord {
    /// Sum of the env's rewards.
    pub ret: f64,
    /// Sum of `r + F`, when the stage has a shaper.
    pub shaped_ret: Option<f64>,
    /// Agent decisions.
    pub length: u64,
    /// Env frames.
    pub frames: u64,
    /// Seconds in the env (and the agent's view).
    pub env_time_s: f64,
    /// Seconds in the shaper.
    pub shaper_time_s: f64,
    /// Seconds in the agent.
    pub agent_time_s: f64,
    /// Wall seconds of the whole episode.
    pub wall_time_s: f64,
    /// The diagnostics of every update that ran in the episode.
    pub updates: Vec<Metrics>,
}

/// The stage's `episodes.csv`.
pub(super) struct EpisodeTable {
    table: MetricsTable,
    agent: Vec<MetricColumn>,
}

impl EpisodeTable {
    /// Opens (or creates) `dir/episodes.csv` for an agent with the columns `agent`.
    pub fn open(dir: &Path, agent: Vec<MetricColumn>) -> Result<EpisodeTable> {
        let table = MetricsTable::open(&dir.join("episodes.csv"), &episode_columns(&agent))?;
        Ok(EpisodeTable { table, agent })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        self.table.path()
    }

    /// Appends the row of the episode that brought the stage to `at`, `wall_time_s` into it;
    /// `state` is the agent's [`state_metrics`](rlrt_core::Agent::state_metrics) after it.
    pub fn append(
        &mut self,
        at: &Progressed,
        wall_time_s: f64,
        ep: &EpisodeRecord,
        state: &Metrics,
    ) -> Result<()> {
        let mut row: Vec<Cell> = vec![
            at.episodes.into(),
            at.env_steps.into(),
            wall_time_s.into(),
            ep.ret.into(),
            ep.length.into(),
            ep.shaped_ret.into(),
        ];
        row.extend(self.agent.iter().map(|c| match c.summary {
            EpisodeSummary::MeanOfUpdates => mean_of(&ep.updates, c.name).into(),
            EpisodeSummary::StateAtEnd => state.get(c.name).copied().into(),
        }));
        row.extend([
            (ep.length as f64 / ep.wall_time_s.max(1e-9)).into(),
            ep.env_time_s.into(),
            ep.shaper_time_s.into(),
            ep.agent_time_s.into(),
            ep.frames.into(),
        ]);
        self.table.append(&row)
    }
}

/// The mean of metric `key` over the updates that reported it.
fn mean_of(updates: &[Metrics], key: &str) -> Option<f64> {
    let v: Vec<f64> = updates.iter().filter_map(|m| m.get(key).copied()).collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// The progress text after each training episode: its return, the mean return of the last
/// [`RecentReturns::WINDOW`] episodes, and its decisions per second.
#[derive(Debug, Default)]
pub(super) struct RecentReturns {
    recent: VecDeque<f64>,
}

impl RecentReturns {
    /// How many episodes the running mean covers.
    pub const WINDOW: usize = 20;

    /// Takes in episode `ep` and returns the progress text after it, ending with the agent's
    /// own `note` when it has one.
    pub fn after(&mut self, ep: &EpisodeRecord, note: Option<String>) -> String {
        self.recent.push_back(ep.ret);
        if self.recent.len() > Self::WINDOW {
            self.recent.pop_front();
        }
        let n = self.recent.len();
        let mean = self.recent.iter().sum::<f64>() / n as f64;
        let text = format!(
            "return {:.1} (mean of last {n} {mean:.1}), {:.0} steps/s",
            ep.ret,
            ep.length as f64 / ep.wall_time_s.max(1e-9)
        );
        match note {
            Some(note) => format!("{text}, {note}"),
            None => text,
        }
    }
}
