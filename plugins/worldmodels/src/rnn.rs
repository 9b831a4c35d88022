//! The MDN-RNN: an [`Lstm`] over `[z_t, a_t]` and an [`MdnHead`] predicting `z_{t+1}`.
//!
//! [`MdnRnn::loss_and_grads`] is the training objective: the mixture negative log-likelihood of
//! the next latent, averaged over the unmasked steps of a batch and over latent dimensions (so it
//! is "nats per latent dimension"), with its exact gradient by backpropagation through time.
//! [`MdnRnn::step`] is what the controller uses: it advances `h` by one `[z, a]`.

use crate::lstm::{Lstm, LstmGrads, LstmState};
use crate::mdn::{mixture_nll, MdnGrads, MdnHead};
use anyhow::{ensure, Context};
use rlrt_nn::{Float, Tensors};
use std::path::Path;

/// An MDN-RNN's weights.
#[derive(Debug, Clone, PartialEq)]
pub struct MdnRnn<E> {
    /// Latent width `D` (the VAE's).
    pub z_dim: usize,
    /// Width of the action encoding (the number of discrete actions, one-hot).
    pub action_dim: usize,
    /// The recurrent layer over `[z, a]`.
    pub lstm: Lstm<E>,
    /// The mixture head over `h`.
    pub head: MdnHead<E>,
}

/// Gradients of an [`MdnRnn`].
#[derive(Debug, Clone, PartialEq)]
pub struct MdnRnnGrads<E> {
    /// The LSTM's.
    pub lstm: LstmGrads<E>,
    /// The head's.
    pub head: MdnGrads<E>,
}

impl<E: Float> MdnRnnGrads<E> {
    /// The gradient buffers in [`MdnRnn::params_mut`]'s order.
    pub fn parts(&self) -> [&Vec<E>; 5] {
        [
            &self.lstm.wx,
            &self.lstm.wh,
            &self.lstm.b,
            &self.head.w,
            &self.head.b,
        ]
    }

    /// Mutable gradient buffers, in [`MdnRnn::params_mut`]'s order.
    pub fn parts_mut(&mut self) -> [&mut Vec<E>; 5] {
        [
            &mut self.lstm.wx,
            &mut self.lstm.wh,
            &mut self.lstm.b,
            &mut self.head.w,
            &mut self.head.b,
        ]
    }
}

/// A batch of training windows, time-major.
#[derive(Debug, Clone, PartialEq)]
pub struct SeqBatch<E> {
    /// Window length `T`.
    pub steps: usize,
    /// Windows `B`.
    pub batch: usize,
    /// Inputs `[z_t, a_t]`, `[T, B, D + A]`.
    pub x: Vec<E>,
    /// Targets `z_{t+1}`, `[T, B, D]`.
    pub target: Vec<E>,
    /// 1 where step `t` of window `b` has a target (same episode), else 0; `[T, B]`.
    pub mask: Vec<E>,
}

impl<E: Float> MdnRnn<E> {
    /// A fresh model; weights uniform in `±1/√hidden` (PyTorch's default for both layers) from
    /// `uniform()` in `[0, 1)`.
    pub fn new(
        z_dim: usize,
        action_dim: usize,
        hidden: usize,
        gaussians: usize,
        mut uniform: impl FnMut() -> f64,
    ) -> Self {
        let bound = 1.0 / (hidden as f64).sqrt();
        let mut init = || E::cast((2.0 * uniform() - 1.0) * bound);
        let lstm = Lstm::new(z_dim + action_dim, hidden, &mut init);
        let head = MdnHead::new(hidden, z_dim, gaussians, &mut init);
        MdnRnn {
            z_dim,
            action_dim,
            lstm,
            head,
        }
    }

    /// Hidden width `H`.
    pub fn hidden(&self) -> usize {
        self.lstm.hidden
    }

    /// Gaussians per latent dimension `K`.
    pub fn gaussians(&self) -> usize {
        self.head.gaussians
    }

    /// The weight buffers: `W_x, W_h, b` of the LSTM, then `W, b` of the head.
    pub fn params_mut(&mut self) -> [&mut Vec<E>; 5] {
        [
            &mut self.lstm.wx,
            &mut self.lstm.wh,
            &mut self.lstm.b,
            &mut self.head.w,
            &mut self.head.b,
        ]
    }

    /// Zero gradients.
    pub fn zero_grads(&self) -> MdnRnnGrads<E> {
        MdnRnnGrads {
            lstm: self.lstm.zero_grads(),
            head: self.head.zero_grads(),
        }
    }

    /// Mean negative log-likelihood per unmasked step and latent dimension, and its gradient.
    pub fn loss_and_grads(&self, batch: &SeqBatch<E>) -> (f64, MdnRnnGrads<E>) {
        let count: f64 = batch.mask.iter().map(|m| m.as_f64()).sum();
        self.scaled_loss_and_grads(batch, 1.0 / (count.max(1.0) * self.z_dim as f64))
    }

    /// `scale` times the summed negative log-likelihood over the unmasked steps and latent
    /// dimensions, and its gradient: the parts of a batch split over threads add up to
    /// [`MdnRnn::loss_and_grads`] of the whole when each uses the whole batch's scale.
    pub fn scaled_loss_and_grads(&self, batch: &SeqBatch<E>, scale: f64) -> (f64, MdnRnnGrads<E>) {
        let (t, b, d) = (batch.steps, batch.batch, self.z_dim);
        let rows = t * b;
        assert_eq!(batch.target.len(), rows * d, "SeqBatch: target size");
        assert_eq!(batch.mask.len(), rows, "SeqBatch: mask size");
        let tape = self.lstm.forward(&batch.x, t, b);
        let h = tape.outputs();
        let y = self.head.forward(h, rows);
        let out = self.head.out();
        let mut dy = vec![E::ZERO; rows * out];
        let mut total = 0.0;
        for r in 0..rows {
            if batch.mask[r].as_f64() == 0.0 {
                continue;
            }
            total += mixture_nll(
                &y[r * out..(r + 1) * out],
                &batch.target[r * d..(r + 1) * d],
                self.head.gaussians,
                Some((&mut dy[r * out..(r + 1) * out], scale)),
            );
        }
        let mut grads = self.zero_grads();
        let dh = self.head.backward(h, &dy, rows, &mut grads.head);
        self.lstm.backward(&tape, &dh, &mut grads.lstm);
        (total * scale, grads)
    }

    /// The loss alone (for evaluation and finite differences).
    pub fn loss(&self, batch: &SeqBatch<E>) -> f64 {
        let (t, b, d) = (batch.steps, batch.batch, self.z_dim);
        let rows = t * b;
        let tape = self.lstm.forward(&batch.x, t, b);
        let y = self.head.forward(tape.outputs(), rows);
        let out = self.head.out();
        let count: f64 = batch.mask.iter().map(|m| m.as_f64()).sum();
        let mut total = 0.0;
        for r in 0..rows {
            if batch.mask[r].as_f64() != 0.0 {
                total += mixture_nll(
                    &y[r * out..(r + 1) * out],
                    &batch.target[r * d..(r + 1) * d],
                    self.head.gaussians,
                    None,
                );
            }
        }
        total / (count.max(1.0) * d as f64)
    }

    /// Advances `state` by the latent `z` and the encoded action `action`.
    pub fn step(&self, z: &[E], action: &[E], state: &mut LstmState<E>) {
        let mut x = Vec::with_capacity(self.z_dim + self.action_dim);
        x.extend_from_slice(z);
        x.extend_from_slice(action);
        self.lstm.step(&x, state);
    }
}

impl MdnRnn<f32> {
    /// Writes the weights as safetensors (with the sizes as metadata).
    pub fn save(&self, path: &Path) -> anyhow::Result<()> {
        let mut t = Tensors::new();
        let (i, h, o) = (self.lstm.input, self.lstm.hidden, self.head.out());
        t.insert("lstm.wx", &[i, 4 * h], self.lstm.wx.clone());
        t.insert("lstm.wh", &[h, 4 * h], self.lstm.wh.clone());
        t.insert("lstm.b", &[4 * h], self.lstm.b.clone());
        t.insert("mdn.w", &[h, o], self.head.w.clone());
        t.insert("mdn.b", &[o], self.head.b.clone());
        t.set_metadata("z_dim", &self.z_dim.to_string());
        t.set_metadata("action_dim", &self.action_dim.to_string());
        t.set_metadata("gaussians", &self.head.gaussians.to_string());
        t.save(path)
    }

    /// Reads what [`MdnRnn::save`] wrote.
    pub fn load(path: &Path) -> anyhow::Result<MdnRnn<f32>> {
        let t = Tensors::load(path).with_context(|| format!("reading {}", path.display()))?;
        let meta = |k: &str| -> anyhow::Result<usize> {
            t.metadata(k)
                .with_context(|| format!("{}: no `{k}` in the metadata", path.display()))?
                .parse()
                .with_context(|| format!("{}: bad `{k}`", path.display()))
        };
        let (z_dim, action_dim, k) = (meta("z_dim")?, meta("action_dim")?, meta("gaussians")?);
        let (shape, _) = t
            .get("lstm.wh")
            .with_context(|| format!("{}: no `lstm.wh`", path.display()))?;
        ensure!(shape.len() == 2, "{}: bad `lstm.wh`", path.display());
        let h = shape[0];
        let (i, o) = (z_dim + action_dim, 3 * z_dim * k);
        Ok(MdnRnn {
            z_dim,
            action_dim,
            lstm: Lstm {
                input: i,
                hidden: h,
                wx: t.get_like("lstm.wx", &[i, 4 * h])?.to_vec(),
                wh: t.get_like("lstm.wh", &[h, 4 * h])?.to_vec(),
                b: t.get_like("lstm.b", &[4 * h])?.to_vec(),
            },
            head: MdnHead {
                hidden: h,
                dims: z_dim,
                gaussians: k,
                w: t.get_like("mdn.w", &[h, o])?.to_vec(),
                b: t.get_like("mdn.b", &[o])?.to_vec(),
            },
        })
    }
}
