//! # rlrt-python
//!
//! The extension module `rlrt._rlrt` behind the Python package `rlrt`: every env an rlrt plugin
//! registers, built from the same RON component strings as `rlrt play`, stepped from Python.
//! The Gymnasium classes (`rlrt.make`, `rlrt.vector`) are thin Python wrappers in
//! `python/rlrt/` around the two classes defined here:
//!
//! - [`env::PyEnv`] (`_rlrt.Env`): one env; observations come back as NumPy arrays that own the
//!   env's buffer (no copy), and the GIL is released while Rust steps;
//! - [`vector::PyVecEnv`] (`_rlrt.VecEnv`): n envs stepped on a pool of Rust threads, each
//!   writing its observation straight into one batch buffer that becomes one NumPy array, with
//!   Gymnasium 1.x's next-step or same-step autoreset.
//!
//! Errors (a bad component string, a bad action, an env's own error) are raised as
//! `rlrt.RlrtError`, a `ValueError`, carrying rlrt's message.

use pyo3::prelude::*;

pub mod convert;
pub mod env;
pub mod plugins;
pub mod vector;

pyo3::create_exception!(
    _rlrt,
    RlrtError,
    pyo3::exceptions::PyValueError,
    "An error from rlrt: a bad component string, a bad action, or an env's own error."
);

/// An rlrt error as a Python exception, with the whole cause chain in the message.
pub fn py_err(e: anyhow::Error) -> PyErr {
    RlrtError::new_err(format!("{e:#}"))
}

/// Sends rlrt's and its plugins' log events to stderr, filtered by `RUST_LOG` (default `warn`).
fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    // Another extension module may have installed a subscriber already: keep that one.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

/// The module `rlrt._rlrt`.
#[pymodule]
fn _rlrt(m: &Bound<'_, PyModule>) -> PyResult<()> {
    init_logging();
    m.add("RlrtError", m.py().get_type::<RlrtError>())?;
    m.add_class::<env::PyEnv>()?;
    m.add_class::<vector::PyVecEnv>()?;
    m.add_function(wrap_pyfunction!(plugins::py_plugins, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
