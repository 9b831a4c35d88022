//! Observation and action spaces, as in Gymnasium: `Discrete(n)` and `Box` of u8 or f32.

use serde::{Deserialize, Serialize};

/// Element type of a [`Space::Box`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum DType {
    /// Bytes, e.g. pixels in `0..=255`.
    U8,
    /// 32-bit floats.
    F32,
}

/// The set of valid observations or actions of an environment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Space {
    /// Integers `0..n`.
    Discrete(usize),
    /// A dense array of `shape` (row-major) whose elements lie in `[low, high]`.
    Box {
        /// Element type.
        dtype: DType,
        /// Shape, outermost first (images are `[H, W, C]`, stacks `[k, ...]`).
        shape: Vec<usize>,
        /// Lower bound of every element.
        low: f32,
        /// Upper bound of every element.
        high: f32,
    },
}

impl Space {
    /// A `Box` of bytes in `0..=255` (images).
    pub fn pixels(shape: &[usize]) -> Space {
        Space::Box {
            dtype: DType::U8,
            shape: shape.to_vec(),
            low: 0.0,
            high: 255.0,
        }
    }

    /// A `Box` of unbounded f32 values.
    pub fn vector(shape: &[usize]) -> Space {
        Space::Box {
            dtype: DType::F32,
            shape: shape.to_vec(),
            low: f32::NEG_INFINITY,
            high: f32::INFINITY,
        }
    }

    /// The shape of a `Box` (empty for `Discrete`).
    pub fn shape(&self) -> &[usize] {
        match self {
            Space::Discrete(_) => &[],
            Space::Box { shape, .. } => shape,
        }
    }

    /// Number of elements of a `Box` observation (1 for `Discrete`).
    pub fn numel(&self) -> usize {
        self.shape().iter().product::<usize>().max(1)
    }

    /// Number of actions of a `Discrete` space.
    pub fn discrete_n(&self) -> Option<usize> {
        match self {
            Space::Discrete(n) => Some(*n),
            Space::Box { .. } => None,
        }
    }
}
