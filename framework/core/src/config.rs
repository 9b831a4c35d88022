//! The config traits a plugin implements for each kind of component.
//!
//! A config is a `serde` struct parsed from the scenario (`CartPole(max_steps: 500)`), written back
//! into `run.ron` with every default filled in, and asked to build the component.

use crate::abstraction::Abstraction;
use crate::agent::Agent;
use crate::context::{AgentContext, BuildContext, FitContext, ShaperContext};
use crate::env::Env;
use crate::shaper::Shaper;
use crate::wrappers::ObservationTransform;
use crate::Result;
use std::path::Path;

/// Checks a config's values after parsing (e.g. `gamma` in `[0, 1]`); the message becomes a
/// scenario error at the component's position.
pub trait Validate {
    /// `Err(message)` when a value is out of range.
    fn validate(&self) -> std::result::Result<(), String> {
        Ok(())
    }
    /// The stages of the same scenario this config names (`Lpsa(values: "abstract")`): each must
    /// be an earlier stage of the given kind, which `rlrt check` verifies before anything runs.
    fn stage_refs(&self) -> Vec<StageRef> {
        Vec::new()
    }
}

/// The kinds of scenario stage a config can refer to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StageKind {
    /// `Train(...)`: a trained agent.
    Train,
    /// `Collect(...)`: a dataset.
    Collect,
    /// `Fit(...)`: a fitted abstraction.
    Fit,
}

impl StageKind {
    /// The stage's name in scenarios (`Train`, `Collect`, `Fit`).
    pub fn label(self) -> &'static str {
        match self {
            StageKind::Train => "Train",
            StageKind::Collect => "Collect",
            StageKind::Fit => "Fit",
        }
    }
}

/// A reference from a config to another stage of the scenario.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StageRef {
    /// The config field that holds it (`values`), for messages.
    pub field: &'static str,
    /// The stage named.
    pub stage: String,
    /// The kind of stage it must be.
    pub kind: StageKind,
}

impl StageRef {
    /// A reference in `field` to the stage `stage` of kind `kind`.
    pub fn new(field: &'static str, stage: &str, kind: StageKind) -> StageRef {
        StageRef {
            field,
            stage: stage.to_string(),
            kind,
        }
    }
}

/// Configuration of an environment.
pub trait EnvConfig: erased_serde::Serialize + Validate + Send + Sync {
    /// Creates the environment.
    fn build(&self, ctx: &BuildContext<'_>) -> Result<Box<dyn Env>>;
}

/// Configuration of an env wrapper.
pub trait WrapperConfig: erased_serde::Serialize + Validate + Send + Sync {
    /// Wraps `env`.
    fn wrap(&self, env: Box<dyn Env>, ctx: &BuildContext<'_>) -> Result<Box<dyn Env>>;
    /// The wrapper as a pure observation transform, when it is one (usable in a shaper's view).
    fn transform(&self, _ctx: &BuildContext<'_>) -> Result<Option<Box<dyn ObservationTransform>>> {
        Ok(None)
    }
}

/// Configuration of an agent.
pub trait AgentConfig: erased_serde::Serialize + Validate + Send + Sync {
    /// Creates a fresh agent.
    fn build(&self, ctx: &AgentContext<'_>) -> Result<Box<dyn Agent>>;
    /// The agent's discount factor, if it has one.
    fn gamma(&self) -> Option<f64> {
        None
    }
}

/// Configuration of a reward shaper.
pub trait ShaperConfig: erased_serde::Serialize + Validate + Send + Sync {
    /// Creates the shaper.
    fn build(&self, ctx: &ShaperContext<'_>) -> Result<Box<dyn Shaper>>;
}

/// Configuration of a state abstraction: how to fit it on a dataset, and how to load the result.
pub trait AbstractionConfig: erased_serde::Serialize + Validate + Send + Sync {
    /// Trains the abstraction on `ctx.dataset`, writing it into `ctx.build.stage_dir`.
    fn fit(&self, ctx: &FitContext<'_>) -> Result<()>;
    /// Loads a fitted abstraction from the directory `fit` wrote.
    fn load(&self, dir: &Path, ctx: &BuildContext<'_>) -> Result<Box<dyn Abstraction>>;
}
