//! Vectorised stepping: N environments stepped in parallel by a pool of worker threads, for
//! rollouts and population-based methods (e.g. one CMA-ES candidate per env).
//!
//! Each worker owns a contiguous block of the envs for its whole life and receives commands
//! over a crossbeam channel, so an env never moves between threads and the results of a step are
//! the same as stepping the envs one after another (each env's stream is its own).

use crate::env::{Env, Info, Step};
use crate::obs::{Action, Obs};
use crate::Result;
use crossbeam::channel::{bounded, Receiver, Sender};
use std::thread::JoinHandle;

enum Command {
    Reset(Vec<Option<u64>>),
    Step(Vec<Action>),
}

enum Reply {
    Reset(Vec<Result<(Obs, Info)>>),
    Step(Vec<Result<Step>>),
}

struct Worker {
    commands: Sender<Command>,
    replies: Receiver<Reply>,
    handle: Option<JoinHandle<()>>,
    count: usize,
}

/// A set of environments stepped together across worker threads.
pub struct VecEnv {
    workers: Vec<Worker>,
    len: usize,
}

impl VecEnv {
    /// Distributes `envs` over `threads` workers (at least 1, at most one per env).
    pub fn new(envs: Vec<Box<dyn Env>>, threads: usize) -> VecEnv {
        let len = envs.len();
        let threads = threads.clamp(1, len.max(1));
        let per = len.div_ceil(threads);
        let mut envs = envs.into_iter();
        let mut workers = Vec::new();
        for w in 0..threads {
            let mut own: Vec<Box<dyn Env>> = envs.by_ref().take(per).collect();
            if own.is_empty() {
                break;
            }
            let count = own.len();
            let (commands, rx) = bounded::<Command>(1);
            let (tx, replies) = bounded::<Reply>(1);
            let handle = std::thread::Builder::new()
                .name(format!("rlrt-vecenv-{w}"))
                .spawn(move || {
                    while let Ok(cmd) = rx.recv() {
                        let reply = match cmd {
                            Command::Reset(seeds) => Reply::Reset(
                                own.iter_mut().zip(seeds).map(|(e, s)| e.reset(s)).collect(),
                            ),
                            Command::Step(actions) => Reply::Step(
                                own.iter_mut()
                                    .zip(actions.iter())
                                    .map(|(e, a)| e.step(a))
                                    .collect(),
                            ),
                        };
                        if tx.send(reply).is_err() {
                            break;
                        }
                    }
                })
                .expect("spawning a vecenv worker");
            workers.push(Worker {
                commands,
                replies,
                handle: Some(handle),
                count,
            });
        }
        VecEnv { workers, len }
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when there are no environments.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Resets every env (`seeds[i]` for env `i`).
    pub fn reset(&mut self, seeds: &[Option<u64>]) -> Result<Vec<(Obs, Info)>> {
        anyhow::ensure!(
            seeds.len() == self.len,
            "VecEnv::reset: {} seeds for {} envs",
            seeds.len(),
            self.len
        );
        let mut out = Vec::with_capacity(self.len);
        for reply in self.round(|r| Command::Reset(seeds[r].to_vec()))? {
            match reply {
                Reply::Reset(r) => out.extend(r),
                Reply::Step(_) => anyhow::bail!("VecEnv: out-of-order reply"),
            }
        }
        out.into_iter().collect()
    }

    /// Steps every env with its action (`actions[i]` for env `i`). Envs whose episode ended
    /// must be reset by the caller before they are stepped again.
    pub fn step(&mut self, actions: &[Action]) -> Result<Vec<Step>> {
        anyhow::ensure!(
            actions.len() == self.len,
            "VecEnv::step: {} actions for {} envs",
            actions.len(),
            self.len
        );
        let mut out = Vec::with_capacity(self.len);
        for reply in self.round(|r| Command::Step(actions[r].to_vec()))? {
            match reply {
                Reply::Step(r) => out.extend(r),
                Reply::Reset(_) => anyhow::bail!("VecEnv: out-of-order reply"),
            }
        }
        out.into_iter().collect()
    }

    /// Sends every worker the command for its range of envs, then collects the replies in order.
    fn round(&self, command: impl Fn(std::ops::Range<usize>) -> Command) -> Result<Vec<Reply>> {
        let mut at = 0;
        for w in &self.workers {
            w.commands
                .send(command(at..at + w.count))
                .map_err(|_| worker_gone())?;
            at += w.count;
        }
        self.workers
            .iter()
            .map(|w| w.replies.recv().map_err(|_| worker_gone()))
            .collect()
    }
}

fn worker_gone() -> anyhow::Error {
    anyhow::anyhow!("a VecEnv worker thread stopped (an env panicked outside a plugin guard?)")
}

impl Drop for VecEnv {
    fn drop(&mut self) {
        for w in &mut self.workers {
            // Closing the command channel ends the worker's loop.
            let (dead, _) = bounded(0);
            drop(std::mem::replace(&mut w.commands, dead));
            if let Some(h) = w.handle.take() {
                let _ = h.join();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::space::Space;

    /// A counter env: observation = its id × 1000 + steps taken; ends after `id + 2` steps.
    struct Counter {
        id: usize,
        t: usize,
    }

    impl Env for Counter {
        fn observation_space(&self) -> Space {
            Space::vector(&[1])
        }
        fn action_space(&self) -> Space {
            Space::Discrete(3)
        }
        fn reset(&mut self, seed: Option<u64>) -> Result<(Obs, Info)> {
            self.t = seed.unwrap_or(0) as usize;
            Ok((
                Obs::f32(&[1], vec![(self.id * 1000 + self.t) as f32]),
                Info::new(),
            ))
        }
        fn step(&mut self, a: &Action) -> Result<Step> {
            self.t += 1 + a.index().unwrap_or(0);
            Ok(Step {
                obs: Obs::f32(&[1], vec![(self.id * 1000 + self.t) as f32]),
                reward: self.id as f64,
                terminated: self.t >= self.id + 2,
                truncated: false,
                info: Info::new(),
            })
        }
    }

    fn envs(n: usize) -> Vec<Box<dyn Env>> {
        (0..n)
            .map(|id| Box::new(Counter { id, t: 0 }) as Box<dyn Env>)
            .collect()
    }

    #[test]
    fn parallel_stepping_equals_sequential_stepping() {
        for threads in [1, 2, 3, 8] {
            let mut v = VecEnv::new(envs(5), threads);
            let mut serial = envs(5);
            let seeds: Vec<Option<u64>> = (0..5).map(|i| Some(i as u64 % 2)).collect();
            let got = v.reset(&seeds).unwrap();
            for (i, (obs, _)) in got.iter().enumerate() {
                assert_eq!(obs, &serial[i].reset(seeds[i]).unwrap().0);
            }
            for round in 0..3 {
                let actions: Vec<Action> =
                    (0..5).map(|i| Action::Discrete((i + round) % 3)).collect();
                let got = v.step(&actions).unwrap();
                for (i, s) in got.iter().enumerate() {
                    let want = serial[i].step(&actions[i]).unwrap();
                    assert_eq!(
                        (&s.obs, s.reward, s.terminated),
                        (&want.obs, want.reward, want.terminated)
                    );
                }
            }
            assert!(
                v.step(&[Action::Discrete(0)]).is_err(),
                "wrong action count is an error"
            );
        }
    }
}
