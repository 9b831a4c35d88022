//! The LPSA shaper: `F = γ·Φ(s') − Φ(s)` with `Φ(s) = ω · V(Z(s))` and `Φ(terminal) = 0`.

use crate::form::ShapingForm;
use crate::view::AbstractView;
use rlrt_core::anyhow::{ensure, Context};
use rlrt_core::metrics::{Cell, MetricsTable};
use rlrt_core::{Agent, Obs, Result, ShapeInput, Shaper};
use std::path::Path;

/// Columns of `shaping.csv`, one row per episode: its number (counting from 1), length, the
/// environment's return `Σ r`, the shaping `Σ F`, `Σ F / |Σ r|` (empty when the return is 0),
/// and the potential `Φ(s₀)` of its first state.
pub const SHAPING_COLUMNS: [&str; 6] = [
    "episode",
    "length",
    "return",
    "shaping",
    "shaping_ratio",
    "start_potential",
];

/// Potential-based shaping of one transition: `γ·Φ(s') − Φ(s)`, where `Φ(s') = 0` when `s'` is
/// terminal. A truncated transition (time limit) is not terminal: its `s'` keeps its potential.
pub fn shaping_reward(gamma: f64, phi: f64, phi_next: f64, terminated: bool) -> f64 {
    ShapingForm::Potential.reward(gamma, phi, phi_next, terminated)
}

/// Sums over the running episode.
#[derive(Debug, Default, Clone, Copy)]
struct Episode {
    length: u64,
    ret: f64,
    shaping: f64,
    start_potential: f64,
}

/// The shaper.
pub struct Lpsa {
    omega: f64,
    gamma: f64,
    form: ShapingForm,
    view: AbstractView,
    values: Box<dyn Agent>,
    /// `Φ(s)` of the current state: `Φ(s')` of the previous step, so each state is encoded and
    /// valued once.
    phi: Option<f64>,
    episode: Episode,
    episodes: u64,
    log: Option<MetricsTable>,
}

impl Lpsa {
    /// A shaper with scale `omega` and discount `gamma`, valuing `view`'s stacks with `values`.
    /// With `log`, appends one row per episode to that CSV file ([`SHAPING_COLUMNS`]).
    pub fn new(
        omega: f64,
        gamma: f64,
        view: AbstractView,
        values: Box<dyn Agent>,
        log: Option<&Path>,
    ) -> Result<Lpsa> {
        let log = log
            .map(|p| MetricsTable::open(p, &SHAPING_COLUMNS))
            .transpose()?;
        Ok(Lpsa {
            omega,
            gamma,
            form: ShapingForm::Potential,
            view,
            values,
            phi: None,
            episode: Episode::default(),
            episodes: log.as_ref().map_or(0, MetricsTable::rows),
            log,
        })
    }

    /// The same shaper with `F` formed as `form` says ([`ShapingForm::Potential`] unless set).
    pub fn with_form(mut self, form: ShapingForm) -> Lpsa {
        self.form = form;
        self
    }

    /// `Φ = ω · V(stack)`.
    fn value(&mut self, stack: &Obs) -> Result<f64> {
        let k = self.view.k();
        let v = self
            .values
            .values(std::slice::from_ref(stack))
            .with_context(|| {
                format!(
                    "Lpsa(frame_stack: {k}) stacks {k} latent vectors (observations of shape {:?}), which the abstract agent does not take: set `frame_stack` to the n of the abstract agent's stage's `FrameStack(n)` view",
                    stack.shape
                )
            })?
            .context(
            "Lpsa: the abstract agent does not provide state values V(s) = max_a Q(s, a)",
        )?;
        ensure!(
            v.len() == 1,
            "Lpsa: the abstract agent returned {} values for 1 state",
            v.len()
        );
        Ok(self.omega * v[0])
    }

    /// Starts tracking a new episode from its first state.
    fn start(&mut self, obs: &Obs) -> Result<f64> {
        self.finish_episode()?;
        let stack = self.view.reset(obs)?;
        let phi = self.value(&stack)?;
        self.phi = Some(phi);
        self.episode.start_potential = phi;
        Ok(phi)
    }

    /// Logs the finished episode (if it had steps).
    fn finish_episode(&mut self) -> Result<()> {
        let ep = std::mem::take(&mut self.episode);
        if ep.length == 0 {
            return Ok(());
        }
        self.episodes += 1;
        let ratio = (ep.ret != 0.0).then(|| ep.shaping / ep.ret.abs());
        tracing::info!(
            episode = self.episodes,
            length = ep.length,
            env_return = ep.ret,
            shaping = ep.shaping,
            ratio = ratio.unwrap_or(f64::NAN),
            "LPSA shaping of the episode"
        );
        if let Some(t) = self.log.as_mut() {
            t.append(&[
                self.episodes.into(),
                ep.length.into(),
                ep.ret.into(),
                ep.shaping.into(),
                ratio.map_or(Cell::Empty, Cell::Float),
                ep.start_potential.into(),
            ])?;
        }
        Ok(())
    }
}

impl Shaper for Lpsa {
    fn begin_episode(&mut self, obs: &Obs) -> Result<()> {
        self.start(obs).map(|_| ())
    }

    fn shape(&mut self, step: &ShapeInput<'_>) -> Result<f64> {
        let phi = match self.phi {
            Some(phi) => phi,
            None => self.start(step.obs)?,
        };
        // Φ(s') — not needed for a terminal s', whose potential is 0 by definition.
        let phi_next = if step.terminated {
            0.0
        } else {
            let stack = self.view.step(step.next_obs)?;
            self.value(&stack)?
        };
        let f = self.form.reward(self.gamma, phi, phi_next, step.terminated);
        self.phi = (!step.terminated).then_some(phi_next);
        self.episode.length += 1;
        self.episode.ret += step.reward;
        self.episode.shaping += f;
        if step.terminated || step.truncated {
            // Logged as soon as the episode ends, so a checkpoint taken after it includes its row.
            self.finish_episode()?;
        }
        Ok(f)
    }

    /// `Φ(s)` of `obs` as a lone state (its latent stacked `k` times, as at an episode start).
    fn potential(&mut self, obs: &Obs) -> Result<Option<f64>> {
        let stack = self.view.standalone(obs)?;
        self.value(&stack).map(Some)
    }
}

impl Drop for Lpsa {
    fn drop(&mut self) {
        // The last episode has no following `begin_episode`: log it now.
        if let Err(e) = self.finish_episode() {
            tracing::warn!("Lpsa: could not log the last episode: {e:#}");
        }
    }
}
