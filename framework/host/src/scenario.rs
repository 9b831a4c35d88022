//! Scenarios: RON files that list plugins and compose their components into stages.
//!
//! Parsing takes two passes: [`Header`] reads only `plugins` (and `plugin_paths`) so the host can
//! load them; then the whole [`Scenario`] is parsed with the filled registry active, so
//! `env: CartPole(max_steps: 200)` resolves to the plugin's config type. Errors carry
//! `file:line:col`.

mod check;

use crate::error::ScenarioError;
use rlrt_core::component::with_registry;
use rlrt_core::{
    AbstractionConfig, AgentConfig, Component, EnvConfig, Registry, ShaperConfig, StageKind,
    WrapperConfig,
};
use ron::extensions::Extensions;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The RON dialect of scenarios: `Name(field: ...)` for newtype variants, and `Some` implied.
pub fn ron_options() -> ron::Options {
    ron::Options::default()
        .with_default_extension(Extensions::UNWRAP_VARIANT_NEWTYPES | Extensions::IMPLICIT_SOME)
}

/// What pass 1 reads: which plugins to load.
#[derive(Debug, Clone, Deserialize)]
#[serde(rename = "Scenario")]
pub struct Header {
    /// Plugin names (`"cartpole"` finds `librlrt_cartpole.so` or `libcartpole.so`) or paths to
    /// library files.
    pub plugins: Vec<String>,
    /// Extra directories to search for plugins, relative to the scenario file.
    #[serde(default)]
    pub plugin_paths: Vec<String>,
}

/// A whole scenario.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A name for run directories (defaults to the file name).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Plugins to load (see [`Header`]).
    pub plugins: Vec<String>,
    /// Extra plugin directories, relative to the scenario file.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub plugin_paths: Vec<String>,
    /// The run's seed: every random stream of the run derives from it.
    #[serde(default)]
    pub seed: u64,
    /// Independent repetitions (seeds `seed`, `seed + 1`, …), run in parallel.
    #[serde(default = "one")]
    pub repetitions: u64,
    /// The environment all stages act in.
    pub env: Component<dyn EnvConfig>,
    /// The pipeline, run in order.
    pub stages: Vec<Stage>,
}

fn one() -> u64 {
    1
}

/// One step of a scenario's pipeline.
#[derive(Debug, Serialize, Deserialize)]
pub enum Stage {
    /// Train an agent in the env (seen through `view`), optionally with a shaper.
    Train(TrainStage),
    /// Record observations of a policy into a dataset.
    Collect(CollectStage),
    /// Fit an abstraction on a dataset.
    Fit(FitStage),
}

impl Stage {
    /// The stage's kind.
    pub fn kind(&self) -> StageKind {
        match self {
            Stage::Train(_) => StageKind::Train,
            Stage::Collect(_) => StageKind::Collect,
            Stage::Fit(_) => StageKind::Fit,
        }
    }

    /// The stage whose random streams this stage draws (`seed_from`), if not its own.
    pub fn seed_from(&self) -> Option<&str> {
        match self {
            Stage::Train(s) => s.seed_from.as_deref(),
            Stage::Collect(s) => s.seed_from.as_deref(),
            Stage::Fit(s) => s.seed_from.as_deref(),
        }
    }

    /// Whether the stage is computed once for all repetitions (`shared: true`).
    pub fn shared(&self) -> bool {
        match self {
            Stage::Train(s) => s.shared,
            Stage::Collect(s) => s.shared,
            Stage::Fit(s) => s.shared,
        }
    }

    /// The stage's name (its directory in the run).
    pub fn name(&self) -> &str {
        match self {
            Stage::Train(s) => &s.name,
            Stage::Collect(s) => &s.name,
            Stage::Fit(s) => &s.name,
        }
    }
}

/// When a training stage stops.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Budget {
    /// After this many training episodes.
    Episodes(u64),
    /// After this many env steps (agent decisions); the running episode is cut short.
    Steps(u64),
    /// After this many seconds of wall time (checked between episodes).
    WallTime(f64),
    /// After the wall time an earlier `Train` stage of the same repetition took (its
    /// `status.json`): the paper caps World Models at the time the other agents used.
    WallTimeOf(String),
}

/// Periodic greedy evaluation on fixed seeds.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Eval {
    /// Evaluate after every this many training episodes (0: only at the end).
    pub every_episodes: u64,
    /// Evaluation episodes per evaluation.
    pub episodes: u64,
    /// Seed of the first evaluation episode (then `+1`, …); the same for every agent and repetition.
    pub first_seed: u64,
}

impl Default for Eval {
    fn default() -> Self {
        Eval {
            every_episodes: 0,
            episodes: 10,
            first_seed: 1_000_000,
        }
    }
}

/// `Train(...)`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainStage {
    /// Stage name.
    pub name: String,
    /// Draw the random streams of the named stage instead of this stage's own: network
    /// initialisation, warm-up and exploration draws, replay samples and episode seeds (tracks)
    /// then equal that stage's, so two arms differ only by their settings (common random
    /// numbers). `Train(name: "dqn", seed_from: "lpsa", ...)` pairs an unshaped DQN with the
    /// shaped one. Default: none (the stage's own stream, derived from its index).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed_from: Option<String>,
    /// Compute this stage once for every repetition: it is seeded from the scenario's `seed`,
    /// not the repetition's, so all repetitions build the same stage and the artifact cache
    /// builds it once. Only stages that read nothing but other shared stages may be shared
    /// (e.g. `frames`, `vae`, `abstract`: one abstraction for all seeds; results are then
    /// conditional on it). Default `false`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub shared: bool,
    /// This stage's own env, in place of the scenario's (e.g. World Models without the early
    /// termination the other agents have).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub env: Option<Component<dyn EnvConfig>>,
    /// Wrappers between the env and the agent, outermost last (`[ActionRepeat(3), Grayscale(), FrameStack(4)]`).
    /// Wrappers up to the last one that changes the dynamics (e.g. `ActionRepeat`) are shared with
    /// the shaper; pure observation transforms after it are the agent's own view.
    #[serde(default)]
    pub view: Vec<Component<dyn WrapperConfig>>,
    /// The agent.
    pub agent: Component<dyn AgentConfig>,
    /// An optional reward shaper.
    #[serde(default)]
    pub shaper: Option<Component<dyn ShaperConfig>>,
    /// When to stop.
    pub budget: Budget,
    /// Greedy evaluation.
    #[serde(default)]
    pub eval: Option<Eval>,
    /// Save a checkpoint every this many episodes (0: only at the end).
    #[serde(default = "default_checkpoint_every")]
    pub checkpoint_every: u64,
}

fn default_checkpoint_every() -> u64 {
    50
}

/// The policy of a `Collect` stage.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum CollectPolicy {
    /// Uniform random actions.
    Random,
    /// Random actions held for a random number of steps (mean `mean_hold`).
    Sticky {
        /// Mean number of steps an action is held.
        mean_hold: f64,
    },
}

/// `Collect(...)`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollectStage {
    /// Stage name.
    pub name: String,
    /// Draw the random streams of the named stage instead of this stage's own: network
    /// initialisation, warm-up and exploration draws, replay samples and episode seeds (tracks)
    /// then equal that stage's, so two arms differ only by their settings (common random
    /// numbers). `Train(name: "dqn", seed_from: "lpsa", ...)` pairs an unshaped DQN with the
    /// shaped one. Default: none (the stage's own stream, derived from its index).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed_from: Option<String>,
    /// Compute this stage once for every repetition: it is seeded from the scenario's `seed`,
    /// not the repetition's, so all repetitions build the same stage and the artifact cache
    /// builds it once. Only stages that read nothing but other shared stages may be shared
    /// (e.g. `frames`, `vae`, `abstract`: one abstraction for all seeds; results are then
    /// conditional on it). Default `false`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub shared: bool,
    /// This stage's own env, in place of the scenario's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub env: Option<Component<dyn EnvConfig>>,
    /// How actions are chosen.
    #[serde(default = "random_policy")]
    pub policy: CollectPolicy,
    /// Number of env steps to record.
    pub steps: u64,
    /// Wrappers applied before recording (e.g. `[Resize(64, 64)]`).
    #[serde(default)]
    pub view: Vec<Component<dyn WrapperConfig>>,
    /// Also write `steps.rlds`: per frame the action, the reward that followed and whether the
    /// episode ended after it (sequence models such as World Models' MDN-RNN need it).
    #[serde(default)]
    pub sequences: bool,
    /// Worker threads that record episodes concurrently, each with its own env. Episode `i` is
    /// reset with the seed of index `i` and draws its actions from a stream of its own, and the
    /// episodes are written in index order, so the dataset is the same for every count.
    /// Default `None`: the run's threads (`RLRT_THREADS`, else one per core); `1` records one
    /// episode at a time in the runner's thread.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub workers: Option<usize>,
}

fn random_policy() -> CollectPolicy {
    CollectPolicy::Random
}

/// `Fit(...)`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitStage {
    /// Stage name.
    pub name: String,
    /// Draw the random streams of the named stage instead of this stage's own: network
    /// initialisation, warm-up and exploration draws, replay samples and episode seeds (tracks)
    /// then equal that stage's, so two arms differ only by their settings (common random
    /// numbers). `Train(name: "dqn", seed_from: "lpsa", ...)` pairs an unshaped DQN with the
    /// shaped one. Default: none (the stage's own stream, derived from its index).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed_from: Option<String>,
    /// Compute this stage once for every repetition: it is seeded from the scenario's `seed`,
    /// not the repetition's, so all repetitions build the same stage and the artifact cache
    /// builds it once. Only stages that read nothing but other shared stages may be shared
    /// (e.g. `frames`, `vae`, `abstract`: one abstraction for all seeds; results are then
    /// conditional on it). Default `false`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub shared: bool,
    /// The `Collect` stage whose dataset to fit on.
    pub data: String,
    /// The abstraction to fit.
    pub model: Component<dyn AbstractionConfig>,
}

/// Any scenario value (a scenario, a component) as RON in the scenario dialect.
pub fn to_ron<T: Serialize + ?Sized>(value: &T) -> anyhow::Result<String> {
    let pretty = ron::ser::PrettyConfig::new()
        .extensions(Extensions::UNWRAP_VARIANT_NEWTYPES | Extensions::IMPLICIT_SOME)
        .struct_names(false);
    Ok(ron::Options::default().to_string_pretty(value, pretty)? + "\n")
}

/// Reads pass 1 of `path`.
pub fn read_header(path: &Path, text: &str) -> Result<Header, ScenarioError> {
    ron_options()
        .from_str::<Header>(text)
        .map_err(|e| ScenarioError::from_ron(path, text, e))
}

/// Parses the whole scenario with `registry` active.
pub fn parse(path: &Path, text: &str, registry: &Registry) -> Result<Scenario, ScenarioError> {
    let scenario: Scenario = with_registry(registry, || ron_options().from_str(text))
        .map_err(|e| ScenarioError::from_ron(path, text, e))?;
    scenario
        .check()
        .map_err(|p| ScenarioError::at(path, text, p.offset(text), p.message))?;
    Ok(scenario)
}

impl Scenario {
    /// The seed of stage `index` in the repetition seeded `rep_seed`: derived from the
    /// scenario's `seed` for a `shared` stage, else from `rep_seed`, at the index of the stage
    /// named by `seed_from`, else at its own index. Every random stream of the stage starts here.
    pub fn stage_seed(&self, rep_seed: u64, index: usize) -> u64 {
        let stage = &self.stages[index];
        let base = if stage.shared() { self.seed } else { rep_seed };
        let source = stage
            .seed_from()
            .and_then(|name| self.stages.iter().position(|s| s.name() == name))
            .unwrap_or(index);
        crate::seed::stage_seed(base, source)
    }

    /// The repetition seed that identifies stage `index` in the artifact cache: the scenario's
    /// `seed` for a `shared` stage (every repetition builds the same one), else `rep_seed`.
    pub fn cache_seed(&self, rep_seed: u64, index: usize) -> u64 {
        if self.stages[index].shared() {
            self.seed
        } else {
            rep_seed
        }
    }

    /// The env a stage acts in: its own `env` if it has one, else the scenario's.
    pub fn env_of<'a>(
        &'a self,
        stage_env: &'a Option<Component<dyn EnvConfig>>,
    ) -> &'a Component<dyn EnvConfig> {
        stage_env.as_ref().unwrap_or(&self.env)
    }

    /// Repetition k runs seed `seed + k`: every one of them must be a distinct `u64`.
    pub fn check_seeds(&self) -> Result<(), String> {
        match self.seed.checked_add(self.repetitions.saturating_sub(1)) {
            Some(_) => Ok(()),
            None => Err(format!(
                "seed {} with {} repetitions runs past the largest seed ({}): use a smaller seed",
                self.seed,
                self.repetitions,
                u64::MAX
            )),
        }
    }

    /// The scenario as RON, with every default written out.
    pub fn to_ron(&self) -> anyhow::Result<String> {
        to_ron(self)
    }

    /// The scenario's name: `name`, or the file stem.
    pub fn display_name(&self, path: &Path) -> String {
        self.name.clone().unwrap_or_else(|| {
            path.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or("run".into())
        })
    }
}

/// Resolves `plugin_paths` relative to the scenario file.
pub fn plugin_dirs(path: &Path, header: &Header) -> Vec<PathBuf> {
    let base = path.parent().unwrap_or(Path::new("."));
    header.plugin_paths.iter().map(|p| base.join(p)).collect()
}
