//! Worker threads that play a stage's episodes concurrently, each on an env pipeline of its own,
//! while the stage loop takes the results strictly in episode order.
//!
//! Jobs go out over one crossbeam channel that every worker receives from (whichever is free
//! takes the next episode), results come back over another, and [`Pool::take`] hands them to the
//! stage loop by episode index, keeping those that finish early until their turn. A job carries
//! everything its episode depends on (its seeds, above all), so what the stage writes does not
//! depend on the number of workers or on which of them finishes first.

use super::pipeline::Pipeline;
use anyhow::{bail, Context, Result};
use crossbeam_channel::{Receiver, RecvTimeoutError, Sender};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// What a worker does with a job: plays it on the worker's pipeline. The third argument says
/// whether the job has been dropped meanwhile (see [`Pool::discard`]); a long episode may check
/// it and stop early, as its result will be ignored.
pub(super) type Work<J, R> = dyn Fn(&mut Pipeline, J, &dyn Fn() -> bool) -> Result<R> + Send + Sync;

/// A job, with the dispatch it belongs to and its episode index.
struct Job<J> {
    batch: u64,
    episode: u64,
    job: J,
}

/// A worker's answer to a [`Job`].
struct Done<R> {
    batch: u64,
    episode: u64,
    result: Result<R>,
}

/// Worker threads, the episodes handed out to them, and the results not yet taken.
pub(super) struct Pool<J, R> {
    jobs: Option<Sender<Job<J>>>,
    done: Receiver<Done<R>>,
    /// Jobs of a batch below this number are dropped unplayed, or abandoned mid-episode.
    cancel_below: Arc<AtomicU64>,
    /// The number of the latest dispatch.
    batch: u64,
    /// The episode taken next, and the end of the episodes handed out.
    next: u64,
    end: u64,
    /// Results that came back before their turn.
    ready: BTreeMap<u64, Result<R>>,
    threads: Vec<JoinHandle<()>>,
}

impl<J: Send + 'static, R: Send + 'static> Pool<J, R> {
    /// Starts one worker thread per pipeline, each doing `work` on the jobs it receives.
    pub fn start(pipelines: Vec<Pipeline>, work: Arc<Work<J, R>>) -> Result<Pool<J, R>> {
        let (jobs, inbox) = crossbeam_channel::unbounded::<Job<J>>();
        let (outbox, done) = crossbeam_channel::unbounded::<Done<R>>();
        let cancel_below = Arc::new(AtomicU64::new(0));
        let mut threads = Vec::new();
        let count = pipelines.len();
        for (i, mut pipeline) in pipelines.into_iter().enumerate() {
            let (inbox, outbox, cancel) = (inbox.clone(), outbox.clone(), cancel_below.clone());
            let work = work.clone();
            let thread = std::thread::Builder::new()
                .name(format!("rlrt-episodes-{i}"))
                .spawn(move || {
                    for Job {
                        batch,
                        episode,
                        job,
                    } in inbox.iter()
                    {
                        let cancelled = || cancel.load(Ordering::Relaxed) > batch;
                        if cancelled() {
                            continue;
                        }
                        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                            work(&mut pipeline, job, &cancelled)
                        }))
                        .unwrap_or_else(|_| bail!("an episode worker thread panicked"));
                        let done = Done {
                            batch,
                            episode,
                            result,
                        };
                        if outbox.send(done).is_err() {
                            break;
                        }
                    }
                })
                .with_context(|| {
                    format!(
                        "starting episode worker thread {} of {count}: the system refused it; \
                         ask for fewer `workers`",
                        i + 1
                    )
                })?;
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

    /// Whether episode `episode` is the one [`Pool::take`] gives next.
    pub fn has(&self, episode: u64) -> bool {
        self.next == episode && episode < self.end
    }

    /// The episode after the last one handed out.
    pub fn end(&self) -> u64 {
        self.end
    }

    /// Hands out `jobs` for episodes `first`, `first + 1`, …, after dropping the episodes
    /// handed out and not yet taken.
    pub fn hand_out(&mut self, first: u64, jobs: Vec<J>) -> Result<()> {
        self.discard();
        self.batch += 1;
        self.next = first;
        self.end = first;
        self.extend(jobs)
    }

    /// Hands out `jobs` for the episodes after the last one handed out.
    pub fn extend(&mut self, jobs: Vec<J>) -> Result<()> {
        let sender = self
            .jobs
            .as_ref()
            .context("the episode workers have stopped")?;
        for job in jobs {
            let job = Job {
                batch: self.batch,
                episode: self.end,
                job,
            };
            sender
                .send(job)
                .ok()
                .context("the episode workers have stopped")?;
            self.end += 1;
        }
        Ok(())
    }

    /// The result of the next episode handed out ([`Pool::has`] says which), waiting for it;
    /// `None` once `interrupted` says so (it is asked every tenth of a second while waiting).
    pub fn take(&mut self, interrupted: &dyn Fn() -> bool) -> Result<Option<R>> {
        anyhow::ensure!(self.next < self.end, "no episode is handed out");
        let episode = self.next;
        let result = loop {
            if let Some(result) = self.ready.remove(&episode) {
                break result;
            }
            if interrupted() {
                return Ok(None);
            }
            let done = match self.done.recv_timeout(Duration::from_millis(100)) {
                Ok(done) => done,
                Err(RecvTimeoutError::Timeout) => continue,
                Err(RecvTimeoutError::Disconnected) => bail!("the episode workers have stopped"),
            };
            if done.batch == self.batch {
                self.ready.insert(done.episode, done.result);
            }
        };
        self.next += 1;
        result.map(Some)
    }

    /// Forgets the episodes handed out and not yet taken: the workers drop them, and their
    /// results are ignored.
    pub fn discard(&mut self) {
        self.cancel_below.store(self.batch + 1, Ordering::Relaxed);
        self.ready.clear();
        self.next = 0;
        self.end = 0;
    }
}

impl<J, R> Drop for Pool<J, R> {
    fn drop(&mut self) {
        self.cancel_below.store(u64::MAX, Ordering::Relaxed);
        self.jobs = None;
        for thread in self.threads.drain(..) {
            let _ = thread.join();
        }
    }
}
