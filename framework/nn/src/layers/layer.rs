//! The core every layer shares: what it computes, its fused activation, `weight` and `bias`.

use std::sync::{Arc, Mutex};

use dfdx::prelude::{Cpu, Shape, Tape, Tensor};
use rand::Rng;

use super::autograd;
use crate::bf16::Isa;
use crate::float::Float;
use crate::kernels::activation::Activation;
use crate::kernels::conv::{conv2d_backward, conv2d_forward, MANY_POSITIONS};
use crate::kernels::conv_transpose::{conv_transpose2d_backward, conv_transpose2d_forward};
use crate::kernels::geometry::ConvGeometry;
use crate::kernels::layout::ImageLayout;
use crate::kernels::linear::{linear_backward, linear_forward};
use crate::param::Param;
use crate::threads;

/// What a layer computes, with its fixed sizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Operation {
    /// 2-D convolution of a `geometry.channels × height × width` image into `out_channels` planes;
    /// weight `out_channels × channels × k × k` (PyTorch `Conv2d`).
    Conv2d {
        /// The convolution's input geometry.
        geometry: ConvGeometry,
        /// Output channels.
        out_channels: usize,
    },
    /// 2-D transposed convolution of `in_channels × out_h × out_w` into the image described by
    /// `geometry` (the adjoint convolution's input); weight `in_channels × channels × k × k`
    /// (PyTorch `ConvTranspose2d`).
    ConvTranspose2d {
        /// The geometry of the adjoint convolution (output image → input positions).
        geometry: ConvGeometry,
        /// Input channels.
        in_channels: usize,
    },
    /// `x · wᵀ + b`; weight `out_features × in_features` (PyTorch `Linear`).
    Linear {
        /// Input features.
        in_features: usize,
        /// Output features.
        out_features: usize,
    },
}

impl Operation {
    /// Elements of one input sample.
    pub fn in_len(&self) -> usize {
        match *self {
            Operation::Conv2d { geometry, .. } => geometry.input_len(),
            Operation::ConvTranspose2d {
                geometry,
                in_channels,
            } => in_channels * geometry.positions(),
            Operation::Linear { in_features, .. } => in_features,
        }
    }

    /// Elements of one output sample.
    pub fn out_len(&self) -> usize {
        match *self {
            Operation::Conv2d {
                geometry,
                out_channels,
            } => out_channels * geometry.positions(),
            Operation::ConvTranspose2d { geometry, .. } => geometry.input_len(),
            Operation::Linear { out_features, .. } => out_features,
        }
    }

    /// The PyTorch shapes of `weight` and `bias`.
    pub fn param_shapes(&self) -> (Vec<usize>, Vec<usize>) {
        match *self {
            Operation::Conv2d {
                geometry: g,
                out_channels,
            } => (
                vec![out_channels, g.channels, g.kernel, g.kernel],
                vec![out_channels],
            ),
            Operation::ConvTranspose2d {
                geometry: g,
                in_channels,
            } => (
                vec![in_channels, g.channels, g.kernel, g.kernel],
                vec![g.channels],
            ),
            Operation::Linear {
                in_features,
                out_features,
            } => (vec![out_features, in_features], vec![out_features]),
        }
    }

    /// PyTorch's `fan_in` for the default initialisation (dimension 1 of the weight times the
    /// kernel area, also for transposed convolutions).
    fn fan_in(&self) -> usize {
        let (w, _) = self.param_shapes();
        w[1..].iter().product()
    }

    /// `y = act(op(x))` for `n` samples with the given weight and bias, products on `isa`;
    /// images of a convolution in the given (input, output) layouts (a `Linear` ignores them).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn forward<E: Float>(
        &self,
        isa: Isa,
        act: Activation,
        (x_layout, y_layout): (ImageLayout, ImageLayout),
        w: &[E],
        b: &[E],
        x: &[E],
        y: &mut [E],
    ) {
        match *self {
            Operation::Conv2d { geometry, .. } => {
                conv2d_forward(isa, &geometry, x, x_layout, w, b, act, y, y_layout)
            }
            Operation::ConvTranspose2d { geometry, .. } => {
                conv_transpose2d_forward(isa, &geometry, x, x_layout, w, b, act, y, y_layout)
            }
            Operation::Linear { .. } => linear_forward(isa, x, w, b, act, y),
        }
    }

    /// Whether the operation works on images (a convolution or a transposed one), which may be
    /// channels-last between two such layers.
    pub(crate) fn takes_images(&self) -> bool {
        !matches!(self, Operation::Linear { .. })
    }

    /// Whether this layer's output images may be channels-last: always for a `Conv2d`; for a
    /// `ConvTranspose2d` only from [`MANY_POSITIONS`] input positions on (its weight is
    /// rearranged for channels-last output, which on a layer with few positions costs more than
    /// it saves).
    pub(crate) fn channels_last_pays(&self) -> bool {
        match *self {
            Operation::Conv2d { .. } => true,
            Operation::ConvTranspose2d { geometry, .. } => geometry.positions() >= MANY_POSITIONS,
            Operation::Linear { .. } => false,
        }
    }

    /// Gradients of `op` (before the activation), products on `isa`, see the kernels.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn backward<E: Float>(
        &self,
        isa: Isa,
        (x_layout, y_layout): (ImageLayout, ImageLayout),
        w: &[E],
        x: &[E],
        dy: &[E],
        dx: Option<&mut [E]>,
        dw: &mut [E],
        db: &mut [E],
    ) {
        match *self {
            Operation::Conv2d { geometry, .. } => {
                conv2d_backward(isa, &geometry, x, x_layout, w, dy, y_layout, dx, dw, db)
            }
            Operation::ConvTranspose2d { geometry, .. } => {
                conv_transpose2d_backward(isa, &geometry, x, x_layout, w, dy, y_layout, dx, dw, db)
            }
            Operation::Linear { .. } => linear_backward(isa, x, w, dy, dx, dw, db),
        }
    }
}

/// A layer: an [`Operation`], a fused [`Activation`], and the parameters `weight` and `bias`.
#[derive(Debug, Clone)]
pub struct Layer<E> {
    op: Operation,
    act: Activation,
    weight: Param<E>,
    bias: Param<E>,
    /// Layouts of the input and output images: channels-first, except between two convolutions
    /// of a [`crate::Sequential`] (see [`crate::kernels::layout`]).
    layouts: (ImageLayout, ImageLayout),
    /// The path the forward and backward products run on ([`Isa::F32`] unless set).
    isa: Isa,
}

impl<E: Float> Layer<E> {
    /// A layer named `name` (parameters `name.weight`, `name.bias`), initialised like PyTorch:
    /// weight and bias uniform in `±1/√fan_in`.
    pub fn new(name: &str, op: Operation, act: Activation, rng: &mut impl Rng) -> Layer<E> {
        let (ws, bs) = op.param_shapes();
        let bound = 1.0 / (op.fan_in() as f64).sqrt();
        let weight = Param::uniform(format!("{name}.weight"), &ws, bound, rng);
        let bias = Param::uniform(format!("{name}.bias"), &bs, bound, rng);
        Layer {
            op,
            act,
            weight,
            bias,
            layouts: Default::default(),
            isa: Isa::F32,
        }
    }

    /// The path this layer's products run on.
    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// Runs this layer's products, forward and backward, on `isa` (see [`crate::bf16`]): the
    /// bf16 paths round both operands of every product to bf16 — forward `x · wᵀ` (patches ·
    /// weight for a convolution), backward `dy · w` (input gradient) and `dyᵀ · x` (weight
    /// gradient) — and accumulate in f32; bias, activation and all sums of partial gradients
    /// stay f32. Fails for a bf16 path with elements other than `f32`, or for
    /// [`Isa::Avx512Bf16`] on a CPU without it.
    pub fn set_isa(&mut self, isa: Isa) -> anyhow::Result<()> {
        anyhow::ensure!(
            !isa.is_bf16() || E::as_f32(&[]).is_some(),
            "bf16 products take f32 layers"
        );
        anyhow::ensure!(
            isa != Isa::Avx512Bf16 || crate::bf16::has_avx512bf16(),
            "this CPU has no AVX512-BF16 instructions"
        );
        self.isa = isa;
        Ok(())
    }

    /// The operation.
    pub fn operation(&self) -> &Operation {
        &self.op
    }

    /// The fused activation.
    pub fn activation(&self) -> Activation {
        self.act
    }

    /// `weight` (PyTorch layout).
    pub fn weight(&self) -> &Param<E> {
        &self.weight
    }

    /// `bias`.
    pub fn bias(&self) -> &Param<E> {
        &self.bias
    }

    /// `weight` and `bias`, in that order.
    pub fn params(&self) -> [&Param<E>; 2] {
        [&self.weight, &self.bias]
    }

    /// Mutable `weight` and `bias`.
    pub fn params_mut(&mut self) -> [&mut Param<E>; 2] {
        [&mut self.weight, &mut self.bias]
    }

    /// Sets the layouts of the input and output images (only convolutions take channels-last).
    pub(crate) fn set_layouts(&mut self, layouts: (ImageLayout, ImageLayout)) {
        assert!(
            self.op.takes_images() || layouts == Default::default(),
            "only convolutions take channels-last images"
        );
        self.layouts = layouts;
    }

    /// The layouts of the input and output images.
    pub(crate) fn layouts(&self) -> (ImageLayout, ImageLayout) {
        self.layouts
    }

    /// Prepends `prefix.` to the parameter names.
    pub(crate) fn prefix_names(&mut self, prefix: &str) {
        self.weight.prefix_name(prefix);
        self.bias.prefix_name(prefix);
    }

    /// `act(op(x))` for `n = x.len() / in_len` samples, on plain buffers (no autograd).
    pub fn forward_buf(&self, x: &[E]) -> Vec<E> {
        let n = x.len() / self.op.in_len();
        assert_eq!(
            x.len(),
            n * self.op.in_len(),
            "input length is not a multiple of the sample size"
        );
        let mut y = vec![E::ZERO; n * self.op.out_len()];
        self.op.forward(
            self.isa,
            self.act,
            self.layouts,
            self.weight.value(),
            self.bias.value(),
            x,
            &mut y,
        );
        y
    }

    /// `act(op(x))` on a batch tensor as a dfdx op, the output shaped `out_shape`: when `x`
    /// carries a tape, the backward pass accumulates the parameter gradients and `x`'s gradient.
    pub(crate) fn forward_tensor<S: Shape, O: Shape, T: Tape<E, Cpu>>(
        &self,
        x: Tensor<S, E, Cpu, T>,
        out_shape: O,
    ) -> Tensor<O, E, Cpu, T> {
        autograd::apply(x, out_shape, |xs, taped| {
            let y = self.forward_buf(&xs);
            let backward = taped.then(|| {
                let handle = self.backward_handle();
                let y = y.clone();
                move |dy| handle.backward(&xs, &y, dy, true)
            });
            (y, backward)
        })
    }

    /// A handle for a backward pass: shares the weight and the gradient buffers.
    pub(crate) fn backward_handle(&self) -> BackwardHandle<E> {
        BackwardHandle {
            op: self.op,
            act: self.act,
            layouts: self.layouts,
            isa: self.isa,
            weight: self.weight.shared_value(),
            dw: self.weight.shared_grad(),
            db: self.bias.shared_grad(),
        }
    }
}

/// What a backward closure keeps of a layer: the weight and the gradient buffers, shared.
pub(crate) struct BackwardHandle<E> {
    op: Operation,
    act: Activation,
    layouts: (ImageLayout, ImageLayout),
    isa: Isa,
    weight: Arc<Vec<E>>,
    dw: Arc<Mutex<Vec<E>>>,
    db: Arc<Mutex<Vec<E>>>,
}

impl<E: Float> BackwardHandle<E> {
    /// Given the layer's input `x`, activated output `y` and output gradient `dy` (consumed),
    /// accumulates the parameter gradients and returns the input gradient if `input_grad`.
    pub(crate) fn backward(
        &self,
        x: &[E],
        y: &[E],
        mut dy: Vec<E>,
        input_grad: bool,
    ) -> Option<Vec<E>> {
        threads::zip_parts(&mut dy, y, |dy, y| self.act.backward(y, dy));
        let mut dx = input_grad.then(|| vec![E::ZERO; x.len()]);
        let mut dw = self.dw.lock().unwrap_or_else(|e| e.into_inner());
        let mut db = self.db.lock().unwrap_or_else(|e| e.into_inner());
        self.op.backward(
            self.isa,
            self.layouts,
            &self.weight,
            x,
            &dy,
            dx.as_deref_mut(),
            &mut dw,
            &mut db,
        );
        dx
    }
}
