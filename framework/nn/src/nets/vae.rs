//! The World Models convolutional VAE (Ha & Schmidhuber 2018) on `3 × 64 × 64` images in `[0, 1]`.
//!
//! Encoder: conv 32, 64, 128, 256 (k4 s2, ReLU) → flatten 1024 → μ, log σ² (linear each).
//! Decoder: linear 1024 (ReLU) → `1024 × 1 × 1` → transposed conv 128 k5, 64 k5, 32 k6 (ReLU),
//! 3 k6 (sigmoid), all stride 2. Parameter names: `encoder.conv1`…`conv4`, `encoder.fc_mu`,
//! `encoder.fc_logvar`, `decoder.fc1`, `decoder.deconv1`…`deconv4` (`.weight`, `.bias`).

use std::path::Path;

use dfdx::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::bf16::{Isa, Precision};
use crate::checkpoint::Tensors;
use crate::kernels::activation::Activation;
use crate::layers::{Conv2d, ConvTranspose2d, Layer, Linear, Sequential};
use crate::optim::Adam;
use crate::param::Param;

/// Image channels the VAE takes.
pub const VAE_IMAGE_CHANNELS: usize = 3;
/// Image height and width the VAE takes.
pub const VAE_IMAGE_SIZE: usize = 64;

/// The terms of a VAE loss, averaged over the batch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VaeLoss {
    /// `recon + kl_weight · kl`.
    pub total: f32,
    /// Sum of squared pixel errors per image.
    pub recon: f32,
    /// `KL(q(z|x) ‖ N(0, I))` per image.
    pub kl: f32,
}

/// The World Models VAE with a latent size chosen at construction.
#[derive(Debug, Clone)]
pub struct Vae {
    latent: usize,
    encoder: Sequential<f32>,
    decoder: Sequential<f32>,
    precision: Precision,
}

const ENCODER_HEAD: &str = "encoder.fc";

impl Vae {
    /// A VAE with `latent` dimensions (128 for LPSA, 32 for World Models), PyTorch-initialised
    /// from `seed`.
    pub fn new(latent: usize, seed: u64) -> anyhow::Result<Vae> {
        let rng = &mut ChaCha8Rng::seed_from_u64(seed);
        let relu = Activation::Relu;
        let mut enc: Vec<Layer<f32>> = Vec::new();
        let (mut c, mut hw) = (VAE_IMAGE_CHANNELS, VAE_IMAGE_SIZE);
        for (i, out) in [32, 64, 128, 256].into_iter().enumerate() {
            let conv = Conv2d::new(
                &format!("conv{}", i + 1),
                c,
                out,
                (hw, hw),
                4,
                2,
                0,
                relu,
                rng,
            )?;
            hw = conv.geometry().out_h;
            c = out;
            enc.push(conv.into());
        }
        let features = c * hw * hw;
        anyhow::ensure!(
            features == 1024,
            "encoder features {features}, expected 1024"
        );
        // μ and log σ² as one product; saved as two PyTorch linears (fc_mu, fc_logvar).
        enc.push(Linear::new("fc", features, 2 * latent, Activation::Identity, rng).into());
        let mut encoder = Sequential::new(enc)?;
        encoder.prefix_names("encoder");

        let mut dec: Vec<Layer<f32>> = vec![Linear::new("fc1", latent, 1024, relu, rng).into()];
        let (mut c, mut hw) = (1024, 1);
        for (i, (out, k)) in [(128, 5), (64, 5), (32, 6), (VAE_IMAGE_CHANNELS, 6)]
            .into_iter()
            .enumerate()
        {
            let act = if i == 3 { Activation::Sigmoid } else { relu };
            let deconv = ConvTranspose2d::new(
                &format!("deconv{}", i + 1),
                c,
                out,
                (hw, hw),
                k,
                2,
                0,
                act,
                rng,
            )?;
            hw = deconv.geometry().height;
            c = out;
            dec.push(deconv.into());
        }
        anyhow::ensure!(
            hw == VAE_IMAGE_SIZE,
            "decoder output {hw}x{hw}, expected {VAE_IMAGE_SIZE}"
        );
        let mut decoder = Sequential::new(dec)?;
        decoder.prefix_names("decoder");
        Ok(Vae {
            latent,
            encoder,
            decoder,
            precision: Precision::F32,
        })
    }

    /// Runs the products of every layer of encoder and decoder, forward and backward, in
    /// `precision` on the path [`crate::bf16::isa_for`] picks (an error for a forced path this
    /// CPU lacks, or a bad `RLRT_NN_ISA`). Parameters, the loss and Adam stay f32.
    pub fn set_precision(&mut self, precision: Precision) -> anyhow::Result<()> {
        let isa = crate::bf16::isa_for(precision)?;
        self.encoder.set_isa(isa)?;
        self.decoder.set_isa(isa)?;
        self.precision = precision;
        Ok(())
    }

    /// The precision of the products ([`Precision::F32`] unless set).
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// The path the products run on (its [`Isa::name`] is what reports show).
    pub fn isa(&self) -> Isa {
        self.encoder.isa()
    }

    /// Latent dimensions.
    pub fn latent(&self) -> usize {
        self.latent
    }

    /// Elements of one image: `3 · 64 · 64`.
    pub fn image_len(&self) -> usize {
        self.encoder.in_len()
    }

    /// μ and log σ² (each `N × latent`) for a batch of images (`N × 3 × 64 × 64`, row-major).
    pub fn encode(&self, images: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let h = self.encoder.predict(images);
        let l = self.latent;
        let (mut mu, mut logvar) = (
            Vec::with_capacity(h.len() / 2),
            Vec::with_capacity(h.len() / 2),
        );
        for row in h.chunks(2 * l) {
            mu.extend_from_slice(&row[..l]);
            logvar.extend_from_slice(&row[l..]);
        }
        (mu, logvar)
    }

    /// Images (`N × 3 × 64 × 64`, in `(0, 1)`) for a batch of latents (`N × latent`).
    pub fn decode(&self, z: &[f32]) -> Vec<f32> {
        self.decoder.predict(z)
    }

    /// The encoder as a dfdx op: `N × image_len` → `N × 2·latent` (μ then log σ² per row).
    pub fn encoder_forward<T: Tape<f32, Cpu>>(
        &self,
        x: Tensor<(usize, usize), f32, Cpu, T>,
    ) -> Tensor<(usize, usize), f32, Cpu, T> {
        self.encoder.forward(x, false)
    }

    /// The decoder as a dfdx op: `N × latent` → `N × image_len`, gradient flowing into `z`.
    pub fn decoder_forward<T: Tape<f32, Cpu>>(
        &self,
        z: Tensor<(usize, usize), f32, Cpu, T>,
    ) -> Tensor<(usize, usize), f32, Cpu, T> {
        self.decoder.forward(z, true)
    }

    /// The VAE loss on a batch of images with the reparameterisation noise `eps` (`N × latent`,
    /// standard normal): `Σ (x̂ − x)² + kl_weight · KL`, both per image, averaged over the batch.
    /// Returns the loss on a tape (call `.backward()` to accumulate parameter gradients) and its
    /// terms.
    pub fn loss(
        &self,
        images: Vec<f32>,
        eps: Vec<f32>,
        kl_weight: f32,
    ) -> (Tensor<Rank0, f32, Cpu, OwnedTape<f32, Cpu>>, VaeLoss) {
        let l = self.latent;
        let n = images.len() / self.image_len();
        assert_eq!(
            images.len(),
            n * self.image_len(),
            "image batch length is not a multiple of image_len"
        );
        assert_eq!(eps.len(), n * l, "eps must have N x latent elements");
        let dev = Cpu::default();
        let target = dev.tensor_from_vec(images.clone(), (n, self.image_len()));
        let h = self.encoder.forward_data(images);
        let mu = h.with_empty_tape().slice((.., 0..l));
        let logvar = h.slice((.., l..2 * l));
        let std = (logvar.with_empty_tape() * 0.5).exp();
        let z = mu.with_empty_tape() + std * dev.tensor_from_vec(eps, (n, l));
        let recon = self.decoder.forward(z, true);
        let scale = 1.0 / n as f32;
        let recon_loss = (recon - target).square().sum::<Rank0, _>() * scale;
        let kl = ((logvar.with_empty_tape().exp() + mu.square() - logvar - 1.0) * 0.5)
            .sum::<Rank0, _>()
            * scale;
        let (recon_v, kl_v) = (recon_loss.as_vec()[0], kl.as_vec()[0]);
        let total = recon_loss + kl * kl_weight;
        let stats = VaeLoss {
            total: total.as_vec()[0],
            recon: recon_v,
            kl: kl_v,
        };
        (total, stats)
    }

    /// One training step: zero gradients, loss, backward, Adam.
    pub fn train_step(
        &mut self,
        adam: &mut Adam,
        images: Vec<f32>,
        eps: Vec<f32>,
        kl_weight: f32,
    ) -> VaeLoss {
        self.zero_grad();
        let (loss, stats) = self.loss(images, eps, kl_weight);
        let _ = loss.backward();
        adam.step(&mut self.params_mut());
        stats
    }

    /// All parameters: encoder then decoder (the encoder head is one `2·latent × 1024` tensor
    /// here, `encoder.fc`; checkpoints split it).
    pub fn params(&self) -> Vec<&Param<f32>> {
        let mut p = self.encoder.params();
        p.extend(self.decoder.params());
        p
    }

    /// All parameters, mutably.
    pub fn params_mut(&mut self) -> Vec<&mut Param<f32>> {
        let mut p = self.encoder.params_mut();
        p.extend(self.decoder.params_mut());
        p
    }

    /// Sets all gradients to zero.
    pub fn zero_grad(&self) {
        self.encoder.zero_grad();
        self.decoder.zero_grad();
    }

    /// Adds the parameters under `prefix` with PyTorch names (the head split into `fc_mu` and
    /// `fc_logvar`).
    pub fn to_tensors(&self, prefix: &str, out: &mut Tensors) {
        let l = self.latent;
        for p in self.params() {
            match p.name().strip_prefix(ENCODER_HEAD) {
                Some(suffix) => {
                    let half = p.len() / 2;
                    let mut shape = p.shape().to_vec();
                    shape[0] = l;
                    out.insert(
                        &format!("{prefix}encoder.fc_mu{suffix}"),
                        &shape,
                        p.value()[..half].to_vec(),
                    );
                    out.insert(
                        &format!("{prefix}encoder.fc_logvar{suffix}"),
                        &shape,
                        p.value()[half..].to_vec(),
                    );
                }
                None => out.insert(
                    &format!("{prefix}{}", p.name()),
                    p.shape(),
                    p.value().to_vec(),
                ),
            }
        }
    }

    /// Sets the parameters from tensors written by [`Vae::to_tensors`].
    pub fn load_tensors(&mut self, prefix: &str, from: &Tensors) -> anyhow::Result<()> {
        let l = self.latent;
        for p in self.params_mut() {
            let name = p.name().to_string();
            match name.strip_prefix(ENCODER_HEAD) {
                Some(suffix) => {
                    let mut shape = p.shape().to_vec();
                    shape[0] = l;
                    let mu = from.get_like(&format!("{prefix}encoder.fc_mu{suffix}"), &shape)?;
                    let lv =
                        from.get_like(&format!("{prefix}encoder.fc_logvar{suffix}"), &shape)?;
                    let v = p.value_mut();
                    v[..mu.len()].copy_from_slice(mu);
                    v[mu.len()..].copy_from_slice(lv);
                }
                None => {
                    let data = from.get_like(&format!("{prefix}{name}"), p.shape())?;
                    p.value_mut().copy_from_slice(data);
                }
            }
        }
        Ok(())
    }

    /// Saves the parameters as safetensors with PyTorch names.
    pub fn save_safetensors(&self, path: impl AsRef<Path>) -> anyhow::Result<()> {
        let mut t = Tensors::new();
        self.to_tensors("", &mut t);
        t.save(path)
    }

    /// Loads parameters saved by [`Vae::save_safetensors`].
    pub fn load_safetensors(&mut self, path: impl AsRef<Path>) -> anyhow::Result<()> {
        self.load_tensors("", &Tensors::load(path)?)
    }
}

/// `n` standard-normal samples (`rand_distr`'s `StandardNormal`), for the reparameterisation
/// noise.
pub fn standard_normal(n: usize, rng: &mut impl Rng) -> Vec<f32> {
    rng.sample_iter(rand_distr::StandardNormal)
        .take(n)
        .collect()
}
