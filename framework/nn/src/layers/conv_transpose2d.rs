//! `ConvTranspose2d`: 2-D transposed convolution with stride and padding, PyTorch layout, as a
//! dfdx op.

use dfdx::prelude::*;
use rand::Rng;

use super::layer::{Layer, Operation};
use crate::float::Float;
use crate::kernels::activation::Activation;
use crate::kernels::geometry::ConvGeometry;

/// Like `torch.nn.ConvTranspose2d(in_channels, out_channels, kernel, stride, padding)` on a
/// fixed input size (no output padding, no dilation): output size `(H − 1)·stride − 2·padding +
/// kernel`. Weight `in × out × k × k`, bias `out`.
#[derive(Debug, Clone)]
pub struct ConvTranspose2d<E> {
    layer: Layer<E>,
}

impl<E: Float> ConvTranspose2d<E> {
    /// A transposed convolution of `in_channels × height × width` inputs, PyTorch-initialised.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        name: &str,
        in_channels: usize,
        out_channels: usize,
        (height, width): (usize, usize),
        kernel: usize,
        stride: usize,
        padding: usize,
        act: Activation,
        rng: &mut impl Rng,
    ) -> anyhow::Result<ConvTranspose2d<E>> {
        anyhow::ensure!(
            height > 0 && width > 0 && stride > 0,
            "empty input or zero stride"
        );
        let out_h = ((height - 1) * stride + kernel).checked_sub(2 * padding);
        let out_w = ((width - 1) * stride + kernel).checked_sub(2 * padding);
        let (Some(out_h), Some(out_w)) = (out_h, out_w) else {
            anyhow::bail!("padding {padding} too large for kernel {kernel}");
        };
        let geometry = ConvGeometry::new(out_channels, (out_h, out_w), kernel, stride, padding)?;
        anyhow::ensure!(
            (geometry.out_h, geometry.out_w) == (height, width),
            "inconsistent transposed geometry"
        );
        Ok(ConvTranspose2d {
            layer: Layer::new(
                name,
                Operation::ConvTranspose2d {
                    geometry,
                    in_channels,
                },
                act,
                rng,
            ),
        })
    }

    /// The geometry of the adjoint convolution: `channels × height × width` is this layer's output.
    pub fn geometry(&self) -> ConvGeometry {
        match self.layer.operation() {
            Operation::ConvTranspose2d { geometry, .. } => *geometry,
            _ => unreachable!("a ConvTranspose2d holds a transposed convolution"),
        }
    }

    /// Input channels.
    pub fn in_channels(&self) -> usize {
        self.layer.weight().shape()[0]
    }

    /// The layer core (parameters, activation).
    pub fn layer(&self) -> &Layer<E> {
        &self.layer
    }

    /// Mutable layer core.
    pub fn layer_mut(&mut self) -> &mut Layer<E> {
        &mut self.layer
    }

    /// `act(conv_transpose2d(x))` on a batch `N × I × H × W`; records the backward pass on `x`'s
    /// tape. Parameter gradients accumulate in the layer's [`crate::Param`]s.
    pub fn forward<T: Tape<E, Cpu>>(
        &self,
        x: Tensor<(usize, usize, usize, usize), E, Cpu, T>,
    ) -> Tensor<(usize, usize, usize, usize), E, Cpu, T> {
        let g = self.geometry();
        let (n, c, h, w) = *x.shape();
        assert_eq!(
            (c, h, w),
            (self.in_channels(), g.out_h, g.out_w),
            "ConvTranspose2d: input shape does not match the layer"
        );
        let out_shape = (n, g.channels, g.height, g.width);
        self.layer.forward_tensor(x, out_shape)
    }
}

impl<E> From<ConvTranspose2d<E>> for Layer<E> {
    fn from(c: ConvTranspose2d<E>) -> Layer<E> {
        c.layer
    }
}
