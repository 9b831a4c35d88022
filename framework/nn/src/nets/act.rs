//! `ActSnapshot`: a frozen copy of a Q-network's weights for choosing actions, refreshed
//! explicitly, so acting never copies weights per call and never races the learner.

use super::qnet::QNetwork;
use crate::layers::Sequential;

/// A frozen Q-network for batch-1 acting. Taking or refreshing a snapshot shares the weight
/// buffers (no copy); the learner's next optimiser step then writes into fresh buffers (one copy
/// per refresh), leaving the snapshot unchanged until the next [`ActSnapshot::refresh`].
#[derive(Debug, Clone)]
pub struct ActSnapshot {
    net: Sequential<f32>,
}

impl ActSnapshot {
    /// A snapshot of `q`'s current weights.
    pub fn new(q: &QNetwork) -> ActSnapshot {
        ActSnapshot {
            net: q.net().frozen_copy(),
        }
    }

    /// Takes `q`'s current weights.
    pub fn refresh(&mut self, q: &QNetwork) {
        self.net = q.net().frozen_copy();
    }

    /// Elements of one observation.
    pub fn obs_len(&self) -> usize {
        self.net.in_len()
    }

    /// Number of actions.
    pub fn n_actions(&self) -> usize {
        self.net.out_len()
    }

    /// Action values for one observation (or a batch).
    pub fn q_values(&self, obs: &[f32]) -> Vec<f32> {
        self.net.predict(obs)
    }

    /// The greedy action for one observation (lowest index among ties; NaN never wins).
    pub fn greedy(&self, obs: &[f32]) -> usize {
        assert_eq!(
            obs.len(),
            self.obs_len(),
            "greedy takes exactly one observation"
        );
        argmax(&self.q_values(obs))
    }
}

/// Index of the largest value (first among ties, NaN ignored; 0 for an all-NaN row).
pub(crate) fn argmax(values: &[f32]) -> usize {
    let mut best = 0;
    for (i, v) in values.iter().enumerate() {
        if *v > values[best] || values[best].is_nan() && !v.is_nan() {
            best = i;
        }
    }
    best
}
