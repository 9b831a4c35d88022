//! `rlrt new-plugin NAME --kind env|agent|abstraction|shaper`: a plugin crate that builds and
//! loads out of the box, to edit from there.

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// What the new plugin provides.
#[derive(Clone, Copy, ValueEnum)]
pub enum PluginKind {
    /// An environment.
    Env,
    /// An agent.
    Agent,
    /// A state abstraction.
    Abstraction,
    /// A reward shaper.
    Shaper,
}

/// Arguments of `rlrt new-plugin`.
#[derive(Args)]
#[command(after_help = "Then: cd NAME && cargo build && rlrt plugins --path target/debug")]
pub struct NewPluginArgs {
    /// The plugin's name: lower-case letters, digits and `_` (the crate and library name).
    name: String,
    /// What it provides.
    #[arg(long, value_enum)]
    kind: PluginKind,
    /// Where to create it (default: ./NAME).
    #[arg(long)]
    dir: Option<PathBuf>,
    /// The rlrt checkout whose `framework/core` the plugin builds against (default: the one this
    /// rlrt was built from).
    #[arg(long)]
    rlrt: Option<PathBuf>,
}

/// `rlrt new-plugin`.
pub fn new_plugin(args: NewPluginArgs) -> Result<ExitCode> {
    let name = &args.name;
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        || name.starts_with(|c: char| c.is_ascii_digit())
    {
        bail!(
            "plugin name `{name}`: use lower-case letters, digits and `_`, starting with a letter"
        );
    }
    let dir = args.dir.clone().unwrap_or_else(|| PathBuf::from(name));
    if dir.exists() {
        bail!(
            "{} already exists: choose another name or --dir",
            dir.display()
        );
    }
    let rlrt = args
        .rlrt
        .clone()
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")));
    let core = rlrt.join("framework/core");
    if !core.join("Cargo.toml").exists() {
        bail!(
            "{} is not an rlrt checkout (no framework/core): pass --rlrt PATH",
            rlrt.display()
        );
    }
    let core = std::fs::canonicalize(&core)?;
    let (component, source) = match args.kind {
        PluginKind::Env => ("env", ENV_TEMPLATE),
        PluginKind::Agent => ("agent", AGENT_TEMPLATE),
        PluginKind::Abstraction => ("abstraction", ABSTRACTION_TEMPLATE),
        PluginKind::Shaper => ("shaper", SHAPER_TEMPLATE),
    };
    std::fs::create_dir_all(dir.join("src"))
        .with_context(|| format!("creating {}", dir.display()))?;
    let manifest = format!(
        "[package]\nname = \"{name}\"\nversion = \"0.1.0\"\nedition = \"2021\"\npublish = false\n\n\
         [lib]\ncrate-type = [\"cdylib\", \"rlib\"]\n\n\
         [dependencies]\nrlrt-core = {{ path = {core:?} }}\nserde = {{ version = \"1\", features = [\"derive\"] }}\n\n\
         # Not a member of any other workspace.\n[workspace]\n"
    );
    write(&dir.join("Cargo.toml"), &manifest)?;
    write(&dir.join("src/lib.rs"), source)?;
    write(&dir.join(".gitignore"), "/target\n")?;
    // The same dependency versions as rlrt: start from its lock file.
    if let Err(e) = std::fs::copy(rlrt.join("Cargo.lock"), dir.join("Cargo.lock")) {
        tracing::warn!("could not copy rlrt's Cargo.lock ({e}); make sure the plugin resolves the same dependency versions");
    }
    println!("created {component} plugin `{name}` in {}", dir.display());
    println!(
        "next: cd {} && cargo build --release && rlrt plugins --path target/release",
        dir.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

const ENV_TEMPLATE: &str = r#"//! An rlrt environment plugin: a 1-D chain; move right to reach the end.

use rlrt_core::prelude::*;

/// `Chain(length: 10)`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChainConfig {
    /// Number of cells.
    pub length: usize,
}

impl Default for ChainConfig {
    fn default() -> Self {
        ChainConfig { length: 10 }
    }
}

impl Validate for ChainConfig {
    fn validate(&self) -> Result<(), String> {
        if self.length < 2 {
            return Err("length must be at least 2".into());
        }
        Ok(())
    }
}

impl EnvConfig for ChainConfig {
    fn build(&self, _ctx: &BuildContext<'_>) -> rlrt_core::Result<Box<dyn Env>> {
        Ok(Box::new(Chain { length: self.length, pos: 0 }))
    }
}

/// The environment.
pub struct Chain {
    length: usize,
    pos: usize,
}

impl Env for Chain {
    fn observation_space(&self) -> Space {
        Space::vector(&[1])
    }
    fn action_space(&self) -> Space {
        Space::Discrete(2)
    }
    fn reset(&mut self, _seed: Option<u64>) -> rlrt_core::Result<(Obs, Info)> {
        self.pos = 0;
        Ok((Obs::f32(&[1], vec![0.0]), Info::new()))
    }
    fn step(&mut self, action: &Action) -> rlrt_core::Result<Step> {
        match action.index() {
            Some(0) => self.pos = self.pos.saturating_sub(1),
            Some(1) => self.pos += 1,
            _ => rlrt_core::anyhow::bail!("Chain takes Discrete(0) or Discrete(1), got {action:?}"),
        }
        let terminated = self.pos + 1 >= self.length;
        Ok(Step {
            obs: Obs::f32(&[1], vec![self.pos as f32]),
            reward: if terminated { 1.0 } else { 0.0 },
            terminated,
            truncated: false,
            info: Info::new(),
        })
    }
}

/// Registers this plugin's components.
pub fn register(r: &mut Registrar<'_>) {
    r.env::<ChainConfig>("Chain", "a 1-D chain: move right to reach the end");
}

rlrt_core::export_plugin!(register);
"#;

const AGENT_TEMPLATE: &str = r#"//! An rlrt agent plugin: always takes the same action (replace with your algorithm).

use rlrt_core::prelude::*;
use rlrt_core::Metrics;
use std::path::Path;

/// `Constant(action: 0)`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConstantConfig {
    /// The action it always takes.
    pub action: usize,
}

impl Validate for ConstantConfig {}

impl AgentConfig for ConstantConfig {
    fn build(&self, ctx: &AgentContext<'_>) -> rlrt_core::Result<Box<dyn Agent>> {
        let n = ctx.action_space.discrete_n().ok_or_else(|| rlrt_core::anyhow::anyhow!("Constant needs discrete actions"))?;
        rlrt_core::anyhow::ensure!(self.action < n, "action {} out of range (the env has {n})", self.action);
        Ok(Box::new(Constant { action: self.action, steps: 0 }))
    }
}

/// The agent.
pub struct Constant {
    action: usize,
    steps: u64,
}

impl Agent for Constant {
    fn act(&mut self, _obs: &Obs, _mode: ActMode) -> rlrt_core::Result<Action> {
        Ok(Action::Discrete(self.action))
    }
    fn observe(&mut self, _t: &Transition<'_>) -> rlrt_core::Result<()> {
        self.steps += 1;
        Ok(())
    }
    fn learn(&mut self) -> rlrt_core::Result<Option<Metrics>> {
        Ok(None)
    }
    fn save(&self, dir: &Path) -> rlrt_core::Result<()> {
        std::fs::write(dir.join("steps.txt"), self.steps.to_string())?;
        Ok(())
    }
    fn load(&mut self, dir: &Path) -> rlrt_core::Result<()> {
        self.steps = std::fs::read_to_string(dir.join("steps.txt"))?.trim().parse()?;
        Ok(())
    }
}

/// Registers this plugin's components.
pub fn register(r: &mut Registrar<'_>) {
    r.agent::<ConstantConfig>("Constant", "always the same action");
}

rlrt_core::export_plugin!(register);
"#;

const ABSTRACTION_TEMPLATE: &str = r#"//! An rlrt abstraction plugin: mean pixel intensity per channel (replace with your model).

use rlrt_core::prelude::*;
use rlrt_core::{Abstraction, AbstractionConfig, FitContext};
use std::path::Path;

/// `ChannelMeans()`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChannelMeansConfig {}

impl Validate for ChannelMeansConfig {}

impl AbstractionConfig for ChannelMeansConfig {
    fn fit(&self, ctx: &FitContext<'_>) -> rlrt_core::Result<()> {
        let data = rlrt_core::dataset::Reader::open(ctx.dataset)?;
        let shape = data.shape().to_vec();
        std::fs::write(ctx.build.stage_dir.join("shape.txt"), format!("{shape:?}"))?;
        Ok(())
    }
    fn load(&self, dir: &Path, _ctx: &BuildContext<'_>) -> rlrt_core::Result<Box<dyn Abstraction>> {
        let text = std::fs::read_to_string(dir.join("shape.txt"))?;
        let shape: Vec<usize> = text.trim_matches(|c| c == '[' || c == ']').split(',').map(|s| s.trim().parse()).collect::<Result<_, _>>()?;
        Ok(Box::new(ChannelMeans { shape }))
    }
}

/// The abstraction.
pub struct ChannelMeans {
    shape: Vec<usize>,
}

impl Abstraction for ChannelMeans {
    fn input_space(&self) -> Space {
        Space::pixels(&self.shape)
    }
    fn latent_dim(&self) -> usize {
        *self.shape.last().unwrap_or(&1)
    }
    fn encode(&mut self, batch: &[Obs]) -> rlrt_core::Result<Vec<Vec<f32>>> {
        let c = self.latent_dim();
        Ok(batch
            .iter()
            .map(|o| {
                let v = o.to_f32_vec(1.0 / 255.0);
                let n = (v.len() / c).max(1) as f32;
                (0..c).map(|ch| v.iter().skip(ch).step_by(c).sum::<f32>() / n).collect()
            })
            .collect())
    }
}

/// Registers this plugin's components.
pub fn register(r: &mut Registrar<'_>) {
    r.abstraction::<ChannelMeansConfig>("ChannelMeans", "mean intensity per channel");
}

rlrt_core::export_plugin!(register);
"#;

const SHAPER_TEMPLATE: &str = r#"//! An rlrt shaper plugin: a constant step penalty (replace with your shaping).

use rlrt_core::prelude::*;
use rlrt_core::{ShapeInput, Shaper, ShaperConfig, ShaperContext};

/// `StepPenalty(penalty: 0.01)`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StepPenaltyConfig {
    /// Subtracted from every reward.
    pub penalty: f64,
}

impl Default for StepPenaltyConfig {
    fn default() -> Self {
        StepPenaltyConfig { penalty: 0.01 }
    }
}

impl Validate for StepPenaltyConfig {}

impl ShaperConfig for StepPenaltyConfig {
    fn build(&self, _ctx: &ShaperContext<'_>) -> rlrt_core::Result<Box<dyn Shaper>> {
        Ok(Box::new(StepPenalty { penalty: self.penalty }))
    }
}

/// The shaper.
pub struct StepPenalty {
    penalty: f64,
}

impl Shaper for StepPenalty {
    fn shape(&mut self, _step: &ShapeInput<'_>) -> rlrt_core::Result<f64> {
        Ok(-self.penalty)
    }
}

/// Registers this plugin's components.
pub fn register(r: &mut Registrar<'_>) {
    r.shaper::<StepPenaltyConfig>("StepPenalty", "a constant penalty per step");
}

rlrt_core::export_plugin!(register);
"#;
