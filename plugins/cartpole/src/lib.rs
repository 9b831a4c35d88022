//! # rlrt-cartpole
//!
//! Gymnasium's `CartPole-v1`: the classic pole-balancing task, with the same dynamics (Euler
//! integration, τ = 0.02 s), thresholds, rewards and 500-step time limit. Registered as the env
//! `CartPole`; a test checks it against transitions recorded from Gymnasium 1.4.0.

mod cartpole;

pub use cartpole::{CartPole, CartPoleConfig};

use rlrt_core::Registrar;

/// Registers this plugin's components.
pub fn register(r: &mut Registrar<'_>) {
    r.env::<CartPoleConfig>(
        "CartPole",
        "Gymnasium's CartPole-v1 (2 actions, 4-dim state, 500-step limit)",
    );
}

rlrt_core::export_plugin!(register);
