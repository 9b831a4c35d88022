//! # rlrt-gymnasium
//!
//! Any Gymnasium environment as an rlrt env: `Gymnasium(id: "CarRacing-v3", kwargs:
//! {"continuous": false})` in a scenario makes `gymnasium.make(id, **kwargs)` in a Python
//! interpreter embedded in this plugin (PyO3) and steps it from Rust.
//!
//! - Python: `RLRT_PYTHON`, else the active virtual environment, else the Python the plugin was
//!   built with; its packages are the ones the env sees. It must be the Python version the plugin
//!   was built for (libpython is linked in).
//! - Spaces: see [`spaces`]; uint8 images stay byte images (`Grayscale`, `Resize`, `FrameStack`
//!   and the VAE take them), `Box` bounds are kept per element.
//! - Seeds: `reset(seed)` is Gymnasium's `reset(seed=seed)`; the first unseeded reset uses the
//!   build seed. `terminated` and `truncated` are Gymnasium's.
//! - `render()`: the env's `rgb_array` frame (for `rlrt render`), when the env has that mode.
//! - Errors (no Python, a missing package, an unknown id, bad kwargs, an unsupported space) are
//!   found when the scenario is checked (`rlrt check`), with what to install or change.
//! - `rlrt bench gymnasium`: the bridge's overhead per step against Gymnasium called from Python.

mod bench;
mod env;
mod python;
pub mod spaces;

pub use env::{GymnasiumConfig, GymnasiumEnv};

use rlrt_core::Registrar;

/// Registers this plugin's components.
pub fn register(r: &mut Registrar<'_>) {
    r.env::<GymnasiumConfig>(
        "Gymnasium",
        "any Gymnasium env, made in an embedded Python: Gymnasium(id: \"CartPole-v1\", kwargs: {...})",
    );
    r.benchmark(
        "gymnasium",
        "steps/s of CartPole-v1 and CarRacing-v3 through the bridge against a Python loop, and the overhead per step",
        bench::run,
    );
}

rlrt_core::export_plugin!(register);
