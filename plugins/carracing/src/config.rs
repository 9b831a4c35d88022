//! The scenario configuration of the CarRacing environment.

use crate::actions::ActionSet;
use rlrt_core::Validate;
use serde::{Deserialize, Serialize};

/// Episode rules (`variant:` in a scenario).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Variant {
    /// Exactly CarRacing-v3: −0.1 per step, +1000/N per new tile, the episode ends when every
    /// tile was visited or the hull leaves the ±333 m playfield (reward −100 for that step).
    #[default]
    Gymnasium,
    /// The paper's base variant: Gymnasium's rules, and the episode also ends when the car
    /// leaves the track — no wheel touches any tile — with reward `off_track_reward` for that step.
    Paper,
    /// The paper's modified variant: leaving the track does not end the episode, but after
    /// `no_progress_steps` steps without a new tile every step is penalised with
    /// `no_progress_reward` until a new tile is reached. Leaving the playfield still ends the
    /// episode with −100 (the penalty does not replace it), unless `playfield_ends_episode` is
    /// `false`.
    NoTermination,
}

/// `CarRacing(...)` in a scenario. Every field has a default; unknown fields are errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CarRacingConfig {
    /// Episode rules. Default `Gymnasium`.
    pub variant: Variant,
    /// Action set. Default `Continuous`.
    pub actions: ActionSet,
    /// Truncate after this many steps (Gymnasium registers CarRacing-v3 with 1000); `None` never.
    pub max_episode_steps: Option<u32>,
    /// Gymnasium's `lap_complete_percent` (0.95). Kept for fidelity: in v3 it has no effect,
    /// because tile 0 is already visited during reset.
    pub lap_complete_percent: f64,
    /// `Paper` variant: the reward of the step on which the car leaves the track. Default −100
    /// (the same as leaving the playfield).
    pub off_track_reward: f64,
    /// Leaving the ±333 m playfield ends the episode with reward −100 (Gymnasium's rule, in
    /// every variant). Default `true`. `false` is the paper's reading of its `NoTermination`
    /// variant ("until either 1000 time steps have elapsed or the agent completes the track"):
    /// the car drives on over grass and only the time limit or a complete lap ends the episode.
    pub playfield_ends_episode: bool,
    /// `NoTermination` variant: steps without a new tile before the penalty starts. Default 36
    /// (the paper's 12 actions at action repeat 3).
    pub no_progress_steps: u32,
    /// `NoTermination` variant: the penalty per step. Default −1.
    pub no_progress_reward: f64,
    /// `NoTermination` variant: the penalty replaces the step's reward (`true`, default) or is
    /// added to it (`false`). The paper is ambiguous.
    pub no_progress_replaces: bool,
    /// Samples per output pixel along each axis for the 96×96 state (1–8). Default 4.
    pub supersample: usize,
    /// Samples per output pixel along each axis for the 600×400 `render()` frame. Default 2.
    pub render_supersample: usize,
    /// Also draw Gymnasium's anti-aliased polygon outlines (`gfxdraw.aapolygon`): closer
    /// frames, slower steps (see the book). Default `false`.
    pub outlines: bool,
}

impl Default for CarRacingConfig {
    fn default() -> Self {
        CarRacingConfig {
            variant: Variant::Gymnasium,
            actions: ActionSet::Continuous,
            max_episode_steps: Some(1000),
            lap_complete_percent: 0.95,
            off_track_reward: -100.0,
            playfield_ends_episode: true,
            no_progress_steps: 36,
            no_progress_reward: -1.0,
            no_progress_replaces: true,
            supersample: 4,
            render_supersample: 2,
            outlines: false,
        }
    }
}

impl Validate for CarRacingConfig {
    fn validate(&self) -> Result<(), String> {
        if !(1..=8).contains(&self.supersample) {
            return Err(format!(
                "supersample must be in 1..=8, got {}",
                self.supersample
            ));
        }
        if !(1..=8).contains(&self.render_supersample) {
            return Err(format!(
                "render_supersample must be in 1..=8, got {}",
                self.render_supersample
            ));
        }
        if let Some(t) = self.actions.table() {
            if t.is_empty() {
                return Err("actions: Custom needs at least one action".into());
            }
            if t.iter().flatten().any(|v| !v.is_finite()) {
                return Err("actions: Custom values must be finite".into());
            }
        }
        if !self.lap_complete_percent.is_finite() {
            return Err("lap_complete_percent must be finite".into());
        }
        if self.max_episode_steps == Some(0) {
            return Err("max_episode_steps must be at least 1 (or None for no limit)".into());
        }
        Ok(())
    }
}
