//! Finding plugins and turning an env string into a config, as `rlrt play` does.
//!
//! The search path is rlrt's own (`rlrt_host::loader::search_path`) with the package's plugin
//! directories added after `RLRT_PLUGIN_PATH`: a plugin on `RLRT_PLUGIN_PATH` wins over the
//! wheel's copy of the same plugin, and a copy that fails the host's checks (another build, another
//! compiler) is skipped for the next one.

use anyhow::Context;
use pyo3::prelude::*;
use rlrt_core::component::with_registry;
use rlrt_core::{BuildContext, Component, Env, EnvConfig, Kind, Registry, WrapperConfig};
use rlrt_host::error::ScenarioError;
use rlrt_host::{loader, scenario, session};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

/// The directories searched: `RLRT_PLUGIN_PATH`, then `package_dirs` (the wheel's plugins), then
/// the rest of rlrt's search path.
pub fn search_dirs(package_dirs: &[PathBuf]) -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = std::env::var_os("RLRT_PLUGIN_PATH")
        .map(|v| {
            std::env::split_paths(&v)
                .filter(|p| !p.as_os_str().is_empty())
                .collect()
        })
        .unwrap_or_default();
    dirs.extend(package_dirs.iter().cloned());
    dirs
}

/// The registry with every plugin on the search path loaded, one per search path for the life of
/// the process (plugins are never unloaded, so neither is the registry).
pub fn registry(package_dirs: &[PathBuf]) -> &'static Registry {
    static CACHE: OnceLock<Mutex<HashMap<Vec<PathBuf>, &'static Registry>>> = OnceLock::new();
    let extra = search_dirs(package_dirs);
    let mut cache = CACHE
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    cache.entry(extra.clone()).or_insert_with(|| {
        let mut registry = session::builtin_registry();
        for (name, _) in loader::discover(&loader::search_path(&extra)) {
            if let Err(e) =
                session::load_plugins(std::slice::from_ref(&name), &extra, &mut registry)
            {
                tracing::warn!("skipping plugin {name}: {e:#}");
            }
        }
        Box::leak(Box::new(registry))
    })
}

/// An env config parsed from `spec`: a component string (`CarRacing(actions: Paper20)`) or the
/// path of a scenario file (its `env` is used), with the resolved one-line form of the component.
pub fn env_config(
    spec: &str,
    package_dirs: &[PathBuf],
) -> anyhow::Result<(Box<dyn EnvConfig>, String)> {
    let as_file = Path::new(spec);
    let component = if spec.ends_with(".ron") || as_file.is_file() {
        let len = std::fs::metadata(as_file)
            .with_context(|| format!("reading the scenario {spec}"))?
            .len();
        anyhow::ensure!(
            len <= session::MAX_SCENARIO_BYTES,
            "{spec} is {len} bytes; a scenario is at most {} (is it the right file?)",
            session::MAX_SCENARIO_BYTES
        );
        let text = std::fs::read_to_string(as_file)
            .with_context(|| format!("reading the scenario {spec}"))?;
        let header = scenario::read_header(as_file, &text)?;
        let mut registry = session::builtin_registry();
        let mut dirs = scenario::plugin_dirs(as_file, &header);
        dirs.extend(search_dirs(package_dirs));
        session::load_plugins(&header.plugins, &dirs, &mut registry)?;
        // Plugins stay loaded for the life of the process, and so does the registry they filled.
        let registry: &'static Registry = Box::leak(Box::new(registry));
        scenario::parse(as_file, &text, registry)?.env
    } else {
        let registry = registry(package_dirs);
        let c: Component<dyn EnvConfig> =
            with_registry(registry, || scenario::ron_options().from_str(spec))
                .map_err(|e| ScenarioError::from_ron(Path::new("<env string>"), spec, e))
                .map_err(|e| no_env_hint(e.into(), registry))?;
        c
    };
    let resolved = one_line(&scenario::to_ron(&component)?);
    Ok((component.config, resolved))
}

/// Adds the list of known envs to an error when none is registered at all (no plugin found).
fn no_env_hint(e: anyhow::Error, registry: &Registry) -> anyhow::Error {
    let envs = registry.components(Kind::Env);
    if envs.is_empty() {
        e.context(
            "no env plugin was found: set RLRT_PLUGIN_PATH to a directory holding rlrt plugin \
             libraries (e.g. target/release of an rlrt checkout after `cargo build --release`)",
        )
    } else {
        e
    }
}

/// Wrappers parsed from a RON list (`[ActionRepeat(3), Grayscale()]`), applied innermost first.
pub fn wrap(
    env: Box<dyn Env>,
    wrappers: &str,
    ctx: &BuildContext<'_>,
    package_dirs: &[PathBuf],
) -> anyhow::Result<Box<dyn Env>> {
    let registry = registry(package_dirs);
    let list: Vec<Component<dyn WrapperConfig>> =
        with_registry(registry, || scenario::ron_options().from_str(wrappers))
            .map_err(|e| ScenarioError::from_ron(Path::new("<wrappers>"), wrappers, e))?;
    list.iter().try_fold(env, |env, w| w.config.wrap(env, ctx))
}

/// A component as one line of RON (`CartPole(max_steps: 500)`), every default filled in.
fn one_line(text: &str) -> String {
    let lines: Vec<&str> = text
        .lines()
        .filter(|l| !l.starts_with("#!"))
        .map(str::trim)
        .collect();
    lines.join(" ").replace("( ", "(").replace(", )", ")")
}

/// `_rlrt.plugins(package_dirs)`: every env component on the search path as
/// `(name, plugin, about)`.
#[pyfunction]
#[pyo3(name = "plugins")]
pub fn py_plugins(package_dirs: Vec<PathBuf>) -> Vec<(String, String, String)> {
    registry(&package_dirs)
        .components(Kind::Env)
        .into_iter()
        .map(|c| (c.name.to_string(), c.plugin, c.about.to_string()))
        .collect()
}
