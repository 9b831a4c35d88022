//! `Linear`: the fully-connected layer on a fast gemm, PyTorch layout, as a dfdx op.

use dfdx::prelude::*;
use rand::Rng;

use super::layer::{Layer, Operation};
use crate::float::Float;
use crate::kernels::activation::Activation;

/// Like `torch.nn.Linear(in_features, out_features)`, with an optional fused activation.
/// Weight `out × in`, bias `out`.
#[derive(Debug, Clone)]
pub struct Linear<E> {
    layer: Layer<E>,
}

impl<E: Float> Linear<E> {
    /// A PyTorch-initialised linear layer.
    pub fn new(
        name: &str,
        in_features: usize,
        out_features: usize,
        act: Activation,
        rng: &mut impl Rng,
    ) -> Linear<E> {
        Linear {
            layer: Layer::new(
                name,
                Operation::Linear {
                    in_features,
                    out_features,
                },
                act,
                rng,
            ),
        }
    }

    /// The layer core (parameters, activation).
    pub fn layer(&self) -> &Layer<E> {
        &self.layer
    }

    /// Mutable layer core.
    pub fn layer_mut(&mut self) -> &mut Layer<E> {
        &mut self.layer
    }

    /// `act(x · wᵀ + b)` on a batch `N × in`; records the backward pass on `x`'s tape.
    /// Parameter gradients accumulate in the layer's [`crate::Param`]s.
    pub fn forward<T: Tape<E, Cpu>>(
        &self,
        x: Tensor<(usize, usize), E, Cpu, T>,
    ) -> Tensor<(usize, usize), E, Cpu, T> {
        let (n, f) = *x.shape();
        let op = self.layer.operation();
        assert_eq!(
            f,
            op.in_len(),
            "Linear: input features do not match the layer"
        );
        self.layer.forward_tensor(x, (n, op.out_len()))
    }
}

impl<E> From<Linear<E>> for Layer<E> {
    fn from(l: Linear<E>) -> Layer<E> {
        l.layer
    }
}
