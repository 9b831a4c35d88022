//! Panic guards for the plugin boundary.
//!
//! A panic that unwinds out of a plugin's image into the host aborts the process, so every call
//! the host makes into plugin code goes through a [`Guarded`] wrapper. The registrar wraps each
//! component at registration time: its generic code is instantiated inside the plugin, so the
//! `catch_unwind` runs on the plugin's side of the boundary and the panic comes back as an error.

use crate::abstraction::Abstraction;
use crate::agent::{ActMode, Agent, EpisodePlayer, Metrics, Transition};
use crate::config::{
    AbstractionConfig, AgentConfig, EnvConfig, ShaperConfig, Validate, WrapperConfig,
};
use crate::context::{AgentContext, BuildContext, FitContext, ShaperContext};
use crate::env::{Env, Info, Step};
use crate::obs::{Action, Obs};
use crate::shaper::{ShapeInput, Shaper};
use crate::space::Space;
use crate::wrappers::ObservationTransform;
use crate::Result;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

/// Runs `f`, turning a panic into an error that names the component and the call.
pub fn catch<T>(component: &str, call: &str, f: impl FnOnce() -> Result<T>) -> Result<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(result) => result,
        Err(payload) => {
            let msg = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "(no message)".into());
            Err(anyhow::anyhow!("`{component}` panicked in `{call}`: {msg}"))
        }
    }
}

/// A component whose every call is guarded against panics.
pub struct Guarded<T> {
    /// Component name, for messages.
    pub name: &'static str,
    /// The wrapped component.
    pub inner: T,
}

impl<T> Guarded<T> {
    /// Wraps `inner`.
    pub fn new(name: &'static str, inner: T) -> Self {
        Guarded { name, inner }
    }
}

impl<T: erased_serde::Serialize> serde::Serialize for Guarded<T> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        erased_serde::serialize(&self.inner, s)
    }
}

impl<T: Validate> Validate for Guarded<T> {
    fn validate(&self) -> std::result::Result<(), String> {
        self.inner.validate()
    }
    fn stage_refs(&self) -> Vec<crate::StageRef> {
        catch(self.name, "stage_refs", || Ok(self.inner.stage_refs())).unwrap_or_else(|e| {
            tracing::error!("{e}");
            Vec::new()
        })
    }
}

impl<E: Env> Env for Guarded<E> {
    fn observation_space(&self) -> Space {
        self.inner.observation_space()
    }
    fn action_space(&self) -> Space {
        self.inner.action_space()
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<(Obs, Info)> {
        catch(self.name, "reset", || self.inner.reset(seed))
    }
    fn step(&mut self, action: &Action) -> Result<Step> {
        catch(self.name, "step", || self.inner.step(action))
    }
    fn step_unobserved(&mut self, action: &Action) -> Result<Step> {
        catch(self.name, "step", || self.inner.step_unobserved(action))
    }
    fn current_observation(&mut self) -> Result<Option<Obs>> {
        catch(self.name, "current_observation", || {
            self.inner.current_observation()
        })
    }
    fn render(&mut self) -> Result<Option<Obs>> {
        catch(self.name, "render", || self.inner.render())
    }
}

impl<A: Agent> Agent for Guarded<A> {
    fn act(&mut self, obs: &Obs, mode: ActMode) -> Result<Action> {
        catch(self.name, "act", || self.inner.act(obs, mode))
    }
    fn begin_episode(&mut self, obs: &Obs) -> Result<()> {
        catch(self.name, "begin_episode", || self.inner.begin_episode(obs))
    }
    fn begin_eval_episode(&mut self, obs: &Obs) -> Result<()> {
        catch(self.name, "begin_eval_episode", || {
            self.inner.begin_eval_episode(obs)
        })
    }
    fn observe(&mut self, t: &Transition<'_>) -> Result<()> {
        catch(self.name, "observe", || self.inner.observe(t))
    }
    fn learn(&mut self) -> Result<Option<Metrics>> {
        catch(self.name, "learn", || self.inner.learn())
    }
    fn state_metrics(&self) -> Metrics {
        catch(self.name, "state_metrics", || {
            Ok(self.inner.state_metrics())
        })
        .unwrap_or_default()
    }
    fn metric_columns(&self) -> Vec<crate::agent::MetricColumn> {
        catch(self.name, "metric_columns", || {
            Ok(self.inner.metric_columns())
        })
        .unwrap_or_default()
    }
    fn values(&mut self, batch: &[Obs]) -> Result<Option<Vec<f64>>> {
        catch(self.name, "values", || self.inner.values(batch))
    }
    fn progress_note(&self) -> Option<String> {
        catch(self.name, "progress_note", || {
            Ok(self.inner.progress_note())
        })
        .ok()
        .flatten()
    }
    fn workers(&self) -> usize {
        catch(self.name, "workers", || Ok(self.inner.workers())).unwrap_or(1)
    }
    fn players(&mut self, max: usize) -> Result<Vec<Box<dyn EpisodePlayer>>> {
        let players = catch(self.name, "players", || self.inner.players(max))?;
        Ok(players
            .into_iter()
            .map(|p| Box::new(Guarded::new(self.name, p)) as Box<dyn EpisodePlayer>)
            .collect())
    }
    fn commit_played(&mut self, outcome: &Metrics) -> Result<()> {
        catch(self.name, "commit_played", || {
            self.inner.commit_played(outcome)
        })
    }
    fn save(&self, dir: &Path) -> Result<()> {
        catch(self.name, "save", || self.inner.save(dir))
    }
    fn load(&mut self, dir: &Path) -> Result<()> {
        catch(self.name, "load", || self.inner.load(dir))
    }
}

impl<P: EpisodePlayer> EpisodePlayer for Guarded<P> {
    fn begin(&mut self, obs: &Obs) -> Result<()> {
        catch(self.name, "begin (episode player)", || {
            self.inner.begin(obs)
        })
    }
    fn act(&mut self, obs: &Obs) -> Result<Action> {
        catch(self.name, "act (episode player)", || self.inner.act(obs))
    }
    fn observe(&mut self, t: &Transition<'_>) -> Result<()> {
        catch(self.name, "observe (episode player)", || {
            self.inner.observe(t)
        })
    }
    fn outcome(&self) -> Result<Metrics> {
        catch(self.name, "outcome (episode player)", || {
            self.inner.outcome()
        })
    }
}

impl<S: Shaper> Shaper for Guarded<S> {
    fn begin_episode(&mut self, obs: &Obs) -> Result<()> {
        catch(self.name, "begin_episode", || self.inner.begin_episode(obs))
    }
    fn shape(&mut self, step: &ShapeInput<'_>) -> Result<f64> {
        catch(self.name, "shape", || self.inner.shape(step))
    }
    fn potential(&mut self, obs: &Obs) -> Result<Option<f64>> {
        catch(self.name, "potential", || self.inner.potential(obs))
    }
}

impl<A: Abstraction> Abstraction for Guarded<A> {
    fn input_space(&self) -> Space {
        self.inner.input_space()
    }
    fn latent_dim(&self) -> usize {
        self.inner.latent_dim()
    }
    fn encode(&mut self, batch: &[Obs]) -> Result<Vec<Vec<f32>>> {
        catch(self.name, "encode", || self.inner.encode(batch))
    }
    fn decode(&mut self, latents: &[Vec<f32>]) -> Result<Option<Vec<Obs>>> {
        catch(self.name, "decode", || self.inner.decode(latents))
    }
}

impl<T: ObservationTransform> ObservationTransform for Guarded<T> {
    fn output_space(&self, input: &Space) -> Result<Space> {
        catch(self.name, "output_space", || self.inner.output_space(input))
    }
    fn reset(&mut self, obs: Obs) -> Result<Obs> {
        catch(self.name, "reset", || self.inner.reset(obs))
    }
    fn step(&mut self, obs: Obs) -> Result<Obs> {
        catch(self.name, "step", || self.inner.step(obs))
    }
}

impl<C: EnvConfig> EnvConfig for Guarded<C> {
    fn build(&self, ctx: &BuildContext<'_>) -> Result<Box<dyn Env>> {
        let env = catch(self.name, "build", || self.inner.build(ctx))?;
        Ok(Box::new(Guarded::new(self.name, env)))
    }
}

impl<C: WrapperConfig> WrapperConfig for Guarded<C> {
    fn wrap(&self, env: Box<dyn Env>, ctx: &BuildContext<'_>) -> Result<Box<dyn Env>> {
        let env = catch(self.name, "wrap", || self.inner.wrap(env, ctx))?;
        Ok(Box::new(Guarded::new(self.name, env)))
    }
    fn transform(&self, ctx: &BuildContext<'_>) -> Result<Option<Box<dyn ObservationTransform>>> {
        let t = catch(self.name, "transform", || self.inner.transform(ctx))?;
        Ok(t.map(|t| Box::new(Guarded::new(self.name, t)) as Box<dyn ObservationTransform>))
    }
}

impl<C: AgentConfig> AgentConfig for Guarded<C> {
    fn build(&self, ctx: &AgentContext<'_>) -> Result<Box<dyn Agent>> {
        let agent = catch(self.name, "build", || self.inner.build(ctx))?;
        Ok(Box::new(Guarded::new(self.name, agent)))
    }
    fn gamma(&self) -> Option<f64> {
        self.inner.gamma()
    }
}

impl<C: ShaperConfig> ShaperConfig for Guarded<C> {
    fn build(&self, ctx: &ShaperContext<'_>) -> Result<Box<dyn Shaper>> {
        let shaper = catch(self.name, "build", || self.inner.build(ctx))?;
        Ok(Box::new(Guarded::new(self.name, shaper)))
    }
}

impl<C: AbstractionConfig> AbstractionConfig for Guarded<C> {
    fn fit(&self, ctx: &FitContext<'_>) -> Result<()> {
        catch(self.name, "fit", || self.inner.fit(ctx))
    }
    fn load(&self, dir: &Path, ctx: &BuildContext<'_>) -> Result<Box<dyn Abstraction>> {
        let a = catch(self.name, "load", || self.inner.load(dir, ctx))?;
        Ok(Box::new(Guarded::new(self.name, a)))
    }
}
