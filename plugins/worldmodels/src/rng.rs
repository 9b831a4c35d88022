//! Seeded random streams whose position can be saved and restored exactly.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The saved position of a ChaCha8 stream.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RngState {
    seed: [u8; 32],
    stream: u64,
    word_pos: u128,
}

/// Saves a ChaCha8 stream's position.
pub fn save_rng(rng: &ChaCha8Rng) -> RngState {
    RngState {
        seed: rng.get_seed(),
        stream: rng.get_stream(),
        word_pos: rng.get_word_pos(),
    }
}

/// Restores a ChaCha8 stream saved by [`save_rng`].
pub fn load_rng(s: &RngState) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::from_seed(s.seed);
    rng.set_stream(s.stream);
    rng.set_word_pos(s.word_pos);
    rng
}

/// Standard normal samples (Box–Muller, one sample per pair of uniforms, so the stream position
/// alone is the state).
#[derive(Debug, Clone)]
pub struct Normal {
    rng: ChaCha8Rng,
}

impl Normal {
    /// A stream seeded with `seed`.
    pub fn new(seed: u64) -> Normal {
        Normal {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// One sample of `N(0, 1)`.
    pub fn sample(&mut self) -> f64 {
        let u1: f64 = 1.0 - self.rng.gen::<f64>(); // (0, 1]
        let u2: f64 = self.rng.gen::<f64>();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// The stream's position.
    pub fn state(&self) -> RngState {
        save_rng(&self.rng)
    }

    /// A stream at a saved position.
    pub fn from_state(s: &RngState) -> Normal {
        Normal { rng: load_rng(s) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_has_unit_moments_and_resumes() {
        let mut n = Normal::new(1);
        let xs: Vec<f64> = (0..100_000).map(|_| n.sample()).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(
            mean.abs() < 0.02 && (var - 1.0).abs() < 0.02,
            "mean {mean}, var {var}"
        );
        let mut m = Normal::from_state(&n.state());
        assert_eq!(n.sample(), m.sample());
    }
}
