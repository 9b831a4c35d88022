//! The component registry: named factories that plugins register and scenarios refer to.
//!
//! The host owns one [`Registry`]. Each plugin's entry function receives a [`Registrar`] and
//! registers its components by name; the scenario parser then resolves `CartPole(...)` to the
//! factory registered as `CartPole`, which deserialises the config inside the plugin.

use crate::bench::BenchRecord;
use crate::config::{
    AbstractionConfig, AgentConfig, EnvConfig, ShaperConfig, Validate, WrapperConfig,
};
use crate::diagnose::improve_serde_message;
use crate::guard::{catch, Guarded};
use serde::de::DeserializeOwned;
use std::fmt;

/// The kinds of component a plugin can provide.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Kind {
    /// An environment ([`EnvConfig`]).
    Env,
    /// An env wrapper or observation transform ([`WrapperConfig`]).
    Wrapper,
    /// An agent ([`AgentConfig`]).
    Agent,
    /// A reward shaper ([`ShaperConfig`]).
    Shaper,
    /// A state abstraction ([`AbstractionConfig`]).
    Abstraction,
}

impl Kind {
    /// All kinds, in display order.
    pub const ALL: [Kind; 5] = [
        Kind::Env,
        Kind::Wrapper,
        Kind::Agent,
        Kind::Shaper,
        Kind::Abstraction,
    ];

    /// Lower-case name, as used in messages.
    pub fn label(self) -> &'static str {
        match self {
            Kind::Env => "env",
            Kind::Wrapper => "wrapper",
            Kind::Agent => "agent",
            Kind::Shaper => "shaper",
            Kind::Abstraction => "abstraction",
        }
    }
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.label())
    }
}

/// Deserialises one component's config from the scenario (runs inside the providing plugin).
pub type Factory<T> = Box<
    dyn Fn(&mut dyn erased_serde::Deserializer<'_>) -> Result<Box<T>, erased_serde::Error>
        + Send
        + Sync,
>;

/// A benchmark a plugin provides: returns its measured records.
pub type Benchmark = Box<dyn Fn() -> crate::Result<Vec<BenchRecord>> + Send + Sync>;

/// One registered component.
pub struct Entry<T: ?Sized> {
    /// The name scenarios use (`CarRacing`).
    pub name: &'static str,
    /// A one-line description.
    pub about: &'static str,
    /// The plugin that registered it.
    pub plugin: String,
    /// Parses its config.
    pub factory: Factory<T>,
}

/// A registered benchmark.
pub struct BenchEntry {
    /// Name used by `rlrt bench NAME`.
    pub name: &'static str,
    /// A one-line description.
    pub about: &'static str,
    /// The plugin that registered it.
    pub plugin: String,
    /// Runs it.
    pub run: Benchmark,
}

/// Every component known to the host.
#[derive(Default)]
pub struct Registry {
    /// Environments.
    pub envs: Vec<Entry<dyn EnvConfig>>,
    /// Wrappers.
    pub wrappers: Vec<Entry<dyn WrapperConfig>>,
    /// Agents.
    pub agents: Vec<Entry<dyn AgentConfig>>,
    /// Shapers.
    pub shapers: Vec<Entry<dyn ShaperConfig>>,
    /// Abstractions.
    pub abstractions: Vec<Entry<dyn AbstractionConfig>>,
    /// Benchmarks.
    pub benchmarks: Vec<BenchEntry>,
}

/// A summary of one registered component, for listings and messages.
#[derive(Debug, Clone)]
pub struct ComponentInfo {
    /// Its kind.
    pub kind: Kind,
    /// Its name.
    pub name: &'static str,
    /// Its description.
    pub about: &'static str,
    /// The plugin that provides it.
    pub plugin: String,
}

impl Registry {
    /// An empty registry.
    pub fn new() -> Registry {
        Registry::default()
    }

    /// Every component of `kind`.
    pub fn components(&self, kind: Kind) -> Vec<ComponentInfo> {
        fn infos<T: ?Sized>(kind: Kind, v: &[Entry<T>]) -> Vec<ComponentInfo> {
            v.iter()
                .map(|e| ComponentInfo {
                    kind,
                    name: e.name,
                    about: e.about,
                    plugin: e.plugin.clone(),
                })
                .collect()
        }
        match kind {
            Kind::Env => infos(kind, &self.envs),
            Kind::Wrapper => infos(kind, &self.wrappers),
            Kind::Agent => infos(kind, &self.agents),
            Kind::Shaper => infos(kind, &self.shapers),
            Kind::Abstraction => infos(kind, &self.abstractions),
        }
    }

    /// Every component of every kind.
    pub fn all_components(&self) -> Vec<ComponentInfo> {
        Kind::ALL.iter().flat_map(|k| self.components(*k)).collect()
    }
}

/// Builds a factory, instantiated inside the plugin that registers `C`.
fn factory<C, T>(name: &'static str, boxed: fn(Guarded<C>) -> Box<T>) -> Factory<T>
where
    C: DeserializeOwned + Validate + 'static,
    T: ?Sized + 'static,
{
    Box::new(move |de| {
        use serde::de::Error;
        let parsed = catch(name, "deserialize", || {
            Ok(erased_serde::deserialize::<C>(de)
                .map_err(|e| improve_serde_message(&e.to_string())))
        })
        .map_err(|e| erased_serde::Error::custom(e.to_string()))?;
        let config = parsed.map_err(erased_serde::Error::custom)?;
        let checked = catch(name, "validate", || Ok(config.validate()))
            .map_err(|e| erased_serde::Error::custom(e.to_string()))?;
        checked.map_err(|msg| erased_serde::Error::custom(format!("invalid `{name}`: {msg}")))?;
        Ok(boxed(Guarded::new(name, config)))
    })
}

/// What a plugin's entry function receives: registers components under the plugin's name.
pub struct Registrar<'a> {
    registry: &'a mut Registry,
    plugin: String,
    dispatch: tracing::Dispatch,
}

impl<'a> Registrar<'a> {
    /// A registrar that adds to `registry` on behalf of `plugin`. Called by the host.
    pub fn new(registry: &'a mut Registry, plugin: &str, dispatch: tracing::Dispatch) -> Self {
        Registrar {
            registry,
            plugin: plugin.to_string(),
            dispatch,
        }
    }

    /// The host's tracing dispatcher (installed by [`crate::export_plugin!`] before registering).
    pub fn dispatch(&self) -> &tracing::Dispatch {
        &self.dispatch
    }

    /// The name of the plugin registering.
    pub fn plugin(&self) -> &str {
        &self.plugin
    }

    /// Registers an environment.
    pub fn env<C>(&mut self, name: &'static str, about: &'static str) -> &mut Self
    where
        C: EnvConfig + DeserializeOwned + 'static,
    {
        let factory = factory::<C, dyn EnvConfig>(name, |g| Box::new(g));
        self.registry.envs.push(Entry {
            name,
            about,
            plugin: self.plugin.clone(),
            factory,
        });
        self
    }

    /// Registers an env wrapper.
    pub fn wrapper<C>(&mut self, name: &'static str, about: &'static str) -> &mut Self
    where
        C: WrapperConfig + DeserializeOwned + 'static,
    {
        let factory = factory::<C, dyn WrapperConfig>(name, |g| Box::new(g));
        self.registry.wrappers.push(Entry {
            name,
            about,
            plugin: self.plugin.clone(),
            factory,
        });
        self
    }

    /// Registers an agent.
    pub fn agent<C>(&mut self, name: &'static str, about: &'static str) -> &mut Self
    where
        C: AgentConfig + DeserializeOwned + 'static,
    {
        let factory = factory::<C, dyn AgentConfig>(name, |g| Box::new(g));
        self.registry.agents.push(Entry {
            name,
            about,
            plugin: self.plugin.clone(),
            factory,
        });
        self
    }

    /// Registers a reward shaper.
    pub fn shaper<C>(&mut self, name: &'static str, about: &'static str) -> &mut Self
    where
        C: ShaperConfig + DeserializeOwned + 'static,
    {
        let factory = factory::<C, dyn ShaperConfig>(name, |g| Box::new(g));
        self.registry.shapers.push(Entry {
            name,
            about,
            plugin: self.plugin.clone(),
            factory,
        });
        self
    }

    /// Registers a state abstraction.
    pub fn abstraction<C>(&mut self, name: &'static str, about: &'static str) -> &mut Self
    where
        C: AbstractionConfig + DeserializeOwned + 'static,
    {
        let factory = factory::<C, dyn AbstractionConfig>(name, |g| Box::new(g));
        self.registry.abstractions.push(Entry {
            name,
            about,
            plugin: self.plugin.clone(),
            factory,
        });
        self
    }

    /// Registers a benchmark, run by `rlrt bench NAME`.
    pub fn benchmark(
        &mut self,
        name: &'static str,
        about: &'static str,
        run: fn() -> crate::Result<Vec<BenchRecord>>,
    ) -> &mut Self {
        let guarded: Benchmark = Box::new(move || catch(name, "benchmark", run));
        self.registry.benchmarks.push(BenchEntry {
            name,
            about,
            plugin: self.plugin.clone(),
            run: guarded,
        });
        self
    }
}
