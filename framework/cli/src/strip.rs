//! The shaping strip of a shaped `Train` stage: one greedy episode of its trained agent, with
//! the stage's shaper computing `F` at every step, drawn by [`rlrt_report::strip`].
//!
//! The shaper's potential of the first state is `Φ(s₀)` ([`rlrt_core::Shaper::potential`]);
//! every later one follows from `F = γ·Φ(s') − Φ(s)`, so the strip shows exactly the potentials
//! the shaper used, and `V = Φ / ω` is read from the `Lpsa` shaper's `omega` when it has one.

use anyhow::{bail, Context, Result};
use rlrt_core::context::NoProgress;
use rlrt_core::{ActMode, BuildContext, Obs, ObsData, ShapeInput, ShaperContext};
use rlrt_host::runner::{Pipeline, RunArtifacts};
use rlrt_host::scenario::Stage;
use rlrt_host::{scenario, session};
use rlrt_report::strip::{shaping_strip, StripFrame};
use std::path::Path;

/// Frames shown in a strip.
const FRAMES: usize = 8;

/// Runs one greedy episode (reset seed `episode_seed`) of stage `stage` of the repetition in
/// `rep_dir` (seed `rep_seed`) of the run in `run_dir`, and draws its strip into `out`.
pub fn write(
    run_dir: &Path,
    rep_dir: &Path,
    rep_seed: u64,
    stage: &str,
    episode_seed: u64,
    out: &Path,
) -> Result<()> {
    let run_ron = run_dir.join("run.ron");
    let text = std::fs::read_to_string(&run_ron)
        .with_context(|| format!("reading {}", run_ron.display()))?;
    let s = session::open_text(&run_ron, text)?;
    let scenario = &s.scenario;
    let (index, train) = scenario
        .stages
        .iter()
        .enumerate()
        .find_map(|(i, st)| match st {
            Stage::Train(t) if t.name == stage => Some((i, t)),
            _ => None,
        })
        .with_context(|| format!("{} has no Train stage `{stage}`", run_ron.display()))?;
    let Some(shaper_config) = &train.shaper else {
        bail!("stage `{stage}` has no shaper")
    };
    let artifacts = RunArtifacts::new(scenario, rep_dir, rep_seed);
    // The shaper writes its own log (shaping.csv) into its stage directory: give it a scratch one.
    let scratch = tempfile::tempdir()?;
    let ctx = BuildContext {
        seed: scenario.stage_seed(rep_seed, index),
        stage_dir: scratch.path(),
        artifacts: &artifacts,
        progress: &NoProgress,
    };
    let mut pipeline = Pipeline::build(scenario.env_of(&train.env), &train.view, &ctx)?;
    let mut agent = rlrt_core::Artifacts::agent(&artifacts, stage)?;
    let gamma = train
        .agent
        .gamma()
        .context("the shaped agent has no discount factor")?;
    let mut shaper = shaper_config.build(&ShaperContext {
        observation_space: &pipeline.env_space,
        agent_gamma: Some(gamma),
        build: ctx,
    })?;
    let omega = omega(&scenario::to_ron(shaper_config)?).unwrap_or(1.0);

    let (mut raw, mut obs) = pipeline.reset(episode_seed)?;
    agent.begin_eval_episode(&obs)?;
    shaper.begin_episode(&raw)?;
    let mut phi = shaper
        .potential(&raw)?
        .context("the shaper gives no potential Φ(s)")?;
    let (mut pictures, mut values, mut shaping) = (vec![raw.clone()], vec![phi / omega], vec![]);
    loop {
        let action = agent.act(&obs, ActMode::Greedy)?;
        let (step, next) = pipeline.step(&action)?;
        let f = shaper.shape(&ShapeInput::of(&raw, &action, &step))?;
        shaping.push(f);
        if step.terminated || step.truncated {
            break;
        }
        phi = (f + phi) / gamma;
        values.push(phi / omega);
        pictures.push(step.obs.clone());
        (raw, obs) = (step.obs, next);
    }
    let n = pictures.len();
    let picks: Vec<usize> = (0..FRAMES.min(n))
        .map(|i| i * (n - 1) / (FRAMES.min(n) - 1).max(1))
        .collect();
    let frames = picks
        .iter()
        .map(|&t| strip_frame(&pictures[t], t))
        .collect::<Result<Vec<_>>>()?;
    shaping_strip(
        out,
        &format!(
            "{stage}: V(Z(s)) and F along one greedy episode ({} steps, reset seed {episode_seed})",
            shaping.len()
        ),
        &frames,
        &values,
        &shaping,
    )
}

/// `omega: x` of a shaper's RON, if it has one.
fn omega(ron: &str) -> Option<f64> {
    ron.lines().find_map(|l| {
        let (k, v) = l.trim().trim_end_matches(',').split_once(':')?;
        (k.trim() == "omega")
            .then(|| v.trim().parse::<f64>().ok())
            .flatten()
            .filter(|w| *w != 0.0)
    })
}

fn strip_frame(obs: &Obs, step: usize) -> Result<StripFrame> {
    let ObsData::U8(px) = &obs.data else {
        bail!("the env's observations are not images")
    };
    let (h, w, rgb) = match obs.shape.as_slice() {
        [h, w, 3] => (*h, *w, px.clone()),
        [h, w] => (*h, *w, px.iter().flat_map(|&g| [g, g, g]).collect()),
        other => bail!("cannot draw an observation of shape {other:?}"),
    };
    Ok(StripFrame {
        step,
        width: w as u32,
        height: h as u32,
        rgb,
    })
}
