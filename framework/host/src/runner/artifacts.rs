//! Earlier stages' outputs, as later stages of the same repetition ask for them.

use super::pipeline::{build_agent, Pipeline};
use crate::scenario::{Scenario, Stage};
use anyhow::{bail, Context, Result};
use rlrt_core::context::NoProgress;
use rlrt_core::{Agent, Artifacts, BuildContext};
use std::path::{Path, PathBuf};

/// Earlier stages' outputs of one repetition.
pub struct RunArtifacts<'a> {
    scenario: &'a Scenario,
    dir: PathBuf,
    seed: u64,
}

impl<'a> RunArtifacts<'a> {
    /// The stages of the repetition of `scenario` seeded `seed` that ran into `dir`.
    pub fn new(scenario: &'a Scenario, dir: &Path, seed: u64) -> Self {
        RunArtifacts {
            scenario,
            dir: dir.to_path_buf(),
            seed,
        }
    }

    fn stage(&self, name: &str) -> Result<(usize, &Stage)> {
        self.scenario
            .stages
            .iter()
            .enumerate()
            .find(|(_, s)| s.name() == name)
            .with_context(|| format!("no stage named `{name}` in this scenario"))
    }

    /// The build context of stage `index`, whose directory is `dir`.
    fn context<'c>(&'c self, index: usize, dir: &'c Path) -> BuildContext<'c> {
        BuildContext {
            seed: self.scenario.stage_seed(self.seed, index),
            stage_dir: dir,
            artifacts: self,
            progress: &NoProgress,
        }
    }
}

impl Artifacts for RunArtifacts<'_> {
    fn stage_dir(&self, stage: &str) -> Result<PathBuf> {
        self.stage(stage)?;
        Ok(self.dir.join(stage))
    }

    fn abstraction(&self, stage: &str) -> Result<Box<dyn rlrt_core::Abstraction>> {
        let (index, Stage::Fit(fit)) = self.stage(stage)? else {
            bail!("stage `{stage}` is not a `Fit` stage")
        };
        let dir = self.dir.join(stage);
        let ctx = self.context(index, &dir);
        fit.model
            .load(&dir, &ctx)
            .with_context(|| format!("loading the abstraction fitted by stage `{stage}`"))
    }

    fn agent(&self, stage: &str) -> Result<Box<dyn Agent>> {
        let (index, Stage::Train(t)) = self.stage(stage)? else {
            bail!("stage `{stage}` is not a `Train` stage")
        };
        let dir = self.dir.join(stage);
        let ctx = self.context(index, &dir);
        let pipeline = Pipeline::build(self.scenario.env_of(&t.env), &t.view, &ctx)?;
        let mut agent = build_agent(t, &pipeline, &ctx)?;
        let ckpt = dir.join("checkpoint").join("agent");
        anyhow::ensure!(
            ckpt.exists(),
            "stage `{stage}` has no checkpoint at {}: run it first",
            ckpt.display()
        );
        agent.load(&ckpt).with_context(|| {
            format!(
                "loading the agent of stage `{stage}` from {}",
                ckpt.display()
            )
        })?;
        Ok(agent)
    }
}
