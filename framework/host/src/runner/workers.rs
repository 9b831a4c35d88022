//! Worker threads that play an agent's training episodes concurrently.
//!
//! When an agent hands out [`EpisodePlayer`]s ([`Agent::players`]), a [`Pool`] of
//! [`Agent::workers`] threads, each owning an env pipeline of its own, plays them. Jobs go out
//! over one crossbeam channel that every worker receives from (whichever is free takes the next
//! episode), results come back over another, and the stage loop commits them strictly in episode
//! order: episode `i` is reset with the seed of index `i` whoever plays it, so what the stage
//! writes does not depend on the number of workers or on which finishes first. Everything else —
//! the tables, evaluations, checkpoints and budgets — stays with the stage loop, which sees one
//! committed episode at a time exactly as when the agent plays them itself.

use super::episodes::EpisodeRecord;
use super::pipeline::Pipeline;
use super::train::run_episode;
use crate::seed;
use anyhow::{bail, Context, Result};
use crossbeam_channel::{Receiver, Sender};
use rlrt_core::{Agent, EpisodePlayer, Metrics};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

/// An episode played by a worker.
pub(super) struct Played {
    /// What the episode did, as the agent playing it itself would have recorded it.
    pub record: EpisodeRecord,
    /// The player's outcome, for [`Agent::commit_played`].
    pub outcome: Metrics,
}

/// One episode for a worker to play.
struct Job {
    /// The dispatch it belongs to (see [`Pool::discard`]).
    batch: u64,
    /// Its index among the stage's training episodes.
    episode: u64,
    /// The env's reset seed.
    seed: u64,
    /// The step budget's decisions left when it was handed out (an upper bound of the decisions
    /// left when it is committed).
    steps_left: Option<u64>,
    player: Box<dyn EpisodePlayer>,
}

/// A worker's answer to a [`Job`].
struct Done {
    batch: u64,
    episode: u64,
    result: Result<Played>,
}

/// The worker threads of a Train stage, and the episodes handed out to them.
pub(super) struct Pool {
    jobs: Option<Sender<Job>>,
    done: Receiver<Done>,
    /// Jobs of a batch below this number are dropped unplayed, or abandoned mid-episode.
    cancel_below: Arc<AtomicU64>,
    /// The number of the latest dispatch.
    batch: u64,
    /// The episode the stage commits next, and the end of the episodes handed out.
    next: u64,
    end: u64,
    /// Results that came back before their turn.
    ready: BTreeMap<u64, Result<Played>>,
    threads: Vec<JoinHandle<()>>,
}

impl Pool {
    /// Starts one worker thread per pipeline.
    pub fn start(pipelines: Vec<Pipeline>) -> Result<Pool> {
        let (jobs, inbox) = crossbeam_channel::unbounded::<Job>();
        let (outbox, done) = crossbeam_channel::unbounded::<Done>();
        let cancel_below = Arc::new(AtomicU64::new(0));
        let mut threads = Vec::new();
        for (i, mut pipeline) in pipelines.into_iter().enumerate() {
            let (inbox, outbox, cancel) = (inbox.clone(), outbox.clone(), cancel_below.clone());
            let thread = std::thread::Builder::new()
                .name(format!("rlrt-episodes-{i}"))
                .spawn(move || {
                    for mut job in inbox.iter() {
                        let batch = job.batch;
                        let cancelled = || cancel.load(Ordering::Relaxed) > batch;
                        if cancelled() {
                            continue;
                        }
                        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                            let record = run_episode(
                                &mut pipeline,
                                job.player.as_mut(),
                                None,
                                job.seed,
                                job.steps_left,
                                &cancelled,
                            )?;
                            let outcome = job.player.outcome()?;
                            Ok(Played { record, outcome })
                        }))
                        .unwrap_or_else(|_| bail!("an episode worker thread panicked"));
                        let done = Done {
                            batch,
                            episode: job.episode,
                            result,
                        };
                        if outbox.send(done).is_err() {
                            break;
                        }
                    }
                })
                .context("starting an episode worker thread")?;
            threads.push(thread);
        }
        Ok(Pool {
            jobs: Some(jobs),
            done,
            cancel_below,
            batch: 0,
            next: 0,
            end: 0,
            ready: BTreeMap::new(),
            threads,
        })
    }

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
        if !(self.next == episode && episode < self.end) {
            self.discard();
            let players = agent.players(usize::try_from(max).unwrap_or(usize::MAX))?;
            if players.is_empty() {
                return Ok(None);
            }
            let jobs = self
                .jobs
                .as_ref()
                .context("the episode workers have stopped")?;
            self.batch += 1;
            self.next = episode;
            self.end = episode + players.len() as u64;
            for (i, player) in players.into_iter().enumerate() {
                let index = episode + i as u64;
                let job = Job {
                    batch: self.batch,
                    episode: index,
                    seed: seed::episode_seed(stage_seed, index),
                    steps_left,
                    player,
                };
                jobs.send(job)
                    .ok()
                    .context("the episode workers have stopped")?;
            }
        }
        let result = loop {
            if let Some(result) = self.ready.remove(&episode) {
                break result;
            }
            let done = self
                .done
                .recv()
                .ok()
                .context("the episode workers have stopped")?;
            if done.batch == self.batch {
                self.ready.insert(done.episode, done.result);
            }
        };
        self.next += 1;
        result.map(Some)
    }

    /// Forgets the episodes handed out and not yet committed: the workers drop them, and their
    /// results are ignored.
    pub fn discard(&mut self) {
        self.cancel_below.store(self.batch + 1, Ordering::Relaxed);
        self.ready.clear();
        self.next = 0;
        self.end = 0;
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        self.discard();
        self.jobs = None;
        for thread in self.threads.drain(..) {
            let _ = thread.join();
        }
    }
}
