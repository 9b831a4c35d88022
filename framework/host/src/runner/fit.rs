//! `Fit` stages: a model (e.g. a VAE) fitted to a Collect stage's dataset.

use super::{RunOptions, StageStatus};
use crate::scenario::FitStage;
use anyhow::{Context, Result};
use rlrt_core::{BuildContext, FitContext};
use std::time::Instant;

/// Fits `f.model` to the frames of stage `f.data`; the model writes its files into the stage's
/// directory.
pub(super) fn fit(
    f: &FitStage,
    ctx: &BuildContext<'_>,
    opts: &RunOptions<'_>,
) -> Result<StageStatus> {
    let data = ctx.artifacts.stage_dir(&f.data)?.join("frames.rlds");
    anyhow::ensure!(
        data.exists(),
        "stage `{}`: no dataset at {} (is `{}` a Collect stage?)",
        f.name,
        data.display(),
        f.data
    );
    opts.events.stage_started(&f.name, "fit", None, "batches");
    let started = Instant::now();
    f.model
        .fit(&FitContext {
            dataset: &data,
            build: *ctx,
        })
        .with_context(|| format!("fitting `{}` in stage `{}`", f.model.name, f.name))?;
    Ok(StageStatus {
        stage: f.name.clone(),
        completed: true,
        stopped: "fitted".into(),
        episodes: 0,
        env_steps: 0,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}
