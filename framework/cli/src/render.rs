//! `rlrt render`: record episodes as an animated GIF — a random policy, or the agent a `Train`
//! stage of a run left in its checkpoint, acting greedily through that stage's view.

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use rlrt_core::context::{NoArtifacts, NoProgress};
use rlrt_core::{ActMode, Action, Agent, BuildContext, Obs, ObsData, Space};
use rlrt_host::runner::{Pipeline, RunArtifacts};
use rlrt_host::scenario::Stage;
use rlrt_host::{seed, session};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Which picture to record.
#[derive(Clone, Copy, ValueEnum)]
pub enum Picture {
    /// The env's human-sized frame (`render()`), e.g. 600×400 for CarRacing.
    Human,
    /// The observation the env returns (e.g. the 96×96 state).
    State,
}

/// Arguments of `rlrt render`.
#[derive(Args)]
#[command(
    after_help = "Examples:\n  rlrt render scenarios/dqn-quick.ron --out car.gif\n  rlrt render scenarios/lpsa-quick.ron --run runs/lpsa-quick-20261212-101500 --stage ground --out lpsa.gif"
)]
pub struct RenderArgs {
    /// The scenario whose env (and, with --run, whose trained stage) to render.
    scenario: PathBuf,
    /// The GIF file to write.
    #[arg(long)]
    out: PathBuf,
    /// Episodes to record (one after another in one GIF).
    #[arg(long, default_value_t = 1)]
    episodes: u64,
    /// Seed of the first episode (then +1, …).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// A run directory of this scenario: act with the agent of `--stage` from its checkpoint.
    #[arg(long, requires = "stage")]
    run: Option<PathBuf>,
    /// The `Train` stage whose agent acts (with --run).
    #[arg(long)]
    stage: Option<String>,
    /// What to draw.
    #[arg(long, value_enum, default_value_t = Picture::Human)]
    picture: Picture,
    /// Keep every n-th frame (smaller files).
    #[arg(long, default_value_t = 2)]
    every: usize,
    /// Stop an episode after this many steps.
    #[arg(long, default_value_t = 1000)]
    max_steps: u64,
}

/// An RGB frame: width, height, pixels.
type Frame = (u16, u16, Vec<u8>);

fn to_rgb(obs: &Obs) -> Result<Frame> {
    let ObsData::U8(px) = &obs.data else {
        bail!(
            "the env gives no picture to record: it draws no frame of its own (`render()` gives none) and its observations are numbers (f32, shape {:?}), not an image; rlrt render records envs with image observations or a `render()` frame, such as CarRacing",
            obs.shape
        )
    };
    match obs.shape.as_slice() {
        [h, w, 3] => Ok((*w as u16, *h as u16, px.clone())),
        [h, w] => Ok((
            *w as u16,
            *h as u16,
            px.iter().flat_map(|&g| [g, g, g]).collect(),
        )),
        other => bail!("cannot draw an observation of shape {other:?}"),
    }
}

/// `rlrt render`.
pub fn render(args: RenderArgs) -> Result<ExitCode> {
    check_args(&args)?;
    let s = session::open(&args.scenario, &[])?;
    let scenario = &s.scenario;
    let tmp = std::env::temp_dir();
    let mut frames: Vec<Frame> = Vec::new();
    let mut returns = Vec::new();
    let (mut pipeline, agent): (Pipeline, Option<Box<dyn Agent>>) = match (&args.run, &args.stage) {
        (Some(run), Some(stage)) => {
            let (pipeline, agent) = trained(scenario, run, stage)?;
            (pipeline, Some(agent))
        }
        _ => {
            let ctx = BuildContext {
                seed: args.seed,
                stage_dir: &tmp,
                artifacts: &NoArtifacts,
                progress: &NoProgress,
            };
            (Pipeline::build(&scenario.env, &[], &ctx)?, None)
        }
    };
    let n_actions = match pipeline.env.action_space() {
        Space::Discrete(n) => n,
        other => bail!("render supports discrete action spaces, the env has {other:?}"),
    };
    let mut actor = Actor {
        agent,
        n_actions,
        rng_state: args.seed.wrapping_add(0x9E37_79B9_7F4A_7C15),
    };
    for ep in 0..args.episodes {
        let (ret, t) = record_episode(&mut pipeline, &mut actor, &args, ep, &mut frames)?;
        returns.push(ret);
        tracing::info!("episode {ep}: return {ret:.1} over {t} steps");
    }
    write_gif(&args.out, &frames)?;
    println!(
        "wrote {} ({} frames, returns {})",
        args.out.display(),
        frames.len(),
        returns
            .iter()
            .map(|r| format!("{r:.1}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(ExitCode::SUCCESS)
}

/// The checks of `rlrt render`'s arguments that clap does not make.
fn check_args(args: &RenderArgs) -> Result<()> {
    anyhow::ensure!(
        args.out
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("gif")),
        "--out {}: rlrt render writes an animated GIF, so the file must end in `.gif`, e.g. --out {}",
        args.out.display(),
        args.out.with_extension("gif").display()
    );
    anyhow::ensure!(args.every >= 1, "--every must be at least 1");
    anyhow::ensure!(args.max_steps >= 1, "--max-steps must be at least 1");
    anyhow::ensure!(
        args.stage.is_none() || args.run.is_some(),
        "--stage needs --run: the run directory whose checkpoint of that stage acts"
    );
    Ok(())
}

/// The env seen through the view of `Train` stage `stage` of the run in `run`, and the agent
/// that stage left in its checkpoint.
fn trained(
    scenario: &rlrt_host::scenario::Scenario,
    run: &Path,
    stage: &str,
) -> Result<(Pipeline, Box<dyn Agent>)> {
    let artifacts = RunArtifacts::new(scenario, run, scenario.seed);
    let (index, train) = scenario
        .stages
        .iter()
        .enumerate()
        .find_map(|(i, st)| match st {
            Stage::Train(t) if t.name == *stage => Some((i, t)),
            _ => None,
        })
        .with_context(|| format!("the scenario has no Train stage named `{stage}`"))?;
    let dir = run.join(stage);
    let ctx = BuildContext {
        seed: scenario.stage_seed(scenario.seed, index),
        stage_dir: &dir,
        artifacts: &artifacts,
        progress: &NoProgress,
    };
    let pipeline = Pipeline::build(scenario.env_of(&train.env), &train.view, &ctx)?;
    let agent = rlrt_core::Artifacts::agent(&artifacts, stage)?;
    Ok((pipeline, agent))
}

/// What chooses the actions of the recorded episodes.
struct Actor {
    /// The trained agent, acting greedily; without one, actions are uniform random.
    agent: Option<Box<dyn Agent>>,
    /// The number of actions of the env.
    n_actions: usize,
    /// The state of the random actions' stream.
    rng_state: u64,
}

impl Actor {
    /// The action for `obs`.
    fn act(&mut self, obs: &Obs) -> Result<Action> {
        Ok(match self.agent.as_mut() {
            Some(a) => a.act(obs, ActMode::Greedy)?,
            None => {
                self.rng_state = seed::mix(self.rng_state);
                Action::Discrete((self.rng_state % self.n_actions as u64) as usize)
            }
        })
    }
}

/// Records episode `ep` (seed `args.seed + ep`) into `frames`, every `args.every`-th step;
/// gives its return and its number of steps.
fn record_episode(
    pipeline: &mut Pipeline,
    actor: &mut Actor,
    args: &RenderArgs,
    ep: u64,
    frames: &mut Vec<Frame>,
) -> Result<(f64, u64)> {
    let (mut raw, mut obs) = pipeline.reset(args.seed + ep)?;
    let (mut ret, mut t) = (0.0, 0u64);
    loop {
        if (t as usize).is_multiple_of(args.every) {
            let picture = match args.picture {
                Picture::Human => pipeline.env.render()?.unwrap_or_else(|| raw.clone()),
                Picture::State => raw.clone(),
            };
            frames.push(to_rgb(&picture)?);
        }
        let action = actor.act(&obs)?;
        let (step, next) = pipeline.step(&action)?;
        ret += step.reward;
        t += 1;
        (raw, obs) = (step.obs, next);
        if step.terminated || step.truncated || t >= args.max_steps {
            break;
        }
    }
    Ok((ret, t))
}

fn write_gif(path: &std::path::Path, frames: &[Frame]) -> Result<()> {
    let Some((w, h, _)) = frames.first() else {
        bail!("no frames to write")
    };
    let file =
        std::fs::File::create(path).with_context(|| format!("writing {}", path.display()))?;
    let mut enc = gif::Encoder::new(std::io::BufWriter::new(file), *w, *h, &[])?;
    enc.set_repeat(gif::Repeat::Infinite)?;
    for (fw, fh, rgb) in frames {
        let mut frame = gif::Frame::from_rgb_speed(*fw, *fh, rgb, 30);
        frame.delay = 4; // 1/25 s
        enc.write_frame(&frame)?;
    }
    Ok(())
}
