//! # rlrt-carracing
//!
//! Gymnasium's CarRacing-v3 for rlrt: tracks bit-exact with Gymnasium for a given seed, the car
//! as one rigid body with Box2D's per-wheel friction model, a supersampling renderer matching
//! the pygame frames, and the LPSA paper's variants (`Paper`, `NoTermination`) and 20 actions.
//!
//! One concept per module: [`rng`] (numpy's random stream), [`track`] (track generation),
//! [`car`] (dynamics), [`contact`] (tile contacts), [`raster`] and [`render`] (drawing),
//! [`font`] (score digits), [`skid`] (skid marks), [`actions`], [`config`], [`env`](mod@env) (the environment) and [`bench`](mod@bench).

pub mod actions;
pub mod bench;
pub mod car;
pub mod config;
pub mod contact;
pub mod env;
pub mod font;
pub mod raster;
pub mod render;
pub mod rng;
pub mod skid;
pub mod track;

pub use actions::ActionSet;
pub use config::{CarRacingConfig, Variant};
pub use env::CarRacing;

/// Registers this plugin's components: the env `CarRacing` and the benchmark `env`.
pub fn register(r: &mut rlrt_core::Registrar<'_>) {
    r.env::<CarRacingConfig>(
        "CarRacing",
        "Gymnasium's CarRacing-v3 (96x96 RGB; variants Gymnasium | Paper | NoTermination; actions Continuous | Gymnasium5 | Paper20 | Custom)",
    );
    r.benchmark(
        "env",
        "CarRacing single-thread steps/s with the 96x96 state drawn every step (vs Gymnasium)",
        bench::run,
    );
}

rlrt_core::export_plugin!(register);
