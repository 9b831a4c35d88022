//! # rlrt-lpsa
//!
//! `Lpsa(...)`: the reward shaping of *Latent Property State Abstraction* (LPSA). After each
//! transition `s → s'` of the ground agent it adds
//!
//! ```text
//! F = γ·Φ(s') − Φ(s),   Φ(s) = ω · V(Z(s)),   V(z) = max_a Q_abstract(z, a),   Φ(terminal) = 0
//! ```
//!
//! to the reward the agent learns from: potential-based shaping (Ng et al. 1999), which leaves the
//! optimal policy unchanged. `Z` is an abstraction fitted by an earlier `Fit` stage (the VAE), `Q`
//! the abstract agent trained by an earlier `Train` stage on `Z`'s view of the same env. γ must be
//! the ground agent's (leaving it out, as one public repository does, is not potential-based).
//!
//! - [`LpsaConfig`]: the fields, defaults and validation; `build` fetches the abstraction and the
//!   abstract agent from the run's artifacts.
//! - [`view::AbstractView`]: reproduces the abstract agent's observation from the env's own
//!   frames (resize to the abstraction's input, encode, stack).
//! - [`shaper::Lpsa`]: the shaper; each state's potential is computed once (Φ(s') of one step is
//!   Φ(s) of the next) and each episode's total shaping is logged to `shaping.csv`.

pub mod form;
pub mod shaper;
pub mod view;

use rlrt_core::anyhow::{bail, Context};
use rlrt_core::{Registrar, ShaperConfig, ShaperContext, StageKind, StageRef, Validate};
use serde::{Deserialize, Serialize};

pub use form::ShapingForm;
pub use shaper::{shaping_reward, Lpsa};
pub use view::AbstractView;

/// Configuration of `Lpsa(...)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LpsaConfig {
    /// The `Fit` stage whose abstraction is `Z`. Default `"vae"`.
    pub abstraction: String,
    /// The `Train` stage whose agent gives `V(z) = max_a Q(z, a)`. Default `"abstract"`.
    pub values: String,
    /// Scale ω of the potential. Default `2.5e-3` (the paper's Table 1).
    pub omega: f64,
    /// Discount γ of the shaping. Default `None`: the shaped agent's γ. When set, it must equal
    /// the agent's (a different γ would not be potential-based shaping).
    pub gamma: Option<f64>,
    /// Latent vectors stacked into the abstract agent's observation (its view's `FrameStack(k)`).
    /// Default `4` (the paper: latents of t, t−3, t−6, t−9 at action repeat 3).
    pub frame_stack: usize,
    /// Write `shaping.csv` (one row per episode) into the stage directory. Default `true`.
    pub log: bool,
    /// How `F` is formed from the potential: `Potential` (`γ·Φ(s') − Φ(s)`, the default) or
    /// `Paper` (`γ·(Φ(s') − Φ(s))`, the paper's §5.3); see [`ShapingForm`].
    pub form: ShapingForm,
}

impl Default for LpsaConfig {
    fn default() -> Self {
        LpsaConfig {
            abstraction: "vae".into(),
            values: "abstract".into(),
            omega: 2.5e-3,
            gamma: None,
            frame_stack: 4,
            log: true,
            form: ShapingForm::Potential,
        }
    }
}

impl Validate for LpsaConfig {
    fn stage_refs(&self) -> Vec<StageRef> {
        vec![
            StageRef::new("abstraction", &self.abstraction, StageKind::Fit),
            StageRef::new("values", &self.values, StageKind::Train),
        ]
    }
    fn validate(&self) -> Result<(), String> {
        if self.abstraction.is_empty() || self.values.is_empty() {
            return Err("abstraction and values must name earlier stages".into());
        }
        if !self.omega.is_finite() {
            return Err(format!("omega must be a finite number, got {}", self.omega));
        }
        if let Some(g) = self.gamma {
            if !(0.0..=1.0).contains(&g) {
                return Err(format!("gamma must lie in [0, 1], got {g}"));
            }
        }
        if self.frame_stack == 0 {
            return Err("frame_stack must be at least 1".into());
        }
        Ok(())
    }
}

impl LpsaConfig {
    /// The γ to shape with: the agent's, checked against `gamma` when both are given.
    pub fn resolve_gamma(&self, agent_gamma: Option<f64>) -> rlrt_core::Result<f64> {
        match (self.gamma, agent_gamma) {
            (Some(own), Some(agent)) if (own - agent).abs() > 1e-12 => bail!(
                "Lpsa: gamma {own} differs from the shaped agent's gamma {agent}; potential-based \
                 shaping must use the agent's discount (leave `gamma` out to take it)"
            ),
            (_, Some(agent)) => Ok(agent),
            (Some(own), None) => Ok(own),
            (None, None) => {
                bail!("Lpsa: the shaped agent has no discount factor; set `gamma` in Lpsa(...)")
            }
        }
    }
}

impl ShaperConfig for LpsaConfig {
    fn build(&self, ctx: &ShaperContext<'_>) -> rlrt_core::Result<Box<dyn rlrt_core::Shaper>> {
        let gamma = self.resolve_gamma(ctx.agent_gamma)?;
        let artifacts = ctx.build.artifacts;
        let abstraction = artifacts
            .abstraction(&self.abstraction)
            .with_context(|| format!("Lpsa: abstraction `{}`", self.abstraction))?;
        let values = artifacts
            .agent(&self.values)
            .with_context(|| format!("Lpsa: abstract agent `{}`", self.values))?;
        let view = AbstractView::new(abstraction, ctx.observation_space, self.frame_stack)?;
        let log = self.log.then(|| ctx.build.stage_dir.join("shaping.csv"));
        tracing::info!(
            omega = self.omega,
            gamma,
            abstraction = %self.abstraction,
            values = %self.values,
            form = ?self.form,
            "LPSA shaper ready"
        );
        Ok(Box::new(
            Lpsa::new(self.omega, gamma, view, values, log.as_deref())?.with_form(self.form),
        ))
    }
}

/// Registers this plugin's components.
pub fn register(r: &mut Registrar<'_>) {
    r.shaper::<LpsaConfig>(
        "Lpsa",
        "LPSA: F = ω·(γ·V(Z(s')) − V(Z(s))) from an abstract agent's values over an abstraction",
    );
}

rlrt_core::export_plugin!(register);
