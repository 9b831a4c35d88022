//! `Sequential`: a chain of layers that runs as a single dfdx op.
//!
//! Between its layers, activations stay plain buffers: the only copies are the input read from
//! dfdx and the output handed back. The backward pass walks the layers in reverse.

use dfdx::prelude::*;

use super::autograd;
use super::layer::Layer;
use crate::bf16::Isa;
use crate::float::Float;
use crate::kernels::layout::ImageLayout;
use crate::param::Param;
use crate::threads;

/// A batch of outputs (`N × features`) that starts a new dfdx tape.
pub type TapedBatch<E> = Tensor<(usize, usize), E, Cpu, OwnedTape<E, Cpu>>;

/// Layers applied in order to batches of flat samples (`N × in_len` → `N × out_len`; images are
/// row-major `C × H × W` inside a sample).
#[derive(Debug, Clone)]
pub struct Sequential<E> {
    layers: Vec<Layer<E>>,
}

impl<E: Float> Sequential<E> {
    /// Chains `layers`; fails when a layer's output size is not the next one's input size.
    pub fn new(layers: Vec<Layer<E>>) -> anyhow::Result<Sequential<E>> {
        anyhow::ensure!(!layers.is_empty(), "a Sequential needs at least one layer");
        for pair in layers.windows(2) {
            let (a, b) = (pair[0].operation(), pair[1].operation());
            anyhow::ensure!(
                a.out_len() == b.in_len(),
                "layer {} produces {} values per sample, {} expects {}",
                pair[0].weight().name(),
                a.out_len(),
                pair[1].weight().name(),
                b.in_len()
            );
        }
        let mut layers = layers;
        // Between two (transposed) convolutions, images stay channels-last (`kernels::layout`).
        for i in 1..layers.len() {
            let (a, b) = (layers[i - 1].operation(), layers[i].operation());
            if a.takes_images() && b.takes_images() && a.channels_last_pays() {
                let (input, _) = layers[i - 1].layouts();
                layers[i - 1].set_layouts((input, ImageLayout::ChannelsLast));
                let (_, output) = layers[i].layouts();
                layers[i].set_layouts((ImageLayout::ChannelsLast, output));
            }
        }
        Ok(Sequential { layers })
    }

    /// Elements of one input sample.
    pub fn in_len(&self) -> usize {
        self.layers[0].operation().in_len()
    }

    /// Elements of one output sample.
    pub fn out_len(&self) -> usize {
        self.layers[self.layers.len() - 1].operation().out_len()
    }

    /// The layers.
    pub fn layers(&self) -> &[Layer<E>] {
        &self.layers
    }

    /// Runs every layer's products on `isa` ([`Layer::set_isa`]).
    pub fn set_isa(&mut self, isa: Isa) -> anyhow::Result<()> {
        self.layers.iter_mut().try_for_each(|l| l.set_isa(isa))
    }

    /// The path the layers' products run on (the first layer's; [`Sequential::set_isa`] sets
    /// all alike).
    pub fn isa(&self) -> Isa {
        self.layers[0].isa()
    }

    /// All parameters, layer by layer (`weight` then `bias`).
    pub fn params(&self) -> Vec<&Param<E>> {
        self.layers.iter().flat_map(|l| l.params()).collect()
    }

    /// All parameters, mutably, in the order of [`Sequential::params`].
    pub fn params_mut(&mut self) -> Vec<&mut Param<E>> {
        self.layers
            .iter_mut()
            .flat_map(|l| l.params_mut())
            .collect()
    }

    /// Sets every parameter gradient to zero.
    pub fn zero_grad(&self) {
        self.params().iter().for_each(|p| p.zero_grad());
    }

    /// Prepends `prefix.` to every parameter name.
    pub fn prefix_names(&mut self, prefix: &str) {
        self.layers.iter_mut().for_each(|l| l.prefix_names(prefix));
    }

    /// The output for a batch of samples on plain buffers (no autograd, no weight copies).
    pub fn predict(&self, x: &[E]) -> Vec<E> {
        threads::run(|| {
            let mut h = self.layers[0].forward_buf(x);
            for layer in &self.layers[1..] {
                h = layer.forward_buf(&h);
            }
            h
        })
    }

    /// The output for a batch `N × in_len` as a dfdx op: when `x` carries a tape, the backward
    /// pass accumulates every parameter's gradient, and `x`'s gradient if `input_grad`.
    pub fn forward<T: Tape<E, Cpu>>(
        &self,
        x: Tensor<(usize, usize), E, Cpu, T>,
        input_grad: bool,
    ) -> Tensor<(usize, usize), E, Cpu, T> {
        let (n, f) = *x.shape();
        assert_eq!(
            f,
            self.in_len(),
            "Sequential: input features do not match the first layer"
        );
        autograd::apply(x, (n, self.out_len()), |xs, taped| {
            if !taped {
                return (self.predict(&xs), None);
            }
            let (out, backward) = self.traced_forward(xs, input_grad);
            (out, Some(backward))
        })
    }

    /// The output for a batch of plain data `x` (`N · in_len` elements, moved in: no copy) as
    /// the start of a new dfdx tape; its backward pass accumulates the parameter gradients.
    pub fn forward_data(&self, x: Vec<E>) -> TapedBatch<E> {
        self.forward_data_alongside(x, || ()).0
    }

    /// [`Sequential::forward_data`] with `other` run at the same time on the worker threads (for
    /// DQN: the target network's forward pass beside the online one's), returning both results.
    /// The two share the threads by work stealing instead of taking turns, which keeps both
    /// threads busy where one layer alone does not split evenly. Results do not depend on the
    /// interleaving.
    pub fn forward_data_alongside<R: Send>(
        &self,
        x: Vec<E>,
        other: impl FnOnce() -> R + Send,
    ) -> (TapedBatch<E>, R) {
        let n = x.len() / self.in_len();
        assert_eq!(
            x.len(),
            n * self.in_len(),
            "Sequential: input length is not a multiple of in_len"
        );
        let ((out, backward), r) =
            threads::run(|| rayon::join(|| self.traced_forward(x, false), other));
        let t = autograd::leaf((n, self.out_len()), out, move |dy| {
            backward(dy);
        });
        (t, r)
    }

    /// Runs the layers keeping every activation; returns the output and the backward function
    /// (output gradient → input gradient, if `input_grad`).
    fn traced_forward(
        &self,
        x: Vec<E>,
        input_grad: bool,
    ) -> (
        Vec<E>,
        impl FnOnce(Vec<E>) -> Option<Vec<E>> + Send + 'static,
    ) {
        let acts = threads::run(|| {
            let mut acts = vec![x];
            for layer in &self.layers {
                let y = layer.forward_buf(&acts[acts.len() - 1]);
                acts.push(y);
            }
            acts
        });
        let out = acts[acts.len() - 1].clone();
        let handles: Vec<_> = self.layers.iter().map(|l| l.backward_handle()).collect();
        let backward = move |dy: Vec<E>| {
            threads::run(move || {
                let mut dy = Some(dy);
                for (i, handle) in handles.iter().enumerate().rev() {
                    let needs_dx = i > 0 || input_grad;
                    dy = handle.backward(
                        &acts[i],
                        &acts[i + 1],
                        dy.take().expect("gradient"),
                        needs_dx,
                    );
                    if dy.is_none() {
                        break;
                    }
                }
                dy
            })
        };
        (out, backward)
    }
}
