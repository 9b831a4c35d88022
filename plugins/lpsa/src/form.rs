//! The two ways of turning the abstract agent's values into a shaping reward.

use serde::{Deserialize, Serialize};

/// How `F` is formed from the potential `Φ(s) = ω·V(Z(s))` of a transition `s → s'`
/// (`Φ(terminal) = 0` in both).
///
/// The two differ by `Potential − Paper = −(1 − γ)·Φ(s) = −ω(1 − γ)·V(Z(s))` on every step:
/// `Paper` pays the agent `(1 − γ)·Φ(s)` more, which makes a state of high value rewarding to
/// stay in, and so is not potential-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ShapingForm {
    /// `F = γ·Φ(s') − Φ(s)`: potential-based shaping (Ng et al. 1999), which leaves the optimal
    /// policy unchanged. The default.
    #[default]
    Potential,
    /// `F = ω·γ·(V(Z(s')) − V(Z(s))) = γ·(Φ(s') − Φ(s))`: the form the paper writes in §5.3.
    Paper,
}

impl ShapingForm {
    /// `F` of one transition with potentials `phi = Φ(s)` and `phi_next = Φ(s')`; `Φ(s')` counts
    /// as 0 when `s'` is terminal. A truncated transition (time limit) is not terminal: its `s'`
    /// keeps its potential.
    pub fn reward(self, gamma: f64, phi: f64, phi_next: f64, terminated: bool) -> f64 {
        let next = if terminated { 0.0 } else { phi_next };
        match self {
            ShapingForm::Potential => gamma * next - phi,
            ShapingForm::Paper => gamma * (next - phi),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::ShapingForm::*;

    #[test]
    fn both_forms_by_hand() {
        // Φ(s) = 2, Φ(s') = 3, γ = 0.5.
        assert_eq!(Potential.reward(0.5, 2.0, 3.0, false), 0.5 * 3.0 - 2.0);
        assert_eq!(Paper.reward(0.5, 2.0, 3.0, false), 0.5 * (3.0 - 2.0));
        // A terminal s' has potential 0 whatever the abstract agent says.
        assert_eq!(Potential.reward(0.5, 2.0, 3.0, true), -2.0);
        assert_eq!(Paper.reward(0.5, 2.0, 3.0, true), -1.0);
    }

    #[test]
    fn the_forms_differ_by_one_minus_gamma_times_phi() {
        for (g, phi, next) in [(0.95, 7.0, -3.0), (0.99, -1.5, 0.25), (0.0, 4.0, 9.0)] {
            for term in [false, true] {
                let d = Potential.reward(g, phi, next, term) - Paper.reward(g, phi, next, term);
                assert!(
                    (d + (1.0 - g) * phi).abs() < 1e-12,
                    "{g} {phi} {next} {term}: {d}"
                );
            }
        }
    }
}
