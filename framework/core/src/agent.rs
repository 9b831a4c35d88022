//! The agent trait: acts, observes transitions, learns, and saves its full state.

use crate::obs::{Action, Obs};
use crate::Result;
use std::collections::BTreeMap;
use std::path::Path;

/// Named scalar diagnostics (loss, mean Q, ε, …).
pub type Metrics = BTreeMap<String, f64>;

/// How an agent's column in `episodes.csv` summarises one training episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EpisodeSummary {
    /// The mean, over the episode's updates, of the metric of this name that [`Agent::learn`]
    /// returned (empty when no update ran).
    MeanOfUpdates,
    /// The value of this name in [`Agent::state_metrics`] at the episode's end.
    StateAtEnd,
}

/// A column an agent adds to `episodes.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MetricColumn {
    /// The column's name, also the metric's key.
    pub name: &'static str,
    /// Where its per-episode value comes from.
    pub summary: EpisodeSummary,
}

/// How an agent should choose an action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActMode {
    /// Training: follow the exploration policy (e.g. ε-greedy).
    Explore,
    /// Evaluation: the greedy policy, with no effect on the agent's state or random stream.
    Greedy,
}

/// One step of experience, as the agent sees it (through its view of the env).
#[derive(Debug, Clone, Copy)]
pub struct Transition<'a> {
    /// The observation the action was chosen in.
    pub obs: &'a Obs,
    /// The action taken.
    pub action: &'a Action,
    /// The environment's reward.
    pub reward: f64,
    /// The reward to learn from: `reward + F` when the scenario has a shaper, else `reward`.
    pub shaped_reward: f64,
    /// The observation after the action.
    pub next_obs: &'a Obs,
    /// `next_obs` is terminal: do not bootstrap from it.
    pub terminated: bool,
    /// The episode was cut short after this step (time limit): bootstrap from `next_obs`.
    pub truncated: bool,
}

/// One training episode played away from its agent, on one of the runner's worker threads (see
/// [`Agent::players`]): it acts and observes as the agent would in that episode, and its
/// [`outcome`](EpisodePlayer::outcome) is all the agent learns from the episode.
pub trait EpisodePlayer: Send {
    /// Called with the first observation of the episode.
    fn begin(&mut self, obs: &Obs) -> Result<()>;
    /// Chooses an action for `obs` (the exploration policy of the agent's episode).
    fn act(&mut self, obs: &Obs) -> Result<Action>;
    /// Records a transition of the episode.
    fn observe(&mut self, transition: &Transition<'_>) -> Result<()>;
    /// What the agent's [`Agent::commit_played`] takes in once the episode has ended.
    fn outcome(&self) -> Result<Metrics>;
}

impl<P: EpisodePlayer + ?Sized> EpisodePlayer for Box<P> {
    fn begin(&mut self, obs: &Obs) -> Result<()> {
        (**self).begin(obs)
    }
    fn act(&mut self, obs: &Obs) -> Result<Action> {
        (**self).act(obs)
    }
    fn observe(&mut self, transition: &Transition<'_>) -> Result<()> {
        (**self).observe(transition)
    }
    fn outcome(&self) -> Result<Metrics> {
        (**self).outcome()
    }
}

/// A learning agent.
///
/// The runner calls, per episode: [`Agent::begin_episode`], then per step [`Agent::act`],
/// [`Agent::observe`] and [`Agent::learn`]. The agent decides inside `learn` whether an update is
/// due (warm-up, learning frequency).
///
/// An agent whose next training episodes do not depend on one another (an evolution strategy
/// evaluating a population) may instead hand them out as [`EpisodePlayer`]s, which the runner
/// plays on [`Agent::workers`] threads, each with its own env, and commits in episode order with
/// [`Agent::commit_played`]. Episode `i` is reset with the same seed either way, so the results
/// do not depend on the number of workers.
pub trait Agent: Send {
    /// Chooses an action for `obs`.
    fn act(&mut self, obs: &Obs, mode: ActMode) -> Result<Action>;
    /// Called with the first observation of every training episode.
    fn begin_episode(&mut self, _obs: &Obs) -> Result<()> {
        Ok(())
    }
    /// Called with the first observation of every greedy evaluation episode (which must not
    /// change what training does next); recurrent agents reset their evaluation state here.
    fn begin_eval_episode(&mut self, _obs: &Obs) -> Result<()> {
        Ok(())
    }
    /// Records a transition (e.g. into a replay buffer).
    fn observe(&mut self, transition: &Transition<'_>) -> Result<()>;
    /// Runs the updates that are due; returns their diagnostics when one ran.
    fn learn(&mut self) -> Result<Option<Metrics>>;
    /// Diagnostics that describe the agent's current state (e.g. `epsilon`).
    fn state_metrics(&self) -> Metrics {
        Metrics::new()
    }
    /// The agent's own columns of `episodes.csv`, in order (the runner writes them after
    /// `shaped_return`). An agent without any has none.
    fn metric_columns(&self) -> Vec<MetricColumn> {
        Vec::new()
    }
    /// State values `V(s) = max_a Q(s, a)` for a batch, for agents that have them.
    fn values(&mut self, _batch: &[Obs]) -> Result<Option<Vec<f64>>> {
        Ok(None)
    }
    /// A few words the progress line shows after each training episode (e.g. the arithmetic
    /// path the networks run on); `None` shows nothing.
    fn progress_note(&self) -> Option<String> {
        None
    }
    /// How many worker threads may play this agent's training episodes at once (see
    /// [`Agent::players`]). Default 1: the agent plays every episode itself, in the runner's
    /// thread.
    fn workers(&self) -> usize {
        1
    }
    /// Players for the next training episodes, in episode order (at most `max` of them), when
    /// those episodes can be played concurrently: each player's actions depend on the agent's
    /// state now and on its own episode alone. The runner commits every outcome in order with
    /// [`Agent::commit_played`] before it asks again; when it stops early it drops the players it
    /// has not committed, and the agent must then carry on as if they had never been handed out
    /// (the next call, or [`Agent::begin_episode`], starts again at the first uncommitted episode).
    /// Empty (the default): the agent plays its next episode itself.
    fn players(&mut self, _max: usize) -> Result<Vec<Box<dyn EpisodePlayer>>> {
        Ok(Vec::new())
    }
    /// Takes in the [`outcome`](EpisodePlayer::outcome) of the next training episode, played by
    /// the first uncommitted player of [`Agent::players`]: afterwards the agent is in the state
    /// that playing the episode itself would have left it in.
    fn commit_played(&mut self, _outcome: &Metrics) -> Result<()> {
        anyhow::bail!("this agent hands out no episode players, so it has none to commit")
    }
    /// Writes the agent's full state (networks, optimiser, replay, counters, RNG) into `dir`.
    fn save(&self, dir: &Path) -> Result<()>;
    /// Restores what [`Agent::save`] wrote; continuing afterwards is bit-identical.
    fn load(&mut self, dir: &Path) -> Result<()>;
}

impl<A: Agent + ?Sized> Agent for Box<A> {
    fn act(&mut self, obs: &Obs, mode: ActMode) -> Result<Action> {
        (**self).act(obs, mode)
    }
    fn begin_episode(&mut self, obs: &Obs) -> Result<()> {
        (**self).begin_episode(obs)
    }
    fn begin_eval_episode(&mut self, obs: &Obs) -> Result<()> {
        (**self).begin_eval_episode(obs)
    }
    fn observe(&mut self, transition: &Transition<'_>) -> Result<()> {
        (**self).observe(transition)
    }
    fn learn(&mut self) -> Result<Option<Metrics>> {
        (**self).learn()
    }
    fn state_metrics(&self) -> Metrics {
        (**self).state_metrics()
    }
    fn metric_columns(&self) -> Vec<MetricColumn> {
        (**self).metric_columns()
    }
    fn values(&mut self, batch: &[Obs]) -> Result<Option<Vec<f64>>> {
        (**self).values(batch)
    }
    fn progress_note(&self) -> Option<String> {
        (**self).progress_note()
    }
    fn workers(&self) -> usize {
        (**self).workers()
    }
    fn players(&mut self, max: usize) -> Result<Vec<Box<dyn EpisodePlayer>>> {
        (**self).players(max)
    }
    fn commit_played(&mut self, outcome: &Metrics) -> Result<()> {
        (**self).commit_played(outcome)
    }
    fn save(&self, dir: &Path) -> Result<()> {
        (**self).save(dir)
    }
    fn load(&mut self, dir: &Path) -> Result<()> {
        (**self).load(dir)
    }
}
