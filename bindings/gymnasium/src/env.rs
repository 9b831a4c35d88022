//! `Gymnasium(id: ..., kwargs: {...})`: the config, its check, and the env.

use crate::python::{self, describe_error};
use crate::spaces::{self, ActPlan, Described, ObsKind, ObsPlan};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use rlrt_core::prelude::*;
use std::collections::{BTreeMap, HashMap};
use std::sync::Mutex;

/// Configuration of `Gymnasium(...)`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GymnasiumConfig {
    /// The id given to `gymnasium.make`: `"CartPole-v1"`, `"CarRacing-v3"`, or
    /// `"my_package.envs:GridWorld-v0"` (imports `my_package.envs`, which registers the env).
    pub id: String,
    /// Keyword arguments of `gymnasium.make`: the env's own (`{"continuous": false}`) and make's
    /// (`{"max_episode_steps": 200}`). Values are RON numbers, booleans, strings, lists, maps
    /// and `()` (Python's `None`).
    #[serde(default)]
    pub kwargs: BTreeMap<String, serde_json::Value>,
}

impl GymnasiumConfig {
    fn kwargs_json(&self) -> String {
        serde_json::to_string(&self.kwargs).expect("JSON values serialise")
    }
}

/// What checking a config found out: its spaces and conversions.
#[derive(Debug, Clone)]
struct Plan {
    obs: ObsPlan,
    act: ActPlan,
}

/// Held for every call into a Gymnasium env (make, reset, step, render, close), so that one
/// process runs one such call at a time, whichever thread makes it. The GIL alone does not give
/// that: Python switches threads inside a call, and native code may let go of the GIL, so two
/// envs stepped from two threads interleave. That is not safe for every env: two CarRacing-v3
/// instances stepped from two Python threads of one interpreter give different observations
/// for the same seed and actions (the car's position is equal, the rendered frame is not), and
/// the same check with each step under one lock gives equal ones. Taken before the GIL, never
/// while holding it, so the two cannot deadlock.
static ENV_CALLS: Mutex<()> = Mutex::new(());

/// Runs `f` with the GIL, one env call of the process at a time (see [`ENV_CALLS`]).
fn exclusive<T>(f: impl for<'py> FnOnce(Python<'py>) -> T) -> T {
    let _one_at_a_time = ENV_CALLS.lock().unwrap_or_else(|p| p.into_inner());
    Python::attach(f)
}

/// Plans of configs already checked (`rlrt run` parses a scenario more than once).
static CHECKED: Mutex<Option<Checked>> = Mutex::new(None);

/// The outcome of [`check`] by (id, kwargs as JSON).
type Checked = HashMap<(String, String), Result<Plan, String>>;

/// Makes the env once and translates its spaces, so that a missing Python, package or id, bad
/// kwargs and unsupported spaces are reported by `rlrt check`.
fn check(id: &str, kwargs_json: &str) -> Result<Plan, String> {
    let key = (id.to_string(), kwargs_json.to_string());
    if let Some(done) = CHECKED
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .get_or_insert_with(HashMap::new)
        .get(&key)
    {
        return done.clone();
    }
    // The interpreter is started (and given the user's sys.path) before anything attaches to it.
    let result = python::bridge().and_then(|_| {
        exclusive(|py| -> Result<Plan, String> {
            let (env, plan) = make(py, id, kwargs_json)?;
            let _ = env.call_method0("close");
            Ok(plan)
        })
    });
    CHECKED
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .get_or_insert_with(HashMap::new)
        .insert(key, result.clone());
    result
}

/// `gymnasium.make(id, **kwargs)` and the plan for its spaces.
fn make<'py>(
    py: Python<'py>,
    id: &str,
    kwargs_json: &str,
) -> Result<(Bound<'py, PyAny>, Plan), String> {
    let bridge = python::bridge()?.bind(py);
    let env = bridge
        .call_method1("make", (id, kwargs_json))
        .map_err(|e| {
            let unknown = bridge
                .getattr("UnknownId")
                .is_ok_and(|t| e.matches(py, t).unwrap_or(false));
            if unknown {
                format!(
                    "unknown Gymnasium id `{id}`: {} (`python -c 'import gymnasium; \
                 gymnasium.pprint_registry()'` lists the registered ids; an env of your own \
                 package is `id: \"your_module:YourEnv-v0\"`, which imports `your_module` first)",
                    e.value(py)
                )
            } else {
                format!(
                    "gymnasium.make(\"{id}\", **{kwargs_json}) failed: {}",
                    describe_error(py, &e)
                )
            }
        })?;
    let describe = |role: &str| -> Result<Described, String> {
        let space = env
            .getattr(format!("{role}_space").as_str())
            .map_err(|e| format!("`{id}` has no {role}_space: {e}"))?;
        bridge
            .call_method1("describe", (space, role))
            .and_then(|d| d.extract::<Described>())
            .map_err(|e| format!("could not read `{id}`'s {role} space: {e}"))
    };
    let obs = describe("observation")
        .and_then(|d| spaces::observation(&d))
        .map_err(|e| format!("`{id}`: {e}"))?;
    let act = describe("action")
        .and_then(|d| spaces::action(&d))
        .map_err(|e| format!("`{id}`: {e}"))?;
    let plan = Plan { obs, act };
    Ok((env, plan))
}

impl Validate for GymnasiumConfig {
    fn validate(&self) -> Result<(), String> {
        if self.id.trim().is_empty() {
            return Err(
                "`id` must name a Gymnasium env, e.g. `Gymnasium(id: \"CartPole-v1\")`".into(),
            );
        }
        check(&self.id, &self.kwargs_json()).map(|_| ())
    }
}

impl EnvConfig for GymnasiumConfig {
    fn build(&self, ctx: &BuildContext<'_>) -> rlrt_core::Result<Box<dyn Env>> {
        Ok(Box::new(
            GymnasiumEnv::new(self, ctx.seed).map_err(rlrt_core::anyhow::Error::msg)?,
        ))
    }
}

/// A Gymnasium env behind the bridge.
pub struct GymnasiumEnv {
    id: String,
    /// The bridge's `Bridge` object around the env.
    bridge: Py<PyAny>,
    obs: ObsPlan,
    act: ActPlan,
    /// The seed of the first episode when the first `reset` brings none.
    seed: u64,
    seeded: bool,
}

impl GymnasiumEnv {
    /// Makes the env of `config`; `seed` seeds the first episode unless `reset` is given one.
    pub fn new(config: &GymnasiumConfig, seed: u64) -> Result<GymnasiumEnv, String> {
        let kwargs_json = config.kwargs_json();
        python::bridge()?;
        exclusive(|py| -> Result<GymnasiumEnv, String> {
            let (env, Plan { obs, act }) = make(py, &config.id, &kwargs_json)?;
            let bridge = python::bridge()?
                .bind(py)
                .getattr("Bridge")
                .and_then(|class| {
                    class.call1((
                        env,
                        obs.kind.label(),
                        obs.n,
                        obs.start,
                        act.kind,
                        act.dtype.as_str(),
                        act.shape.clone(),
                        act.start,
                    ))
                })
                .map_err(|e| format!("`{}`: could not wrap the env: {e}", config.id))?;
            Ok(GymnasiumEnv {
                id: config.id.clone(),
                bridge: bridge.unbind(),
                obs,
                act,
                seed,
                seeded: false,
            })
        })
    }

    fn fail(&self, py: Python<'_>, call: &str, e: PyErr) -> rlrt_core::Error {
        rlrt_core::anyhow::anyhow!(
            "Gymnasium env `{}`: {call} raised {}",
            self.id,
            describe_error(py, &e)
        )
    }

    fn observation(&self, bytes: &Bound<'_, PyBytes>) -> rlrt_core::Result<Obs> {
        let bytes = bytes.as_bytes();
        let shape = self.obs.space.shape();
        let numel: usize = shape.iter().product();
        let size = if self.obs.kind == ObsKind::U8 { 1 } else { 4 };
        rlrt_core::anyhow::ensure!(
            bytes.len() == numel * size,
            "Gymnasium env `{}`: an observation has {} elements, its observation space {:?} has {numel}",
            self.id,
            bytes.len() / size,
            shape
        );
        Ok(match self.obs.kind {
            ObsKind::U8 => Obs::u8(shape, bytes.to_vec()),
            ObsKind::F32 | ObsKind::OneHot => Obs::f32(
                shape,
                bytes
                    .chunks_exact(4)
                    .map(|c| f32::from_ne_bytes([c[0], c[1], c[2], c[3]]))
                    .collect(),
            ),
        })
    }

    fn info(&self, json: &str) -> rlrt_core::Result<Info> {
        if json.is_empty() {
            return Ok(Info::new());
        }
        let mut info: Info = serde_json::from_str(json).map_err(|e| {
            rlrt_core::anyhow::anyhow!("Gymnasium env `{}`: unreadable info ({e})", self.id)
        })?;
        // `frames` means env frames per step to rlrt (ActionRepeat); keep the env's own apart.
        if let Some(v) = info.remove(rlrt_core::env::FRAMES_INFO_KEY) {
            info.insert("gymnasium_frames".into(), v);
        }
        Ok(info)
    }
}

impl Env for GymnasiumEnv {
    fn observation_space(&self) -> Space {
        self.obs.space.clone()
    }

    fn action_space(&self) -> Space {
        self.act.space.clone()
    }

    fn reset(&mut self, seed: Option<u64>) -> rlrt_core::Result<(Obs, Info)> {
        // Unseeded, Gymnasium would seed the first episode from the OS; rlrt's runs are seeded.
        let seed = seed.or((!self.seeded).then_some(self.seed));
        self.seeded = true;
        exclusive(|py| -> rlrt_core::Result<(Obs, Info)> {
            let out = self
                .bridge
                .bind(py)
                .call_method1("reset", (seed,))
                .map_err(|e| self.fail(py, "reset()", e))?;
            let (obs, info) = out
                .extract::<(Bound<'_, PyBytes>, String)>()
                .map_err(|e| self.fail(py, "reset()", e))?;
            Ok((self.observation(&obs)?, self.info(&info)?))
        })
    }

    fn step(&mut self, action: &Action) -> rlrt_core::Result<Step> {
        exclusive(|py| -> rlrt_core::Result<Step> {
            let bridge = self.bridge.bind(py);
            let out = match (action, &self.act.space) {
                (Action::Discrete(i), Space::Discrete(n)) => {
                    rlrt_core::anyhow::ensure!(
                        i < n,
                        "Gymnasium env `{}`: action {i} out of range 0..{n}",
                        self.id
                    );
                    bridge.call_method1("step", (*i,))
                }
                (Action::Continuous(v), Space::Box { .. }) => {
                    let numel = self.act.space.numel();
                    rlrt_core::anyhow::ensure!(
                        v.len() == numel,
                        "Gymnasium env `{}`: an action of {} values, the env takes {numel}",
                        self.id,
                        v.len()
                    );
                    bridge.call_method1("step", (v.clone(),))
                }
                (a, space) => rlrt_core::anyhow::bail!(
                    "Gymnasium env `{}`: action {a:?} does not fit its action space {space:?}",
                    self.id
                ),
            }
            .map_err(|e| self.fail(py, "step()", e))?;
            let (obs, reward, terminated, truncated, info) = out
                .extract::<(Bound<'_, PyBytes>, f64, bool, bool, String)>()
                .map_err(|e| self.fail(py, "step()", e))?;
            Ok(Step {
                obs: self.observation(&obs)?,
                reward,
                terminated,
                truncated,
                info: self.info(&info)?,
            })
        })
    }

    fn render(&mut self) -> rlrt_core::Result<Option<Obs>> {
        exclusive(|py| -> rlrt_core::Result<Option<Obs>> {
            let out = self
                .bridge
                .bind(py)
                .call_method0("render")
                .map_err(|e| self.fail(py, "render()", e))?;
            if out.is_none() {
                return Ok(None);
            }
            let (shape, bytes) = out
                .extract::<(Vec<usize>, Bound<'_, PyBytes>)>()
                .map_err(|e| self.fail(py, "render()", e))?;
            let bytes = bytes.as_bytes();
            rlrt_core::anyhow::ensure!(
                shape.iter().product::<usize>() == bytes.len(),
                "Gymnasium env `{}`: render() gave {} bytes for a {shape:?} frame",
                self.id,
                bytes.len()
            );
            Ok(Some(Obs::u8(&shape, bytes.to_vec())))
        })
    }
}

impl Drop for GymnasiumEnv {
    fn drop(&mut self) {
        exclusive(|py| {
            let _ = self.bridge.bind(py).call_method0("close");
        });
    }
}
