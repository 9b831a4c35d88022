//! `Component<T>`: a named, plugin-provided config inside a scenario (`CartPole(max_steps: 200)`).
//!
//! Deserialisation looks the name up in the registry made active with [`with_registry`] and hands
//! the rest of the input to the plugin's factory; serialisation writes `Name(fields...)` back.

use crate::config::{AbstractionConfig, AgentConfig, EnvConfig, ShaperConfig, WrapperConfig};
use crate::diagnose::suggest;
use crate::registry::{Entry, Kind, Registry};
use serde::de::{self, DeserializeSeed, EnumAccess, VariantAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::cell::Cell;
use std::fmt;

thread_local! {
    static ACTIVE: Cell<*const Registry> = const { Cell::new(std::ptr::null()) };
}

/// Runs `f` with `registry` active for [`Component`] deserialisation on this thread.
pub fn with_registry<R>(registry: &Registry, f: impl FnOnce() -> R) -> R {
    struct Restore(*const Registry);
    impl Drop for Restore {
        fn drop(&mut self) {
            ACTIVE.with(|a| a.set(self.0));
        }
    }
    let _restore = Restore(ACTIVE.with(|a| a.replace(registry as *const Registry)));
    f()
}

/// Calls `f` with the registry that [`with_registry`] made active on this thread (if any). The
/// borrow is handed to `f` only, so it cannot outlive the `with_registry` call that set it.
fn with_active_registry<R>(f: impl FnOnce(Option<&Registry>) -> R) -> R {
    let active = ACTIVE.with(|a| a.get());
    // SAFETY: a non-null pointer is set only for the duration of `with_registry`, which borrows
    // the registry for that long, and `f` (called within it) cannot keep the reference.
    f(unsafe { active.as_ref() })
}

/// A trait-object config type that can appear as a component in a scenario.
pub trait ComponentType: Send + Sync {
    /// Its kind.
    const KIND: Kind;
    /// The registered entries of this kind.
    fn entries(registry: &Registry) -> &[Entry<Self>];
    /// Serialises the config's fields.
    fn serialize_fields<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error>;
}

macro_rules! component_type {
    ($trait:ident, $kind:ident, $field:ident) => {
        impl ComponentType for dyn $trait {
            const KIND: Kind = Kind::$kind;
            fn entries(registry: &Registry) -> &[Entry<Self>] {
                &registry.$field
            }
            fn serialize_fields<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                erased_serde::serialize(self, s)
            }
        }
    };
}
component_type!(EnvConfig, Env, envs);
component_type!(WrapperConfig, Wrapper, wrappers);
component_type!(AgentConfig, Agent, agents);
component_type!(ShaperConfig, Shaper, shapers);
component_type!(AbstractionConfig, Abstraction, abstractions);

/// A named component config from a scenario.
pub struct Component<T: ?Sized> {
    /// The registered name (`CartPole`).
    pub name: &'static str,
    /// The plugin that provides it.
    pub plugin: String,
    /// The parsed config.
    pub config: Box<T>,
}

impl<T: ?Sized> fmt::Debug for Component<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}(..)", self.name)
    }
}

impl<T: ?Sized> std::ops::Deref for Component<T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.config
    }
}

impl<T: ?Sized + ComponentType> Serialize for Component<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        struct Fields<'a, T: ?Sized>(&'a T);
        impl<T: ?Sized + ComponentType> Serialize for Fields<'_, T> {
            fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                self.0.serialize_fields(s)
            }
        }
        s.serialize_newtype_variant(T::KIND.label(), 0, self.name, &Fields(&*self.config))
    }
}

impl<'de, T: ?Sized + ComponentType> Deserialize<'de> for Component<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_enum(
            T::KIND.label(),
            &[],
            ComponentVisitor::<T>(std::marker::PhantomData),
        )
    }
}

struct ComponentVisitor<T: ?Sized>(std::marker::PhantomData<fn() -> Box<T>>);

impl<'de, T: ?Sized + ComponentType> Visitor<'de> for ComponentVisitor<T> {
    type Value = Component<T>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "a {} such as `Name(field: value, ...)`", T::KIND)
    }

    fn visit_enum<A: EnumAccess<'de>>(self, data: A) -> Result<Self::Value, A::Error> {
        let (name, variant) = data.variant_seed(NameSeed)?;
        with_active_registry(|registry| {
            let registry = registry
                .ok_or_else(|| de::Error::custom("internal: no component registry is active"))?;
            let entries = T::entries(registry);
            let Some(entry) = entries.iter().find(|e| e.name == name) else {
                return Err(de::Error::custom(unknown_component(
                    T::KIND,
                    &name,
                    entries,
                )));
            };
            let config = variant.newtype_variant_seed(FactorySeed(entry))?;
            Ok(Component {
                name: entry.name,
                plugin: entry.plugin.clone(),
                config,
            })
        })
    }
}

/// The message for a component name nobody registered.
fn unknown_component<T: ?Sized>(kind: Kind, name: &str, entries: &[Entry<T>]) -> String {
    let mut msg = format!("unknown {kind} `{name}`");
    if let Some(best) = suggest(name, entries.iter().map(|e| e.name)) {
        msg += &format!("; did you mean `{best}`?");
    }
    if entries.is_empty() {
        msg += &format!(
            " (the scenario's plugins register no {kind}: add the plugin that provides `{name}` to `plugins: [...]`; `rlrt plugins` lists them)"
        );
    } else {
        let list: Vec<String> = entries
            .iter()
            .map(|e| format!("`{}` (plugin `{}`)", e.name, e.plugin))
            .collect();
        msg += &format!(
            " (registered {kind}s: {}; if `{name}` comes from another plugin, add it to `plugins: [...]`)",
            list.join(", ")
        );
    }
    msg
}

struct NameSeed;

impl<'de> DeserializeSeed<'de> for NameSeed {
    type Value = String;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<String, D::Error> {
        struct NameVisitor;
        impl Visitor<'_> for NameVisitor {
            type Value = String;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a component name")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<String, E> {
                Ok(v.to_string())
            }
        }
        d.deserialize_identifier(NameVisitor)
    }
}

struct FactorySeed<'a, T: ?Sized>(&'a Entry<T>);

impl<'de, T: ?Sized> DeserializeSeed<'de> for FactorySeed<'_, T> {
    type Value = Box<T>;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Box<T>, D::Error> {
        let mut erased = <dyn erased_serde::Deserializer>::erase(d);
        (self.0.factory)(&mut erased).map_err(de::Error::custom)
    }
}
