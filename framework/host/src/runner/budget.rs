//! A Train stage's budget against its progress, and why its loop ended.

use super::StageStatus;
use crate::scenario::Budget;
use anyhow::{Context, Result};
use rlrt_core::BuildContext;

/// A Train stage's budget with `WallTimeOf(stage)` replaced by that stage's wall time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Limit {
    /// Training episodes.
    Episodes(u64),
    /// Agent decisions (env steps).
    Steps(u64),
    /// Seconds of the stage's wall time (summed over resumes).
    WallTime(f64),
}

/// Why a `Train` stage's loop ended (`status.json`'s `stopped` is its text).
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Stop {
    /// The budget is spent; the text says which (`4000 env steps`).
    Budget(String),
    /// Ctrl-C (or another stop request): the stage continues on resume.
    Interrupted,
}

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stop::Budget(what) => write!(f, "budget reached: {what}"),
            Stop::Interrupted => f.write_str("interrupted"),
        }
    }
}

impl Limit {
    /// Resolves `budget`; `WallTimeOf(other)` reads `other`'s `status.json` in this repetition.
    pub(super) fn resolve(budget: &Budget, ctx: &BuildContext<'_>) -> Result<Limit> {
        Ok(match budget {
            Budget::Episodes(n) => Limit::Episodes(*n),
            Budget::Steps(n) => Limit::Steps(*n),
            Budget::WallTime(s) => Limit::WallTime(*s),
            Budget::WallTimeOf(other) => {
                let path = ctx.artifacts.stage_dir(other)?.join("status.json");
                let text = std::fs::read_to_string(&path).with_context(|| {
                    format!(
                        "WallTimeOf(\"{other}\"): reading {} (has stage `{other}` completed?)",
                        path.display()
                    )
                })?;
                let status: StageStatus = serde_json::from_str(&text).with_context(|| {
                    format!("WallTimeOf(\"{other}\"): {} is damaged", path.display())
                })?;
                anyhow::ensure!(
                    status.wall_time_s > 0.0,
                    "WallTimeOf(\"{other}\"): stage `{other}` took no time ({})",
                    path.display()
                );
                tracing::info!(stage = %other, seconds = status.wall_time_s, "wall-time budget taken from an earlier stage");
                Limit::WallTime(status.wall_time_s)
            }
        })
    }

    /// The budget in its own unit, for a progress bar.
    pub(super) fn total(&self) -> (u64, &'static str) {
        match *self {
            Limit::Episodes(n) => (n, "episodes"),
            Limit::Steps(n) => (n, "steps"),
            Limit::WallTime(s) => (s.ceil() as u64, "s"),
        }
    }

    /// How far the stage is, in the budget's unit.
    pub(super) fn position(&self, episodes: u64, env_steps: u64, wall_time_s: f64) -> u64 {
        match self {
            Limit::Episodes(_) => episodes,
            Limit::Steps(_) => env_steps,
            Limit::WallTime(_) => wall_time_s as u64,
        }
    }

    /// `Some` once the budget is spent.
    pub(super) fn reached(&self, episodes: u64, env_steps: u64, wall_time_s: f64) -> Option<Stop> {
        match *self {
            Limit::Episodes(n) if episodes >= n => Some(Stop::Budget(format!("{n} episodes"))),
            Limit::Steps(n) if env_steps >= n => Some(Stop::Budget(format!("{n} env steps"))),
            Limit::WallTime(s) if wall_time_s >= s => {
                Some(Stop::Budget(format!("{s} s of wall time")))
            }
            _ => None,
        }
    }

    /// The training episodes left after `episodes` (unbounded unless the budget counts them).
    pub(super) fn episodes_left(&self, episodes: u64) -> u64 {
        match *self {
            Limit::Episodes(n) => n.saturating_sub(episodes),
            _ => u64::MAX,
        }
    }

    /// Under a step budget, the decisions left after `env_steps` (an episode is cut there).
    pub(super) fn steps_left(&self, env_steps: u64) -> Option<u64> {
        match *self {
            Limit::Steps(n) => Some(n.saturating_sub(env_steps)),
            _ => None,
        }
    }
}
