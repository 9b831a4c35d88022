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
        /// Each element's own bounds, where they differ between elements (as Gymnasium's
        /// CarRacing steer in `[-1, 1]`, gas and brake in `[0, 1]`); they lie within
        /// `[low, high]`. `None`: every element's bounds are `[low, high]`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        elementwise: Option<ElementBounds>,
    },
}

/// Per-element bounds of a [`Space::Box`], row-major, one per element.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ElementBounds {
    /// Lower bound of each element.
    pub low: Vec<f32>,
    /// Upper bound of each element.
    pub high: Vec<f32>,
}

impl Space {
    /// A `Box` of bytes in `0..=255` (images).
    pub fn pixels(shape: &[usize]) -> Space {
        Space::Box {
            dtype: DType::U8,
            shape: shape.to_vec(),
            low: 0.0,
            high: 255.0,
            elementwise: None,
        }
    }

    /// A `Box` of unbounded f32 values.
    pub fn vector(shape: &[usize]) -> Space {
        Space::Box {
            dtype: DType::F32,
            shape: shape.to_vec(),
            low: f32::NEG_INFINITY,
            high: f32::INFINITY,
            elementwise: None,
        }
    }

    /// The bounds of every element of a `Box`, row-major (`None` for `Discrete`).
    pub fn element_bounds(&self) -> Option<ElementBounds> {
        match self {
            Space::Discrete(_) => None,
            Space::Box {
                elementwise: Some(b),
                ..
            } => Some(b.clone()),
            Space::Box { low, high, .. } => Some(ElementBounds {
                low: vec![*low; self.numel()],
                high: vec![*high; self.numel()],
            }),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wrappers::{FrameStack, ObservationTransform};

    #[test]
    fn element_bounds_are_each_elements_own_or_the_common_ones() {
        let common = Space::vector(&[2, 2]);
        let b = common.element_bounds().unwrap();
        assert_eq!(b.low, vec![f32::NEG_INFINITY; 4]);
        assert_eq!(b.high, vec![f32::INFINITY; 4]);
        let own = Space::Box {
            dtype: DType::F32,
            shape: vec![3],
            low: -1.0,
            high: 1.0,
            elementwise: Some(ElementBounds {
                low: vec![-1.0, 0.0, 0.0],
                high: vec![1.0, 1.0, 1.0],
            }),
        };
        assert_eq!(own.element_bounds().unwrap().low, vec![-1.0, 0.0, 0.0]);
        assert_eq!(Space::Discrete(3).element_bounds(), None);
        // A stack of two repeats each frame's bounds.
        let stacked = FrameStack::new(2).unwrap().output_space(&own).unwrap();
        let b = stacked.element_bounds().unwrap();
        assert_eq!(b.low, vec![-1.0, 0.0, 0.0, -1.0, 0.0, 0.0]);
        assert_eq!(stacked.shape(), &[2, 3]);
    }
}
