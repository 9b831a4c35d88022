//! `_rlrt.Env`: one rlrt env, stepped with the GIL released.

use crate::{convert, plugins, py_err};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rlrt_core::context::{NoArtifacts, NoProgress};
use rlrt_core::{BuildContext, Env, Space};
use std::path::PathBuf;
use std::sync::Mutex;

/// Builds the env `spec` (a component string or a scenario file) with build seed `seed`, wrapped
/// in `wrappers` (a RON list) when given; returns it with the resolved component string.
pub fn build(
    spec: &str,
    seed: u64,
    wrappers: Option<&str>,
    package_dirs: &[PathBuf],
) -> anyhow::Result<(Box<dyn Env>, String)> {
    let (config, resolved) = plugins::env_config(spec, package_dirs)?;
    let tmp = std::env::temp_dir();
    let ctx = BuildContext {
        seed,
        stage_dir: &tmp,
        artifacts: &NoArtifacts,
        progress: &NoProgress,
    };
    let mut env = config.build(&ctx)?;
    if let Some(w) = wrappers {
        env = plugins::wrap(env, w, &ctx, package_dirs)?;
    }
    Ok((env, resolved))
}

/// One env. Python sees `reset(seed) -> (obs, info)`, `step(action) -> (obs, reward,
/// terminated, truncated, info)` and `render() -> frame | None`; `rlrt.RlrtEnv` makes it a
/// `gymnasium.Env`.
#[pyclass(name = "Env", module = "rlrt._rlrt")]
pub struct PyEnv {
    env: Mutex<Box<dyn Env>>,
    observation_space: Space,
    action_space: Space,
    resolved: String,
}

impl PyEnv {
    fn env(&self) -> std::sync::MutexGuard<'_, Box<dyn Env>> {
        // A panic inside a step is caught at the plugin boundary, so the lock is never poisoned
        // by env code; take it back either way.
        self.env.lock().unwrap_or_else(|e| e.into_inner())
    }
}

#[pymethods]
impl PyEnv {
    /// `Env(spec, seed=0, wrappers=None, package_dirs=[])`: builds the env from a component
    /// string or scenario file.
    #[new]
    #[pyo3(signature = (spec, seed = 0, wrappers = None, package_dirs = Vec::new()))]
    fn new(
        py: Python<'_>,
        spec: &str,
        seed: u64,
        wrappers: Option<&str>,
        package_dirs: Vec<PathBuf>,
    ) -> PyResult<Self> {
        let (env, resolved) = py
            .detach(|| build(spec, seed, wrappers, &package_dirs))
            .map_err(py_err)?;
        Ok(PyEnv {
            observation_space: env.observation_space(),
            action_space: env.action_space(),
            env: Mutex::new(env),
            resolved,
        })
    }

    /// The env's component string with every default filled in.
    #[getter]
    fn resolved(&self) -> &str {
        &self.resolved
    }

    /// The observation space as a dict (see `convert::space`).
    fn observation_space<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        convert::space(py, &self.observation_space)
    }

    /// The action space as a dict.
    fn action_space<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        convert::space(py, &self.action_space)
    }

    /// Starts an episode; `seed` makes it a pure function of the seed.
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyDict>)> {
        let mut guard = self.env();
        let env: &mut Box<dyn Env> = &mut guard;
        let (obs, info) = py.detach(move || env.reset(seed)).map_err(py_err)?;
        Ok((convert::obs(py, obs)?, convert::info(py, &info)?))
    }

    /// Applies one action.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, f64, bool, bool, Bound<'py, PyDict>)> {
        let action = convert::action(action, &self.action_space)?;
        let mut guard = self.env();
        let env: &mut Box<dyn Env> = &mut guard;
        let step = py.detach(move || env.step(&action)).map_err(py_err)?;
        Ok((
            convert::obs(py, step.obs)?,
            step.reward,
            step.terminated,
            step.truncated,
            convert::info(py, &step.info)?,
        ))
    }

    /// An RGB frame `[H, W, 3]` of the current state, or `None` when the env draws none.
    fn render<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let mut guard = self.env();
        let env: &mut Box<dyn Env> = &mut guard;
        match py.detach(move || env.render()).map_err(py_err)? {
            Some(frame) => Ok(Some(convert::obs(py, frame)?)),
            None => Ok(None),
        }
    }
}
