//! The fitted VAE as an [`Abstraction`]: `[64, 64, 3]` byte frames to μ, and latents back to
//! frames.

use crate::image::{frame_bytes, frame_shape, push_chw, to_hwc};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rlrt_core::anyhow::{ensure, Context};
use rlrt_core::{Abstraction, Obs, Result, Space};
use rlrt_nn::{Tensors, Vae};
use std::path::Path;

/// Frames encoded per network call (bounds the memory of one call).
const CHUNK: usize = 256;

/// A trained VAE used as the state abstraction `Z`.
///
/// [`Abstraction::encode`] returns **μ**, the mean of `q(z | x)`, unless made [`sampling`]: a
/// potential computed from μ is a deterministic function of the frame.
///
/// [`sampling`]: VaeAbstraction::sampling
pub struct VaeAbstraction {
    vae: Vae,
    /// Draws `ε` for `μ + σ·ε` when the abstraction samples.
    sampler: Option<ChaCha8Rng>,
}

impl VaeAbstraction {
    /// Wraps a VAE.
    pub fn new(vae: Vae) -> VaeAbstraction {
        VaeAbstraction { vae, sampler: None }
    }

    /// The same VAE, encoding to samples `μ + σ·ε` of `q(z | x)` drawn from a stream seeded by `seed`.
    pub fn sampling(self, seed: u64) -> VaeAbstraction {
        VaeAbstraction {
            sampler: Some(ChaCha8Rng::seed_from_u64(seed)),
            ..self
        }
    }

    /// Loads the checkpoint `fit` wrote (`vae.safetensors`), checking its latent size.
    pub fn load(path: &Path, latent: usize) -> Result<VaeAbstraction> {
        let tensors = Tensors::load(path)
            .with_context(|| format!("loading the VAE from {} (was it fitted?)", path.display()))?;
        if let Some(saved) = tensors.metadata("latent") {
            ensure!(
                saved == latent.to_string(),
                "{} holds a VAE with latent {saved}, the config says {latent}",
                path.display()
            );
        }
        crate::ensure_vae_fits(latent, 1)?;
        let mut vae = Vae::new(latent, 0)?;
        vae.load_tensors("", &tensors)
            .with_context(|| format!("loading {}", path.display()))?;
        Ok(VaeAbstraction::new(vae))
    }

    /// The same abstraction with its products in `precision` (see [`Vae::set_precision`]).
    pub fn with_precision(mut self, precision: rlrt_nn::Precision) -> Result<VaeAbstraction> {
        self.vae.set_precision(precision)?;
        Ok(self)
    }

    /// The network.
    pub fn vae(&self) -> &Vae {
        &self.vae
    }
}

impl Abstraction for VaeAbstraction {
    fn input_space(&self) -> Space {
        Space::pixels(&frame_shape())
    }

    fn latent_dim(&self) -> usize {
        self.vae.latent()
    }

    fn encode(&mut self, batch: &[Obs]) -> Result<Vec<Vec<f32>>> {
        let l = self.vae.latent();
        let mut out = Vec::with_capacity(batch.len());
        let mut images = Vec::new();
        for chunk in batch.chunks(CHUNK) {
            images.clear();
            for obs in chunk {
                push_chw(frame_bytes(obs)?, &mut images);
            }
            let (mut z, logvar) = self.vae.encode(&images);
            if let Some(rng) = self.sampler.as_mut() {
                for (z, lv) in z.iter_mut().zip(&logvar) {
                    let eps: f32 = rng.sample(StandardNormal);
                    *z += (0.5 * lv).exp() * eps;
                }
            }
            out.extend(z.chunks_exact(l).map(<[f32]>::to_vec));
        }
        Ok(out)
    }

    fn decode(&mut self, latents: &[Vec<f32>]) -> Result<Option<Vec<Obs>>> {
        let l = self.vae.latent();
        let mut out = Vec::with_capacity(latents.len());
        for chunk in latents.chunks(CHUNK) {
            let mut z = Vec::with_capacity(chunk.len() * l);
            for v in chunk {
                ensure!(
                    v.len() == l,
                    "the VAE decodes latents of length {l}, got {}",
                    v.len()
                );
                z.extend_from_slice(v);
            }
            let images = self.vae.decode(&z);
            out.extend(
                images
                    .chunks_exact(self.vae.image_len())
                    .map(|img| Obs::u8(&frame_shape(), to_hwc(img))),
            );
        }
        Ok(Some(out))
    }
}
