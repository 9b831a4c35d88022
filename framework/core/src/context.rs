//! What the runner hands to a component when it builds one.

use crate::abstraction::Abstraction;
use crate::agent::Agent;
use crate::space::Space;
use crate::Result;
use std::path::{Path, PathBuf};

/// Access to the outputs of earlier stages of the same run, by stage name.
pub trait Artifacts: Sync {
    /// The directory of an earlier stage (`runs/<run>/<stage>/`).
    fn stage_dir(&self, stage: &str) -> Result<PathBuf>;
    /// The abstraction fitted by an earlier `Fit` stage.
    fn abstraction(&self, stage: &str) -> Result<Box<dyn Abstraction>>;
    /// The agent trained by an earlier `Train` stage, restored from its final checkpoint.
    fn agent(&self, stage: &str) -> Result<Box<dyn Agent>>;
}

/// Reports progress of long work (a progress bar in the CLI).
pub trait Progress: Sync {
    /// Sets how much of it is done.
    fn set_position(&self, pos: u64);
    /// Shows a short status message (e.g. the latest loss).
    fn set_message(&self, msg: &str);
}

/// A [`Progress`] that shows nothing.
pub struct NoProgress;

impl Progress for NoProgress {
    fn set_position(&self, _pos: u64) {}
    fn set_message(&self, _msg: &str) {}
}

/// Artifacts of a run that has no earlier stages.
pub struct NoArtifacts;

impl Artifacts for NoArtifacts {
    fn stage_dir(&self, stage: &str) -> Result<PathBuf> {
        anyhow::bail!("no stage named `{stage}` ran before this one")
    }
    fn abstraction(&self, stage: &str) -> Result<Box<dyn Abstraction>> {
        anyhow::bail!("no stage named `{stage}` ran before this one")
    }
    fn agent(&self, stage: &str) -> Result<Box<dyn Agent>> {
        anyhow::bail!("no stage named `{stage}` ran before this one")
    }
}

/// Context for building any component.
#[derive(Clone, Copy)]
pub struct BuildContext<'a> {
    /// The seed for this component's random stream (derived from the run seed and stage).
    pub seed: u64,
    /// Where the component may write files (the stage's directory of the run).
    pub stage_dir: &'a Path,
    /// Earlier stages' outputs.
    pub artifacts: &'a dyn Artifacts,
    /// Progress reporting for long work.
    pub progress: &'a dyn Progress,
}

/// Context for building an agent.
#[derive(Clone, Copy)]
pub struct AgentContext<'a> {
    /// The observations the agent will see (after the stage's view).
    pub observation_space: &'a Space,
    /// The actions it may take.
    pub action_space: &'a Space,
    /// Common context.
    pub build: BuildContext<'a>,
}

/// Context for building a shaper.
#[derive(Clone, Copy)]
pub struct ShaperContext<'a> {
    /// The env's own observation space (shapers see observations before the agent's view).
    pub observation_space: &'a Space,
    /// The discount of the agent being shaped, when it has one (a potential-based shaper must use it).
    pub agent_gamma: Option<f64>,
    /// Common context.
    pub build: BuildContext<'a>,
}

/// Context for fitting an abstraction.
#[derive(Clone, Copy)]
pub struct FitContext<'a> {
    /// The dataset file written by a `Collect` stage.
    pub dataset: &'a Path,
    /// Common context; the fitted model is written into `build.stage_dir`.
    pub build: BuildContext<'a>,
}
