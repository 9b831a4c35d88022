//! The env as a stage sees it, and the agent built for it.

use crate::scenario::TrainStage;
use anyhow::{Context, Result};
use rlrt_core::wrappers::ObservationTransform;
use rlrt_core::{
    Action, Agent, AgentContext, BuildContext, Env, Obs, Shaper, ShaperContext, Space,
};

/// The env as a stage sees it: the shared part (env + wrappers that change dynamics) and the
/// agent's private observation transforms.
pub struct Pipeline {
    /// The env, wrapped up to the last dynamics-changing wrapper.
    pub env: Box<dyn Env>,
    /// The agent's own view, applied to the shared env's observations.
    pub view: Vec<Box<dyn ObservationTransform>>,
    /// The shared env's observation space.
    pub env_space: Space,
    /// The agent's observation space.
    pub agent_space: Space,
}

impl Pipeline {
    /// Builds `env` with `view` wrappers.
    pub fn build(
        env: &rlrt_core::Component<dyn rlrt_core::EnvConfig>,
        view: &[rlrt_core::Component<dyn rlrt_core::WrapperConfig>],
        ctx: &BuildContext<'_>,
    ) -> Result<Pipeline> {
        let mut env = env
            .build(ctx)
            .with_context(|| format!("building env `{}`", env.name))?;
        let mut transforms = Vec::new();
        for w in view {
            match w.transform(ctx)? {
                Some(t) => transforms.push((w.name, t)),
                None => {
                    // A dynamics wrapper: transforms before it become part of the shared env.
                    for (name, t) in transforms.drain(..) {
                        env = Box::new(
                            rlrt_core::wrappers::TransformObservation::new(env, t)
                                .with_context(|| format!("wrapper `{name}`"))?,
                        );
                    }
                    env = w
                        .wrap(env, ctx)
                        .with_context(|| format!("wrapper `{}`", w.name))?;
                }
            }
        }
        let env_space = env.observation_space();
        let mut agent_space = env_space.clone();
        let mut view = Vec::new();
        for (name, t) in transforms {
            agent_space = t
                .output_space(&agent_space)
                .with_context(|| format!("wrapper `{name}`"))?;
            view.push(t);
        }
        Ok(Pipeline {
            env,
            view,
            env_space,
            agent_space,
        })
    }

    /// Resets the env; returns (env observation, agent observation).
    pub fn reset(&mut self, seed: u64) -> Result<(Obs, Obs)> {
        let (raw, _) = self.env.reset(Some(seed))?;
        let mut obs = raw.clone();
        for t in &mut self.view {
            obs = t.reset(obs)?;
        }
        Ok((raw, obs))
    }

    /// Steps the env; returns the step (with the env observation) and the agent observation.
    pub fn step(&mut self, action: &Action) -> Result<(rlrt_core::Step, Obs)> {
        let step = self.env.step(action)?;
        let mut obs = step.obs.clone();
        for t in &mut self.view {
            obs = t.step(obs)?;
        }
        Ok((step, obs))
    }
}

/// Builds the agent of Train stage `t` for the spaces of `p`.
pub(crate) fn build_agent(
    t: &TrainStage,
    p: &Pipeline,
    ctx: &BuildContext<'_>,
) -> Result<Box<dyn Agent>> {
    let action_space = p.env.action_space();
    let actx = AgentContext {
        observation_space: &p.agent_space,
        action_space: &action_space,
        build: *ctx,
    };
    t.agent
        .build(&actx)
        .with_context(|| format!("building agent `{}`", t.agent.name))
}

/// Builds the shaper of Train stage `t` (if it has one) for the env of `p`.
pub(crate) fn build_shaper(
    t: &TrainStage,
    p: &Pipeline,
    ctx: &BuildContext<'_>,
) -> Result<Option<Box<dyn Shaper>>> {
    let Some(s) = &t.shaper else {
        return Ok(None);
    };
    let sctx = ShaperContext {
        observation_space: &p.env_space,
        agent_gamma: t.agent.gamma(),
        build: *ctx,
    };
    s.build(&sctx)
        .map(Some)
        .with_context(|| format!("building shaper `{}`", s.name))
}
