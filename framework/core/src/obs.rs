//! Observations and actions: the values that flow between environments, wrappers and agents.

use crate::space::DType;
use serde::{Deserialize, Serialize};

/// The elements of an [`Obs`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ObsData {
    /// Bytes (pixels).
    U8(Vec<u8>),
    /// Floats (state vectors, latent vectors).
    F32(Vec<f32>),
}

/// A dense row-major array: one observation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Obs {
    /// Shape, outermost first (`[H, W, C]` for images, `[k, ...]` for stacks).
    pub shape: Vec<usize>,
    /// The elements, `shape.iter().product()` of them.
    pub data: ObsData,
}

impl Obs {
    /// An f32 observation. Panics if `data.len()` does not match `shape`.
    pub fn f32(shape: &[usize], data: Vec<f32>) -> Obs {
        assert_eq!(
            shape.iter().product::<usize>(),
            data.len(),
            "Obs::f32: shape/data mismatch"
        );
        Obs {
            shape: shape.to_vec(),
            data: ObsData::F32(data),
        }
    }

    /// A u8 observation. Panics if `data.len()` does not match `shape`.
    pub fn u8(shape: &[usize], data: Vec<u8>) -> Obs {
        assert_eq!(
            shape.iter().product::<usize>(),
            data.len(),
            "Obs::u8: shape/data mismatch"
        );
        Obs {
            shape: shape.to_vec(),
            data: ObsData::U8(data),
        }
    }

    /// Element type.
    pub fn dtype(&self) -> DType {
        match self.data {
            ObsData::U8(_) => DType::U8,
            ObsData::F32(_) => DType::F32,
        }
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        match &self.data {
            ObsData::U8(v) => v.len(),
            ObsData::F32(v) => v.len(),
        }
    }

    /// True when the observation has no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The bytes of a u8 observation.
    pub fn as_u8(&self) -> Option<&[u8]> {
        match &self.data {
            ObsData::U8(v) => Some(v),
            ObsData::F32(_) => None,
        }
    }

    /// The floats of an f32 observation.
    pub fn as_f32(&self) -> Option<&[f32]> {
        match &self.data {
            ObsData::F32(v) => Some(v),
            ObsData::U8(_) => None,
        }
    }

    /// The elements as f32, bytes scaled by `u8_scale` (e.g. `1/255`).
    pub fn to_f32_vec(&self, u8_scale: f32) -> Vec<f32> {
        match &self.data {
            ObsData::F32(v) => v.clone(),
            ObsData::U8(v) => v.iter().map(|&b| b as f32 * u8_scale).collect(),
        }
    }
}

/// An action: an index into a `Discrete` space or a vector in a `Box` space.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Action {
    /// Index of a discrete action.
    Discrete(usize),
    /// A continuous action vector.
    Continuous(Vec<f32>),
}

impl Action {
    /// The index of a discrete action.
    pub fn index(&self) -> Option<usize> {
        match self {
            Action::Discrete(i) => Some(*i),
            Action::Continuous(_) => None,
        }
    }
}
