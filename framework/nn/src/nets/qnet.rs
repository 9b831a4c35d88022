//! Q-networks: the Nature CNN (Mnih et al. 2015) on stacked frames, or an MLP on vectors.

use std::path::Path;

use dfdx::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::bf16::{Isa, Precision};
use crate::checkpoint::Tensors;
use crate::kernels::activation::Activation;
use crate::layers::{Conv2d, Layer, Linear, Sequential};
use crate::optim::soft_update;
use crate::param::Param;

/// The architecture of a [`QNetwork`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum QNetSpec {
    /// Nature CNN on `channels × height × width` frames: conv 32 k8 s4 → conv 64 k4 s2 →
    /// conv 64 k3 s1 → linear 512 → `n_actions`, ReLU between. Parameters `conv1`…`conv3`,
    /// `fc1`, `out`.
    NatureCnn {
        /// Stacked frames (e.g. 4).
        channels: usize,
        /// Frame height (e.g. 96).
        height: usize,
        /// Frame width (e.g. 96).
        width: usize,
        /// Number of discrete actions.
        n_actions: usize,
    },
    /// MLP on `inputs` features: linear layers of `hidden` sizes with ReLU, then a linear layer to
    /// `n_actions`. Parameters `fc1`…`fcK`, `out`.
    Mlp {
        /// Input features (e.g. 4 × 128 stacked latents).
        inputs: usize,
        /// Hidden layer sizes.
        hidden: Vec<usize>,
        /// Number of discrete actions.
        n_actions: usize,
    },
}

impl QNetSpec {
    /// The Nature CNN on `4 × 96 × 96` frames with `n_actions` actions.
    pub fn nature_cnn(n_actions: usize) -> QNetSpec {
        QNetSpec::NatureCnn {
            channels: 4,
            height: 96,
            width: 96,
            n_actions,
        }
    }

    /// `(parameters, output elements per batch row)` of each layer, computed from the spec alone
    /// (nothing is allocated), for memory estimates before a network is built.
    pub fn layer_sizes(&self) -> Vec<(u128, u128)> {
        match self {
            QNetSpec::NatureCnn {
                channels,
                height,
                width,
                n_actions,
            } => {
                let out = |size: usize, k: usize, s: usize| size.saturating_sub(k) / s + 1;
                let (h1, w1) = (out(*height, 8, 4), out(*width, 8, 4));
                let (h2, w2) = (out(h1, 4, 2), out(w1, 4, 2));
                let (h3, w3) = (out(h2, 3, 1), out(w2, 3, 1));
                let (c, n) = (*channels as u128, *n_actions as u128);
                let flat = 64 * (h3 * w3) as u128;
                vec![
                    (c * 32 * 64 + 32, 32 * (h1 * w1) as u128),
                    (32 * 64 * 16 + 64, 64 * (h2 * w2) as u128),
                    (64 * 64 * 9 + 64, flat),
                    (flat * 512 + 512, 512),
                    (512 * n + n, n),
                ]
            }
            QNetSpec::Mlp {
                inputs,
                hidden,
                n_actions,
            } => {
                let mut v = Vec::new();
                let mut width = *inputs as u128;
                for &h in hidden.iter().chain(std::iter::once(n_actions)) {
                    let h = h as u128;
                    v.push((width * h + h, h));
                    width = h;
                }
                v
            }
        }
    }

    /// Number of actions.
    pub fn n_actions(&self) -> usize {
        match self {
            QNetSpec::NatureCnn { n_actions, .. } | QNetSpec::Mlp { n_actions, .. } => *n_actions,
        }
    }

    fn build(&self, seed: u64) -> anyhow::Result<Sequential<f32>> {
        let rng = &mut ChaCha8Rng::seed_from_u64(seed);
        let relu = Activation::Relu;
        let layers: Vec<Layer<f32>> = match *self {
            QNetSpec::NatureCnn {
                channels,
                height,
                width,
                n_actions,
            } => {
                let c1 = Conv2d::new("conv1", channels, 32, (height, width), 8, 4, 0, relu, rng)?;
                let g1 = c1.geometry();
                let c2 = Conv2d::new("conv2", 32, 64, (g1.out_h, g1.out_w), 4, 2, 0, relu, rng)?;
                let g2 = c2.geometry();
                let c3 = Conv2d::new("conv3", 64, 64, (g2.out_h, g2.out_w), 3, 1, 0, relu, rng)?;
                let g3 = c3.geometry();
                let fc1 = Linear::new("fc1", 64 * g3.positions(), 512, relu, rng);
                let out = Linear::new("out", 512, n_actions, Activation::Identity, rng);
                vec![c1.into(), c2.into(), c3.into(), fc1.into(), out.into()]
            }
            QNetSpec::Mlp {
                inputs,
                ref hidden,
                n_actions,
            } => {
                let mut layers = Vec::new();
                let mut width = inputs;
                for (i, &h) in hidden.iter().enumerate() {
                    layers.push(Linear::new(&format!("fc{}", i + 1), width, h, relu, rng).into());
                    width = h;
                }
                layers.push(Linear::new("out", width, n_actions, Activation::Identity, rng).into());
                layers
            }
        };
        Sequential::new(layers)
    }
}

/// A Q-network: maps a batch of flat observations (`N × obs_len`, frames row-major `C × H × W`)
/// to action values (`N × n_actions`).
#[derive(Debug, Clone)]
pub struct QNetwork {
    spec: QNetSpec,
    net: Sequential<f32>,
    precision: Precision,
}

impl QNetwork {
    /// A network with PyTorch's default initialisation drawn from `seed`.
    pub fn new(spec: &QNetSpec, seed: u64) -> anyhow::Result<QNetwork> {
        Ok(QNetwork {
            spec: spec.clone(),
            net: spec.build(seed)?,
            precision: Precision::F32,
        })
    }

    /// Runs the products of every layer, forward and backward, in `precision` on the path
    /// [`crate::bf16::isa_for`] picks (an error for a forced path this CPU lacks, or a bad
    /// `RLRT_NN_ISA`). Parameters stay f32 either way.
    pub fn set_precision(&mut self, precision: Precision) -> anyhow::Result<()> {
        let isa = crate::bf16::isa_for(precision)?;
        self.net.set_isa(isa)?;
        self.precision = precision;
        Ok(())
    }

    /// The precision of the products ([`Precision::F32`] unless set).
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// The path the products run on (its [`Isa::name`] is what reports show).
    pub fn isa(&self) -> Isa {
        self.net.isa()
    }

    /// The architecture.
    pub fn spec(&self) -> &QNetSpec {
        &self.spec
    }

    /// Elements of one observation.
    pub fn obs_len(&self) -> usize {
        self.net.in_len()
    }

    /// Number of actions.
    pub fn n_actions(&self) -> usize {
        self.net.out_len()
    }

    /// The layers.
    pub fn net(&self) -> &Sequential<f32> {
        &self.net
    }

    /// Action values for a batch of observations (`obs.len() = N · obs_len`), row-major
    /// `N × n_actions`; no autograd, no weight copies.
    pub fn q_values(&self, obs: &[f32]) -> Vec<f32> {
        assert_eq!(
            obs.len() % self.obs_len(),
            0,
            "observation batch length is not a multiple of obs_len"
        );
        self.net.predict(obs)
    }

    /// Action values as a dfdx op: when `obs` carries a tape, backward accumulates the parameter
    /// gradients (see [`QNetwork::zero_grad`]). No input gradient is computed.
    pub fn forward<T: Tape<f32, Cpu>>(
        &self,
        obs: Tensor<(usize, usize), f32, Cpu, T>,
    ) -> Tensor<(usize, usize), f32, Cpu, T> {
        self.net.forward(obs, false)
    }

    /// All parameters (PyTorch names).
    pub fn params(&self) -> Vec<&Param<f32>> {
        self.net.params()
    }

    /// All parameters, mutably.
    pub fn params_mut(&mut self) -> Vec<&mut Param<f32>> {
        self.net.params_mut()
    }

    /// Sets all gradients to zero.
    pub fn zero_grad(&self) {
        self.net.zero_grad()
    }

    /// `self ← (1 − τ)·self + τ·online` (soft target update; τ = 1 copies).
    pub fn soft_update(&mut self, online: &QNetwork, tau: f32) {
        soft_update(&mut self.net.params_mut(), &online.net.params(), tau);
    }

    /// Adds the parameters to a checkpoint under `prefix` (e.g. `"online."`, or `""`).
    pub fn to_tensors(&self, prefix: &str, out: &mut Tensors) {
        out.insert_params(prefix, &self.params());
    }

    /// Sets the parameters from a checkpoint written by [`QNetwork::to_tensors`].
    pub fn load_tensors(&mut self, prefix: &str, from: &Tensors) -> anyhow::Result<()> {
        from.load_params(prefix, &mut self.params_mut())
    }

    /// Saves the parameters as safetensors with PyTorch `state_dict` names.
    pub fn save_safetensors(&self, path: impl AsRef<Path>) -> anyhow::Result<()> {
        let mut t = Tensors::new();
        self.to_tensors("", &mut t);
        t.save(path)
    }

    /// Loads parameters saved by [`QNetwork::save_safetensors`] (or by PyTorch with the same names).
    pub fn load_safetensors(&mut self, path: impl AsRef<Path>) -> anyhow::Result<()> {
        self.load_tensors("", &Tensors::load(path)?)
    }
}

/// Index of the largest value (first among ties; NaN never wins, 0 for an all-NaN row): the
/// greedy action of a row of action values.
pub fn argmax(values: &[f32]) -> usize {
    let mut best = 0;
    for (i, v) in values.iter().enumerate() {
        if *v > values[best] || values[best].is_nan() && !v.is_nan() {
            best = i;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layer_sizes_count_the_parameters_the_built_network_has() {
        let specs = [
            QNetSpec::nature_cnn(20),
            QNetSpec::NatureCnn {
                channels: 3,
                height: 64,
                width: 80,
                n_actions: 5,
            },
            QNetSpec::Mlp {
                inputs: 7,
                hidden: vec![16, 9],
                n_actions: 3,
            },
        ];
        for spec in specs {
            let built: usize = QNetwork::new(&spec, 0)
                .unwrap()
                .params()
                .iter()
                .map(|p| p.len())
                .sum();
            let sizes = spec.layer_sizes();
            let counted: u128 = sizes.iter().map(|l| l.0).sum();
            assert_eq!(counted, built as u128, "{spec:?}");
            assert_eq!(
                sizes.last().unwrap().1,
                spec.n_actions() as u128,
                "{spec:?}"
            );
        }
    }
}
