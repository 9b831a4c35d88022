//! Loading a scenario end to end: pass 1, plugins, pass 2.

use crate::builtin;
use crate::loader::{self, LoadedPlugin};
use crate::overrides;
use crate::scenario::{self, Scenario};
use anyhow::Context;
use rlrt_core::component::{with_registry, ComponentType};
use rlrt_core::{
    AbstractionConfig, AgentConfig, Component, EnvConfig, Kind, Registrar, Registry, ShaperConfig,
    WrapperConfig,
};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// A parsed scenario and what it needed to parse.
pub struct Session {
    /// The scenario file.
    pub path: PathBuf,
    /// Its text, after `--set` overrides.
    pub text: String,
    /// The parsed scenario.
    pub scenario: Scenario,
    /// The plugins it loaded.
    pub plugins: Vec<LoadedPlugin>,
    /// The registry they filled (lives for the whole process: plugins are never unloaded).
    pub registry: &'static Registry,
}

/// A registry with the framework's built-in components.
pub fn builtin_registry() -> Registry {
    let mut registry = Registry::new();
    builtin::register(&mut Registrar::new(
        &mut registry,
        "rlrt",
        tracing::dispatcher::get_default(|d| d.clone()),
    ));
    registry
}

/// The default configuration of a component, as RON (`Name(field: default, ...)`), when the
/// component can be written with no arguments (`Name()`); `None` when it needs arguments.
pub fn default_config(registry: &Registry, kind: Kind, name: &str) -> Option<String> {
    fn parse<T: ?Sized + ComponentType>(registry: &Registry, text: &str) -> Option<String> {
        let c: Component<T> =
            with_registry(registry, || scenario::ron_options().from_str(text)).ok()?;
        scenario::to_ron(&c).ok().map(|t| {
            t.lines()
                .filter(|l| !l.starts_with("#!"))
                .collect::<Vec<_>>()
                .join("\n")
        })
    }
    let text = format!("{name}()");
    match kind {
        Kind::Env => parse::<dyn EnvConfig>(registry, &text),
        Kind::Wrapper => parse::<dyn WrapperConfig>(registry, &text),
        Kind::Agent => parse::<dyn AgentConfig>(registry, &text),
        Kind::Shaper => parse::<dyn ShaperConfig>(registry, &text),
        Kind::Abstraction => parse::<dyn AbstractionConfig>(registry, &text),
    }
}

/// Loads the named plugins into `registry`, searching `extra_dirs` first.
pub fn load_plugins(
    names: &[String],
    extra_dirs: &[PathBuf],
    registry: &mut Registry,
) -> anyhow::Result<Vec<LoadedPlugin>> {
    let dirs = loader::search_path(extra_dirs);
    let mut loaded = Vec::new();
    for name in names {
        // The first file that passes the checks wins; a broken or stale copy earlier on the path
        // is skipped with a warning that names it (and is the error if no other copy works).
        let mut errors = Vec::new();
        let mut found = false;
        for file in loader::find(name, &dirs)? {
            match loader::load(name, &file, registry) {
                Ok(p) => {
                    for e in &errors {
                        tracing::warn!(
                            "plugin `{name}`: skipped a copy earlier on the search path, using {}: {e}",
                            p.file.display()
                        );
                    }
                    loaded.push(p);
                    found = true;
                    break;
                }
                Err(e) => errors.push(e),
            }
        }
        if !found {
            if let Some(e) = errors.into_iter().next() {
                return Err(e.into());
            }
        }
    }
    warn_about_duplicates(registry);
    Ok(loaded)
}

/// Logs a warning for every name registered twice for one kind (scenarios get the first).
fn warn_about_duplicates(registry: &Registry) {
    for kind in Kind::ALL {
        let all = registry.components(kind);
        for (i, c) in all.iter().enumerate() {
            if let Some(first) = all[..i].iter().find(|d| d.name == c.name) {
                tracing::warn!(
                    "{kind} `{}` is registered by both `{}` and `{}`; scenarios get the one from `{}`",
                    c.name,
                    first.plugin,
                    c.plugin,
                    first.plugin
                );
            }
        }
    }
}

/// The largest scenario file read (a guard against reading a device or a huge file by mistake).
pub const MAX_SCENARIO_BYTES: u64 = 16 << 20;

/// Reads `path`, applies `sets` (`path=value` overrides), loads the plugins and parses it.
pub fn open(path: &Path, sets: &[String]) -> anyhow::Result<Session> {
    let read_error = |source| crate::error::ScenarioError::Read {
        file: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(read_error)?;
    anyhow::ensure!(
        meta.is_file(),
        "{} is not a regular file: give the path of a scenario (.ron)",
        path.display()
    );
    anyhow::ensure!(
        meta.len() <= MAX_SCENARIO_BYTES,
        "{} is {} bytes; a scenario is at most {MAX_SCENARIO_BYTES} (is it the right file?)",
        path.display(),
        meta.len()
    );
    // `st_size` is not the length of every file (`/proc` files say 0, or a size they never
    // give): read in 64 KiB pieces (some `/proc` files only answer reads of whole records)
    // until the limit is passed, whatever the size says.
    let mut bytes = Vec::new();
    {
        use std::io::Read;
        let mut file = std::fs::File::open(path).map_err(read_error)?;
        let mut piece = vec![0u8; 64 << 10];
        while bytes.len() as u64 <= MAX_SCENARIO_BYTES {
            match file.read(&mut piece) {
                Ok(0) => break,
                Ok(n) => bytes.extend_from_slice(&piece[..n]),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(read_error(e).into()),
            }
        }
    }
    anyhow::ensure!(
        bytes.len() as u64 <= MAX_SCENARIO_BYTES,
        "{} holds more than {MAX_SCENARIO_BYTES} bytes; a scenario is at most that (is it the right file?)",
        path.display()
    );
    let original = String::from_utf8(bytes)
        .map_err(|e| read_error(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))?;
    let original = strip_bom(&original);
    let (text, applied) = overrides::apply_tracked(original, sets)
        .with_context(|| format!("applying --set to {}", path.display()))?;
    open_text(path, text.clone()).map_err(|e| blame_set(e, &text, &applied))
}

/// The text without a leading UTF-8 byte-order mark (which some editors write, and RON refuses).
fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

/// A parse error inside a value that a `--set` wrote is reported as that `--set`'s error (the
/// command line is where to fix it), not as a line of the file.
fn blame_set(e: anyhow::Error, text: &str, applied: &[overrides::Applied]) -> anyhow::Error {
    let Some(crate::error::ScenarioError::Parse {
        line, col, message, ..
    }) = e.downcast_ref::<crate::error::ScenarioError>()
    else {
        return e;
    };
    let line_start: usize = text
        .split_inclusive('\n')
        .take(line - 1)
        .map(str::len)
        .sum();
    let line_text = text[line_start..].lines().next().unwrap_or("");
    let offset = line_start
        + line_text
            .char_indices()
            .nth(col - 1)
            .map_or(line_text.len(), |(i, _)| i);
    match applied
        .iter()
        .find(|a| a.range.contains(&offset) || (a.range.end == offset && offset > a.range.start))
    {
        Some(a) => anyhow::anyhow!(
            "`--set {}` (column {} of its value): {message}",
            a.set,
            offset - a.range.start + 1
        ),
        None => e,
    }
}

/// A plugin that cannot be loaded, positioned at the scenario's `plugins` list.
fn plugins_error(path: &Path, text: &str, e: anyhow::Error) -> anyhow::Error {
    let offset = crate::overrides::layout(text)
        .and_then(|l| {
            l.fields
                .iter()
                .find(|(k, _)| k == "plugins")
                .map(|(_, at)| *at)
        })
        .unwrap_or(0);
    crate::error::ScenarioError::at(path, text, offset, e.to_string()).into()
}

/// Like [`open`], for scenario text that was already read (e.g. a run's `run.ron`).
pub fn open_text(path: &Path, text: String) -> anyhow::Result<Session> {
    open_text_cached(path, text, &mut PluginCache::default())
}

/// Registries already filled, by the plugins and plugin directories they were loaded from, so
/// many scenarios can be checked in one process without loading the same plugins again.
#[derive(Default)]
pub struct PluginCache {
    loaded: HashMap<PluginSet, (Vec<LoadedPlugin>, &'static Registry)>,
}

/// The plugins a scenario names and the extra directories it searches.
type PluginSet = (Vec<String>, Vec<PathBuf>);

/// Like [`open_text`], reusing the registries in `cache` (and adding to it).
pub fn open_text_cached(
    path: &Path,
    text: String,
    cache: &mut PluginCache,
) -> anyhow::Result<Session> {
    open_with_plugin_base(path, path, text, cache)
}

/// Like [`open_text`] for a copy of a scenario kept elsewhere (a run directory's `run.ron`):
/// errors name `path`, while relative `plugin_paths` resolve against the original file
/// `plugin_base`, as they did when the copy was made.
pub fn open_copy(path: &Path, plugin_base: &Path, text: String) -> anyhow::Result<Session> {
    open_with_plugin_base(path, plugin_base, text, &mut PluginCache::default())
}

fn open_with_plugin_base(
    path: &Path,
    plugin_base: &Path,
    text: String,
    cache: &mut PluginCache,
) -> anyhow::Result<Session> {
    let text = match strip_bom(&text) {
        stripped if stripped.len() < text.len() => stripped.to_string(),
        _ => text,
    };
    let header = scenario::read_header(path, &text)?;
    let dirs = scenario::plugin_dirs(plugin_base, &header);
    let key = (header.plugins.clone(), dirs.clone());
    let (plugins, registry) = match cache.loaded.get(&key) {
        Some(hit) => hit.clone(),
        None => {
            let mut registry = builtin_registry();
            let plugins = load_plugins(&header.plugins, &dirs, &mut registry)
                .map_err(|e| plugins_error(path, &text, e))?;
            let registry: &'static Registry = Box::leak(Box::new(registry));
            cache.loaded.insert(key, (plugins.clone(), registry));
            (plugins, registry)
        }
    };
    let scenario = scenario::parse(path, &text, registry)?;
    Ok(Session {
        path: path.to_path_buf(),
        text,
        scenario,
        plugins,
        registry,
    })
}
