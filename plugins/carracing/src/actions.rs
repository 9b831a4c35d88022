//! Action sets: Gymnasium's continuous `[steer, gas, brake]`, its five discrete actions, and the
//! LPSA paper's twenty discrete actions.

use serde::{Deserialize, Serialize};

/// A control triple in Gymnasium's continuous convention: `steer` in `[-1, 1]` (positive turns
/// right: Gymnasium calls `car.steer(-steer)`), `gas` in `[0, 1]`, `brake` in `[0, 1]`.
pub type Controls = [f64; 3];

/// Gymnasium's `Discrete(5)`: noop, right, left, gas, brake.
pub const GYMNASIUM5: [Controls; 5] = [
    [0.0, 0.0, 0.0],
    [0.6, 0.0, 0.0],
    [-0.6, 0.0, 0.0],
    [0.0, 0.2, 0.0],
    [0.0, 0.0, 0.8],
];

/// Steering levels of [`PAPER20`] (continuous steer values, negative = left).
pub const PAPER20_STEER: [f64; 5] = [-1.0, -0.5, 0.0, 0.5, 1.0];
/// Pedal settings of [`PAPER20`] as `(gas, brake)`: coast, half gas, full gas, brake 0.8.
pub const PAPER20_PEDALS: [(f64, f64); 4] = [(0.0, 0.0), (0.5, 0.0), (1.0, 0.0), (0.0, 0.8)];

/// The paper's 20 actions: index `4·s + p` is steering level `PAPER20_STEER[s]` with pedal
/// setting `PAPER20_PEDALS[p]`.
pub const PAPER20: [Controls; 20] = {
    let mut t = [[0.0; 3]; 20];
    let mut s = 0;
    while s < 5 {
        let mut p = 0;
        while p < 4 {
            t[4 * s + p] = [PAPER20_STEER[s], PAPER20_PEDALS[p].0, PAPER20_PEDALS[p].1];
            p += 1;
        }
        s += 1;
    }
    t
};

/// Which actions the environment accepts (`actions:` in a scenario).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub enum ActionSet {
    /// `Box([-1, 0, 0], [1, 1, 1])`: `[steer, gas, brake]`, as Gymnasium's `continuous=True`.
    #[default]
    Continuous,
    /// Gymnasium's `continuous=False`: noop, right (0.6), left (0.6), gas 0.2, brake 0.8.
    Gymnasium5,
    /// The paper's 20 discrete actions: 5 steering levels × {coast, gas 0.5, gas 1, brake 0.8}.
    Paper20,
    /// Any discrete table of `[steer, gas, brake]` triples (Gymnasium's continuous convention).
    Custom(Vec<Controls>),
}

impl ActionSet {
    /// The discrete table, or `None` for [`ActionSet::Continuous`].
    pub fn table(&self) -> Option<&[Controls]> {
        match self {
            ActionSet::Continuous => None,
            ActionSet::Gymnasium5 => Some(&GYMNASIUM5),
            ActionSet::Paper20 => Some(&PAPER20),
            ActionSet::Custom(t) => Some(t),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper20_is_the_documented_grid() {
        assert_eq!(PAPER20[0], [-1.0, 0.0, 0.0]);
        assert_eq!(PAPER20[10], [0.0, 1.0, 0.0]);
        assert_eq!(PAPER20[19], [1.0, 0.0, 0.8]);
        let mut all: Vec<String> = PAPER20.iter().map(|a| format!("{a:?}")).collect();
        all.sort();
        all.dedup();
        assert_eq!(all.len(), 20);
    }
}
