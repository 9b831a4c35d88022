//! Training episodes played away from their agent, on a [`Pool`] of worker threads.
//!
//! When an agent hands out [`EpisodePlayer`]s ([`Agent::players`]), a pool of [`Agent::workers`]
//! threads, each owning an env pipeline of its own, plays them, and the stage loop commits them
//! strictly in episode order: episode `i` is reset with the seed of index `i` whoever plays it, so
//! what the stage writes does not depend on the number of workers or on which finishes first.
//! Everything else — the tables, evaluations, checkpoints and budgets — stays with the stage
//! loop, which sees one committed episode at a time exactly as when the agent plays them itself.

use super::episodes::EpisodeRecord;
use super::pipeline::Pipeline;
use super::pool::Pool;
use super::train::run_episode;
use crate::seed;
use anyhow::Result;
use rlrt_core::{Agent, EpisodePlayer, Metrics};
use std::sync::Arc;

/// An episode played by a worker.
pub(super) struct Played {
    /// What the episode did, as the agent playing it itself would have recorded it.
    pub record: EpisodeRecord,
    /// The player's outcome, for [`Agent::commit_played`].
    pub outcome: Metrics,
}

/// One training episode for a worker to play.
pub(super) struct Job {
    /// The env's reset seed.
    seed: u64,
    /// The step budget's decisions left when it was handed out (an upper bound of the decisions
    /// left when it is committed).
    steps_left: Option<u64>,
    player: Box<dyn EpisodePlayer>,
}

/// The worker threads of a Train stage.
pub(super) type Workers = Pool<Job, Played>;

/// Starts one worker thread per pipeline, playing the players handed out to it.
pub(super) fn start(pipelines: Vec<Pipeline>) -> Result<Workers> {
    Pool::start(
        pipelines,
        Arc::new(
            |pipeline: &mut Pipeline, mut job: Job, cancelled: &dyn Fn() -> bool| {
                let record = run_episode(
                    pipeline,
                    job.player.as_mut(),
                    None,
                    job.seed,
                    job.steps_left,
                    cancelled,
                )?;
                let outcome = job.player.outcome()?;
                Ok(Played { record, outcome })
            },
        ),
    )
}

impl Workers {
    /// Training episode `episode`, played by a worker: when none is handed out for it, asks
    /// `agent` for players for at most `max` episodes from `episode` on and hands them out.
    /// `None` when the agent gives none (it plays the episode itself). The episodes are reset
    /// with [`seed::episode_seed`] of `stage_seed` and their index; under a step budget
    /// `steps_left` is the decisions left before `episode`.
    pub fn next(
        &mut self,
        agent: &mut dyn Agent,
        episode: u64,
        max: u64,
        stage_seed: u64,
        steps_left: Option<u64>,
    ) -> Result<Option<Played>> {
        if !self.has(episode) {
            self.discard();
            let players = agent.players(usize::try_from(max).unwrap_or(usize::MAX))?;
            if players.is_empty() {
                return Ok(None);
            }
            let jobs = (episode..)
                .zip(players)
                .map(|(index, player)| Job {
                    seed: seed::episode_seed(stage_seed, index),
                    steps_left,
                    player,
                })
                .collect();
            self.hand_out(episode, jobs)?;
        }
        self.take(&|| false)
    }
}
