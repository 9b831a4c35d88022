//! `Conv2d`: 2-D convolution with stride and zero padding, PyTorch layout, as a dfdx op.

use dfdx::prelude::*;
use rand::Rng;

use super::layer::{Layer, Operation};
use crate::float::Float;
use crate::kernels::activation::Activation;
use crate::kernels::geometry::ConvGeometry;

/// Like `torch.nn.Conv2d(in_channels, out_channels, kernel, stride, padding)` on a fixed input
/// size, with an optional fused activation. Weight `out × in × k × k`, bias `out`.
#[derive(Debug, Clone)]
pub struct Conv2d<E> {
    layer: Layer<E>,
}

impl<E: Float> Conv2d<E> {
    /// A convolution of `in_channels × height × width` images, PyTorch-initialised from `rng`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        name: &str,
        in_channels: usize,
        out_channels: usize,
        input_hw: (usize, usize),
        kernel: usize,
        stride: usize,
        padding: usize,
        act: Activation,
        rng: &mut impl Rng,
    ) -> anyhow::Result<Conv2d<E>> {
        let geometry = ConvGeometry::new(in_channels, input_hw, kernel, stride, padding)?;
        Ok(Conv2d {
            layer: Layer::new(
                name,
                Operation::Conv2d {
                    geometry,
                    out_channels,
                },
                act,
                rng,
            ),
        })
    }

    /// The geometry (input size, kernel, stride, padding, output size).
    pub fn geometry(&self) -> ConvGeometry {
        match self.layer.operation() {
            Operation::Conv2d { geometry, .. } => *geometry,
            _ => unreachable!("a Conv2d holds a convolution"),
        }
    }

    /// Output channels.
    pub fn out_channels(&self) -> usize {
        self.layer.bias().len()
    }

    /// The layer core (parameters, activation).
    pub fn layer(&self) -> &Layer<E> {
        &self.layer
    }

    /// Mutable layer core.
    pub fn layer_mut(&mut self) -> &mut Layer<E> {
        &mut self.layer
    }

    /// `act(conv2d(x))` on a batch `N × C × H × W`; records the backward pass on `x`'s tape.
    /// Parameter gradients accumulate in the layer's [`crate::Param`]s.
    pub fn forward<T: Tape<E, Cpu>>(
        &self,
        x: Tensor<(usize, usize, usize, usize), E, Cpu, T>,
    ) -> Tensor<(usize, usize, usize, usize), E, Cpu, T> {
        let g = self.geometry();
        let (n, c, h, w) = *x.shape();
        assert_eq!(
            (c, h, w),
            (g.channels, g.height, g.width),
            "Conv2d: input shape does not match the layer"
        );
        let out_shape = (n, self.out_channels(), g.out_h, g.out_w);
        self.layer.forward_tensor(x, out_shape)
    }
}

impl<E> From<Conv2d<E>> for Layer<E> {
    fn from(c: Conv2d<E>) -> Layer<E> {
        c.layer
    }
}
