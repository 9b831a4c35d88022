//! Activations fused into the layers: applied to the output in place, differentiated through it.

use crate::float::Float;

/// The element-wise function a layer applies to its output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Activation {
    /// No activation.
    #[default]
    Identity,
    /// `max(x, 0)`.
    Relu,
    /// `1 / (1 + e^-x)`.
    Sigmoid,
}

impl Activation {
    /// Applies the activation to `y` in place.
    pub fn apply<E: Float>(self, y: &mut [E]) {
        match self {
            Activation::Identity => {}
            // A select, not a conditional store, so that the loop vectorises.
            Activation::Relu => y.iter_mut().for_each(|v| {
                *v = if *v < E::ZERO { E::ZERO } else { *v };
            }),
            Activation::Sigmoid => y.iter_mut().for_each(|v| *v = v.sigmoid()),
        }
    }

    /// Turns the gradient with respect to the activation's output `y` into the gradient with
    /// respect to its input, in place (`y` is the activated output of the forward pass).
    pub fn backward<E: Float>(self, y: &[E], dy: &mut [E]) {
        assert_eq!(y.len(), dy.len());
        match self {
            Activation::Identity => {}
            Activation::Relu => dy.iter_mut().zip(y).for_each(|(d, &v)| {
                *d = if v <= E::ZERO { E::ZERO } else { *d };
            }),
            Activation::Sigmoid => dy
                .iter_mut()
                .zip(y)
                .for_each(|(d, &v)| *d *= v * (E::ONE - v)),
        }
    }
}
