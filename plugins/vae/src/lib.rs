//! # rlrt-vae
//!
//! `Vae(...)`: the World Models convolutional VAE (Ha & Schmidhuber 2018) as a state abstraction,
//! LPSA's `Z`. A `Fit` stage trains it on the frames of a `Collect` stage; later stages load it
//! (`Encode("vae")` in a view, `Lpsa(abstraction: "vae")` in a shaper).
//!
//! - [`VaeConfig`]: the hyper-parameters, their defaults (the paper's where it gives one) and
//!   their validation.
//! - [`fit`]: the training loop and what it writes into the stage directory
//!   (`vae.safetensors`, `loss.csv`, `reconstructions.png`, `loss.png`).
//! - [`abstraction::VaeAbstraction`]: the fitted model as an [`rlrt_core::Abstraction`]. It
//!   encodes a frame to **μ**, the mean of `q(z | x)`, not a sample: the potential of a state
//!   must not be noisy, and μ is what World Models' controller sees too.
//! - [`image`]: frame layout conversions and the PNG pictures.

pub mod abstraction;
pub mod fit;
pub mod image;

use rlrt_core::{AbstractionConfig, BuildContext, FitContext, Registrar, Validate};
use rlrt_nn::Precision;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub use abstraction::VaeAbstraction;

/// Refuses a VAE whose latent-sized layers alone cannot fit in memory, before any is built:
/// `copies` of each parameter of the encoder's `fc` (1024 → 2·latent) and the decoder's `fc1`
/// (latent → 1024) as `f32` — 1 to load a fitted model, 4 to fit one (parameters, gradients and
/// Adam's two moments). That is a lower bound (the convolutions come on top), so it may claim at
/// most half the memory available.
pub fn ensure_vae_fits(latent: usize, copies: u128) -> rlrt_core::Result<()> {
    let per_latent: u128 = 1024 * 2 + 2 + 1024;
    let bytes = 4 * copies * (per_latent * latent as u128 + 1024);
    rlrt_core::memory::ensure_lower_bound_fits(
        &format!("Vae(latent: {latent})'s layers"),
        bytes,
        |available| {
            let fits = ((available / 2) as u128 / (4 * copies * per_latent)).max(1);
            format!("about `latent: {fits}` fits; lower `latent` (the paper uses 128)")
        },
    )
}

/// The checkpoint file `fit` writes into the stage directory.
pub const CHECKPOINT: &str = "vae.safetensors";

/// Configuration of `Vae(...)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VaeConfig {
    /// Latent dimensions. Default `128` (the paper; World Models uses 32).
    pub latent: usize,
    /// Frames per training batch, drawn uniformly from the dataset. Default `128` (the paper).
    pub batch: usize,
    /// Training batches (Adam steps). Default `5000` (the paper).
    pub batches: u64,
    /// Adam learning rate. Default `1e-4` (World Models'; the paper does not give one).
    pub learning_rate: f64,
    /// Weight of the KL term: `loss = Σ(x̂ − x)² + kl_weight · max(KL, kl_tolerance · latent)`.
    /// Default `1.0` (the standard VAE loss the paper uses).
    pub kl_weight: f64,
    /// KL floor per latent dimension (World Models' "kl_tolerance", 0.5 there), applied to the
    /// batch mean: while the mean KL is below `kl_tolerance · latent` the KL term has no
    /// gradient. Default `0.0` (no floor: the paper's standard loss).
    pub kl_tolerance: f64,
    /// Frames shown in `reconstructions.png` (inputs above, reconstructions below). Default `8`.
    pub preview: usize,
    /// Batches between rows of `loss.csv` (each row holds the means over those batches).
    /// Default `10`.
    pub log_every: u64,
    /// What the fitted VAE gives as `Z(frame)` when used as an abstraction: `Mean` (μ, default:
    /// a deterministic potential) or `Sample` (μ + σ·ε, seeded by the stage that uses it).
    /// The paper does not say.
    pub encode: Encoding,
    /// What the VAE's matrix products compute with, in `fit` and when encoding: `F32`
    /// (default) or `Bf16`. Under `Bf16` every product of the convolutions, transposed
    /// convolutions and linear layers — forward `x · wᵀ`, backward input gradient `dy · w` and
    /// weight gradient `dyᵀ · x`, as under PyTorch's bf16 autocast — takes bf16 operands and
    /// accumulates in f32; master weights, Adam, the loss, bias and gradient sums stay f32. On
    /// a CPU with AVX512-BF16 the products run on it; elsewhere an exact emulator gives the
    /// same bits, slower than `F32` (one warning says so). `RLRT_NN_ISA` forces a path.
    pub precision: Precision,
}

/// What a VAE abstraction returns for a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Encoding {
    /// μ, the mean of `q(z | x)`.
    #[default]
    Mean,
    /// A sample `μ + σ·ε`, `ε ~ N(0, I)`, from `q(z | x)`.
    Sample,
}

impl Default for VaeConfig {
    fn default() -> Self {
        VaeConfig {
            latent: 128,
            batch: 128,
            batches: 5000,
            learning_rate: 1e-4,
            kl_weight: 1.0,
            kl_tolerance: 0.0,
            preview: 8,
            log_every: 10,
            encode: Encoding::Mean,
            precision: Precision::F32,
        }
    }
}

impl Validate for VaeConfig {
    fn validate(&self) -> Result<(), String> {
        if self.latent == 0 {
            return Err("latent must be at least 1".into());
        }
        if self.batch == 0 {
            return Err("batch must be at least 1".into());
        }
        if self.batches == 0 {
            return Err("batches must be at least 1".into());
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return Err(format!(
                "learning_rate must be a positive number, got {}",
                self.learning_rate
            ));
        }
        if !(self.kl_weight.is_finite() && self.kl_weight >= 0.0) {
            return Err(format!(
                "kl_weight must be a non-negative number, got {}",
                self.kl_weight
            ));
        }
        if !(self.kl_tolerance.is_finite() && self.kl_tolerance >= 0.0) {
            return Err(format!(
                "kl_tolerance must be a non-negative number, got {}",
                self.kl_tolerance
            ));
        }
        if self.log_every == 0 {
            return Err("log_every must be at least 1".into());
        }
        Ok(())
    }
}

impl AbstractionConfig for VaeConfig {
    fn fit(&self, ctx: &FitContext<'_>) -> rlrt_core::Result<()> {
        fit::fit(self, ctx)
    }

    fn load(
        &self,
        dir: &Path,
        ctx: &BuildContext<'_>,
    ) -> rlrt_core::Result<Box<dyn rlrt_core::Abstraction>> {
        let vae = VaeAbstraction::load(&dir.join(CHECKPOINT), self.latent)?
            .with_precision(self.precision)?;
        Ok(Box::new(match self.encode {
            Encoding::Mean => vae,
            Encoding::Sample => vae.sampling(ctx.seed),
        }))
    }
}

/// Registers this plugin's components.
pub fn register(r: &mut Registrar<'_>) {
    r.abstraction::<VaeConfig>(
        "Vae",
        "World Models convolutional VAE on 64x64x3 frames; encodes to the mean latent (μ)",
    );
}

rlrt_core::export_plugin!(register);
