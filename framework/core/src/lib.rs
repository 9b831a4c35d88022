//! # rlrt-core
//!
//! What every rlrt plugin and the host share: the four traits ([`Env`], [`Abstraction`],
//! [`Agent`], [`Shaper`]), spaces and observations, env wrappers, the config traits and the
//! [`Registrar`] a plugin registers its components with, and the plugin declaration
//! ([`export_plugin!`]).
//!
//! A plugin links this crate statically; the host checks at load time that both were built from
//! the same sources by the same compiler (see [`plugin`]).

pub mod abstraction;
pub mod agent;
pub mod bench;
pub mod component;
pub mod config;
pub mod context;
pub mod dataset;
pub mod diagnose;
pub mod env;
pub mod files;
pub mod guard;
pub mod memory;
pub mod metrics;
pub mod obs;
pub mod plugin;
pub mod registry;
pub mod shaper;
pub mod space;
pub mod threads;
pub mod wrappers;

pub use abstraction::Abstraction;
pub use agent::{ActMode, Agent, EpisodePlayer, EpisodeSummary, MetricColumn, Metrics, Transition};
pub use bench::BenchRecord;
pub use component::Component;
pub use config::{
    AbstractionConfig, AgentConfig, EnvConfig, ShaperConfig, StageKind, StageRef, Validate,
    WrapperConfig,
};
pub use context::{AgentContext, Artifacts, BuildContext, FitContext, Progress, ShaperContext};
pub use env::{Env, Info, Step};
pub use obs::{Action, Obs, ObsData};
pub use registry::{Kind, Registrar, Registry};
pub use shaper::{ShapeInput, Shaper};
pub use space::{DType, ElementBounds, Space};

/// Errors cross the plugin boundary as `anyhow::Error`.
pub type Error = anyhow::Error;
/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Re-exports for plugin authors: `use rlrt_core::prelude::*;`.
pub mod prelude {
    pub use crate::{
        ActMode, Action, Agent, AgentConfig, AgentContext, BuildContext, Env, EnvConfig, Info, Obs,
        Registrar, Result, Space, Step, Transition, Validate,
    };
    pub use serde::{Deserialize, Serialize};
}

pub use anyhow;
pub use serde;
pub use tracing;
