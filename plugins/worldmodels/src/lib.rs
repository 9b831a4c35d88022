//! # rlrt-worldmodels
//!
//! World Models (Ha & Schmidhuber 2018) as rlrt components, for the LPSA paper's baseline:
//!
//! - `MdnRnn(...)` ([`MdnRnnConfig`]), an abstraction fitted in a `Fit` stage on a `Collect`
//!   stage's rollouts: an LSTM over `[z_t, a_t]` (z from the VAE stage named in `vae`) with a
//!   mixture-density head predicting `z_{t+1}`; see [`fit`].
//! - `WorldModels(...)` ([`WorldModelsConfig`]), an agent: a linear controller on `[z, h]` trained
//!   by CMA-ES, one training episode per rollout; see [`agent`].
//!
//! The pieces, one concept per module: [`cmaes`] (ask/tell CMA-ES, with [`eigen`]),
//! [`lstm`] and [`mdn`] (layers with hand-written backward passes), [`rnn`] (the MDN-RNN),
//! [`train`] (Adam, clipping), [`controller`]; checkpoint arrays are
//! [`rlrt_nn::Tensors`] of `f64`.

pub mod agent;
pub mod cmaes;
pub mod controller;
pub mod eigen;
pub mod fit;
pub mod lstm;
pub mod mdn;
pub mod rnn;
pub mod train;

use anyhow::Context;
use rlrt_core::prelude::*;
use rlrt_core::{Abstraction, AbstractionConfig, FitContext};
use std::path::Path;

/// Configuration of `MdnRnn(...)`. Defaults are World Models' (Ha & Schmidhuber 2018, CarRacing).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MdnRnnConfig {
    /// The `Fit` stage whose VAE encodes the frames. Default `"vae"`.
    pub vae: String,
    /// Number of discrete actions of the env (the one-hot width of the action input). Default
    /// `20` (CarRacing's `Paper20`).
    pub actions: usize,
    /// LSTM units. Default `256`.
    pub hidden: usize,
    /// Gaussians per latent dimension. Default `5`.
    pub gaussians: usize,
    /// Window length for backpropagation through time (the truncation length). Default `999`.
    pub seq_len: usize,
    /// Windows per Adam step. Default `100`.
    pub batch: usize,
    /// Adam steps. Default `4000`.
    pub steps: u64,
    /// Adam learning rate. Default `1e-3`.
    pub learning_rate: f64,
    /// Gradient-norm clip (0: none). Default `1.0`.
    pub clip: f64,
    /// Steps between rows of `loss.csv`. Default `10`.
    pub log_every: u64,
}

impl Default for MdnRnnConfig {
    fn default() -> Self {
        MdnRnnConfig {
            vae: "vae".into(),
            actions: 20,
            hidden: 256,
            gaussians: 5,
            seq_len: 999,
            batch: 100,
            steps: 4000,
            learning_rate: 1e-3,
            clip: 1.0,
            log_every: 10,
        }
    }
}

impl Validate for MdnRnnConfig {
    fn stage_refs(&self) -> Vec<rlrt_core::StageRef> {
        vec![rlrt_core::StageRef::new(
            "vae",
            &self.vae,
            rlrt_core::StageKind::Fit,
        )]
    }
    fn validate(&self) -> std::result::Result<(), String> {
        for (name, v) in [
            ("actions", self.actions),
            ("hidden", self.hidden),
            ("gaussians", self.gaussians),
            ("seq_len", self.seq_len),
            ("batch", self.batch),
        ] {
            if v == 0 {
                return Err(format!("{name} must be at least 1"));
            }
        }
        if self.steps == 0 || self.log_every == 0 {
            return Err("steps and log_every must be at least 1".into());
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return Err(format!(
                "learning_rate must be positive, got {}",
                self.learning_rate
            ));
        }
        if !(self.clip.is_finite() && self.clip >= 0.0) {
            return Err(format!(
                "clip must be 0 (off) or positive, got {}",
                self.clip
            ));
        }
        if self.vae.is_empty() {
            return Err("vae must name the Fit stage of the VAE".into());
        }
        Ok(())
    }
}

/// A fitted MDN-RNN as an [`Abstraction`]: it encodes a *sequence* of `[z, onehot(a)]` inputs
/// (one observation per step, from the zero state) into the hidden states `h` after each step.
pub struct MdnRnnAbstraction {
    /// The model.
    pub rnn: rnn::MdnRnn<f32>,
}

impl Abstraction for MdnRnnAbstraction {
    fn input_space(&self) -> Space {
        Space::vector(&[self.rnn.z_dim + self.rnn.action_dim])
    }
    fn latent_dim(&self) -> usize {
        self.rnn.hidden()
    }
    fn encode(&mut self, batch: &[Obs]) -> Result<Vec<Vec<f32>>> {
        let zd = self.rnn.z_dim;
        let mut state = lstm::LstmState::zeros(self.rnn.hidden());
        let mut out = Vec::with_capacity(batch.len());
        for obs in batch {
            let x = obs
                .as_f32()
                .filter(|x| x.len() == zd + self.rnn.action_dim)
                .context("MdnRnn encodes f32 vectors [z, onehot(a)]")?;
            self.rnn.step(&x[..zd], &x[zd..], &mut state);
            out.push(state.h.clone());
        }
        Ok(out)
    }
}

impl AbstractionConfig for MdnRnnConfig {
    fn fit(&self, ctx: &FitContext<'_>) -> Result<()> {
        fit::fit(self, ctx)
    }
    fn load(&self, dir: &Path, _ctx: &BuildContext<'_>) -> Result<Box<dyn Abstraction>> {
        Ok(Box::new(MdnRnnAbstraction {
            rnn: rnn::MdnRnn::load(&dir.join(fit::WEIGHTS))?,
        }))
    }
}

/// Configuration of `WorldModels(...)`. Defaults are the LPSA paper's World Models baseline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldModelsConfig {
    /// The `Fit` stage of the MDN-RNN. Default `"rnn"`.
    pub rnn: String,
    /// The `Fit` stage of the VAE (named in messages; the view's `Encode` does the encoding).
    /// Default `"vae"`.
    pub vae: String,
    /// CMA-ES population per generation. Default `64`.
    pub population: usize,
    /// Episodes per candidate; its fitness is their mean return. Default `4` (the LPSA paper;
    /// World Models used 16).
    pub rollouts: usize,
    /// Initial CMA-ES step size (the mean starts at 0). Default `0.1`.
    pub sigma0: f64,
    /// CMA-ES's covariance: `Full` (World Models', default) or `Diagonal` (sep-CMA-ES: `O(n)`
    /// memory and time per sample instead of `O(n²)`, for a controller of thousands of
    /// parameters).
    pub covariance: Covariance,
    /// Worker threads that play a generation's episodes concurrently, each with its own env and
    /// a copy of the controller; the results are the same for every count (episode `i` is reset
    /// with the seed of index `i` and played by candidate `i / rollouts` of its generation).
    /// Default `None`: the run's threads (`RLRT_THREADS`, else one per core). A stage with a
    /// shaper plays one episode at a time.
    pub workers: Option<usize>,
}

/// The covariance CMA-ES adapts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Covariance {
    /// A full `n × n` matrix (rank-one and rank-μ updates, lazy eigendecomposition).
    #[default]
    Full,
    /// Its diagonal alone (sep-CMA-ES, Ros & Hansen 2008).
    Diagonal,
}

impl Default for WorldModelsConfig {
    fn default() -> Self {
        WorldModelsConfig {
            rnn: "rnn".into(),
            vae: "vae".into(),
            population: 64,
            rollouts: 4,
            sigma0: 0.1,
            covariance: Covariance::Full,
            workers: None,
        }
    }
}

impl Validate for WorldModelsConfig {
    fn stage_refs(&self) -> Vec<rlrt_core::StageRef> {
        vec![rlrt_core::StageRef::new(
            "rnn",
            &self.rnn,
            rlrt_core::StageKind::Fit,
        )]
    }
    fn validate(&self) -> std::result::Result<(), String> {
        if self.population < 2 {
            return Err("population must be at least 2".into());
        }
        if self.rollouts == 0 {
            return Err("rollouts must be at least 1".into());
        }
        if !(self.sigma0.is_finite() && self.sigma0 > 0.0) {
            return Err(format!("sigma0 must be positive, got {}", self.sigma0));
        }
        if self.workers == Some(0) {
            return Err("workers must be at least 1 (1 plays one episode at a time); leave it out for one worker per thread of the run (RLRT_THREADS)".into());
        }
        if self.rnn.is_empty() {
            return Err("rnn must name the Fit stage of the MDN-RNN".into());
        }
        Ok(())
    }
}

impl AgentConfig for WorldModelsConfig {
    fn build(&self, ctx: &AgentContext<'_>) -> Result<Box<dyn Agent>> {
        let dir = ctx.build.artifacts.stage_dir(&self.rnn)?;
        let path = dir.join(fit::WEIGHTS);
        let rnn = rnn::MdnRnn::load(&path).with_context(|| {
            format!(
                "loading the MDN-RNN of stage `{}` (is it an `MdnRnn` Fit stage that ran?)",
                self.rnn
            )
        })?;
        Ok(Box::new(agent::WorldModelsAgent::new(
            self,
            rnn,
            ctx.observation_space,
            ctx.action_space,
            ctx.build.seed,
            ctx.build.stage_dir,
        )?))
    }
}

/// Registers this plugin's components.
pub fn register(r: &mut Registrar<'_>) {
    r.abstraction::<MdnRnnConfig>(
        "MdnRnn",
        "World Models MDN-RNN: LSTM over [z, a] with a Gaussian-mixture head predicting the next z",
    )
    .agent::<WorldModelsConfig>(
        "WorldModels",
        "World Models controller: linear on [z, h], trained by CMA-ES (one episode per rollout)",
    );
}

rlrt_core::export_plugin!(register);
