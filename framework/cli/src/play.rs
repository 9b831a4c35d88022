//! `rlrt play`: step an env through fixed actions and print what happened, as JSON.

use anyhow::{bail, Context, Result};
use clap::Args;
use rlrt_core::component::with_registry;
use rlrt_core::{Action, BuildContext, Component, EnvConfig, Registry, Space};
use rlrt_host::{loader, scenario, session};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `rlrt play`.
#[derive(Args)]
#[command(
    after_help = "Examples:\n  rlrt play 'CartPole()' --seed 0 --actions 1,0,1,1\n  rlrt play 'CarRacing(actions: Gymnasium5, variant: Gymnasium)' --seed 3 --actions 3,3,3,3 --obs-out last.png"
)]
pub struct PlayArgs {
    /// The env: a component in RON (`'CartPole(max_steps: 100)'`) from any plugin on the search
    /// path, or a scenario file (its `env` is used).
    env: String,
    /// Seed for `reset`.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Actions, comma-separated indices for discrete spaces (`3,3,1`); for continuous spaces
    /// vectors separated by `;` (`0,1,0;0.5,1,0`).
    #[arg(long, default_value = "", allow_hyphen_values = true)]
    actions: String,
    /// Write the final observation to FILE.npy or FILE.png.
    #[arg(long, value_name = "FILE")]
    obs_out: Option<PathBuf>,
    /// Keep stepping after the episode ends (reset and continue) instead of stopping.
    #[arg(long)]
    continue_after_done: bool,
}

fn parse_actions(text: &str, space: &Space) -> Result<Vec<Action>> {
    let text = text.trim();
    if text.is_empty() {
        return Ok(Vec::new());
    }
    match space {
        Space::Discrete(n) => text
            .split(',')
            .map(|t| {
                let i: usize = t
                    .trim()
                    .parse()
                    .with_context(|| format!("action `{t}` is not an index"))?;
                anyhow::ensure!(
                    i < *n,
                    "action {i} out of range: the env has {n} actions (0..{})",
                    n - 1
                );
                Ok(Action::Discrete(i))
            })
            .collect(),
        Space::Box { shape, .. } => {
            let dim: usize = shape.iter().product();
            text.split(';')
                .map(|v| {
                    let xs: Vec<f32> = v
                        .split(',')
                        .map(|x| x.trim().parse::<f32>())
                        .collect::<Result<_, _>>()
                        .with_context(|| format!("action `{v}` is not a list of numbers"))?;
                    anyhow::ensure!(
                        xs.len() == dim,
                        "action `{v}` has {} values, the env takes {dim}",
                        xs.len()
                    );
                    Ok(Action::Continuous(xs))
                })
                .collect()
        }
    }
}

/// Every plugin on the search path, loaded into one registry (broken ones are reported and skipped).
pub fn registry_with_all_plugins() -> Registry {
    let mut registry = session::builtin_registry();
    for (name, _) in loader::discover(&loader::search_path(&[])) {
        // Tries every copy of the plugin on the path, so a stale one does not hide a good one.
        if let Err(e) = session::load_plugins(std::slice::from_ref(&name), &[], &mut registry) {
            tracing::warn!("skipping plugin {name}: {e}");
        }
    }
    registry
}

fn env_config(spec: &str) -> Result<(Box<dyn EnvConfig>, String)> {
    let as_file = Path::new(spec);
    if as_file.is_file() {
        let s = session::open(as_file, &[])?;
        return Ok((s.scenario.env.config, spec.to_string()));
    }
    let registry = registry_with_all_plugins();
    let c: Component<dyn EnvConfig> = with_registry(&registry, || {
        scenario::ron_options().from_str(spec)
    })
    .map_err(|e| rlrt_host::error::ScenarioError::from_ron(Path::new("<env argument>"), spec, e))?;
    let text = scenario::to_ron(&c)
        .map(|t| {
            let one_line: Vec<&str> = t
                .lines()
                .filter(|l| !l.starts_with("#!"))
                .map(str::trim)
                .collect();
            one_line.join(" ").replace("( ", "(").replace(", )", ")")
        })
        .unwrap_or_else(|_| spec.to_string());
    Ok((c.config, text))
}

/// `rlrt play`.
pub fn play(args: PlayArgs) -> Result<ExitCode> {
    let (config, resolved) = env_config(&args.env)?;
    let tmp = std::env::temp_dir();
    let ctx = BuildContext {
        seed: args.seed,
        stage_dir: &tmp,
        artifacts: &rlrt_core::context::NoArtifacts,
        progress: &rlrt_core::context::NoProgress,
    };
    let mut env = config.build(&ctx)?;
    let actions = parse_actions(&args.actions, &env.action_space())?;
    let (mut obs, mut info) = env.reset(Some(args.seed))?;
    let (mut ret, mut len, mut episodes) = (0.0, 0u64, 0u64);
    let (mut terminated, mut truncated) = (false, false);
    for a in &actions {
        if terminated || truncated {
            if !args.continue_after_done {
                break;
            }
            episodes += 1;
            env.reset(None)?;
        }
        let step = env.step(a)?;
        ret += step.reward;
        len += 1;
        (obs, info, terminated, truncated) = (step.obs, step.info, step.terminated, step.truncated);
    }
    if len < actions.len() as u64 && !args.continue_after_done {
        tracing::warn!(
            "the episode ended after {len} of {} actions; the rest were not applied",
            actions.len()
        );
    }
    if let Some(path) = &args.obs_out {
        crate::image_out::write(&obs, path)?;
    }
    let summary = serde_json::json!({
        "env": resolved,
        "seed": args.seed,
        "return": ret,
        "length": len,
        "episodes_ended": episodes + (terminated || truncated) as u64,
        "terminated": terminated,
        "truncated": truncated,
        "observation_shape": obs.shape,
        "info": info,
    });
    println!("{}", serde_json::to_string_pretty(&summary)?);
    if actions.is_empty() && args.actions.trim().is_empty() {
        bail!("no actions given: pass --actions, e.g. --actions 0,1,1");
    }
    Ok(ExitCode::SUCCESS)
}
