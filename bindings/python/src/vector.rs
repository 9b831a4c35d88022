//! `_rlrt.VecEnv`: n envs stepped together on a pool of Rust threads, with the GIL released.
//!
//! Every step allocates one batch buffer `[n, *obs_shape]`; each env copies its observation into
//! its own row from the thread that stepped it, and the buffer becomes the NumPy array Python
//! gets (no further copy). Autoreset follows one of Gymnasium 1.x's two modes ([`Autoreset`]):
//!
//! - next-step (the default): an env whose episode ended on the previous step is reset by this
//!   step instead of stepped (its action is ignored; reward 0, not terminated, not truncated, the
//!   reset's observation and info);
//! - same-step: an env whose episode ends on this step is reset by it, on its own thread; the
//!   step's reward and flags stand, its row holds the reset's observation, the top-level infos are
//!   the reset's, and the episode's last observation and info go to `infos["final_obs"]` (an
//!   object array, `None` for envs that did not end) and `infos["final_info"]` (vector infos),
//!   with the masks `_final_obs` and `_final_info` of the envs that ended.

use crate::{convert, py_err, RlrtError};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use rlrt_core::{Action, DType, Env, Info, Obs, Space};
use std::path::PathBuf;
use std::sync::Mutex;

/// An element type of observations.
trait Elem: numpy::Element + Copy + Default + Send + Sync {
    /// The elements of `obs`, when they are of this type.
    fn of(obs: &Obs) -> Option<&[Self]>;
}

impl Elem for u8 {
    fn of(obs: &Obs) -> Option<&[u8]> {
        obs.as_u8()
    }
}

impl Elem for f32 {
    fn of(obs: &Obs) -> Option<&[f32]> {
        obs.as_f32()
    }
}

/// When an env whose episode ended is reset: Gymnasium's `AutoresetMode`, less `DISABLED`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Autoreset {
    /// By the next step (Gymnasium's `NEXT_STEP`, its default).
    NextStep,
    /// By the step that ended it (Gymnasium's `SAME_STEP`).
    SameStep,
}

impl Autoreset {
    /// The mode named by a Gymnasium `AutoresetMode` value (`"NextStep"` or `"SameStep"`).
    fn parse(s: &str) -> PyResult<Self> {
        match s {
            "NextStep" => Ok(Autoreset::NextStep),
            "SameStep" => Ok(Autoreset::SameStep),
            _ => Err(RlrtError::new_err(format!(
                "autoreset mode {s:?}: rlrt.vector has AutoresetMode.NEXT_STEP (\"NextStep\") \
                 and AutoresetMode.SAME_STEP (\"SameStep\")"
            ))),
        }
    }
}

/// One env and whether its episode ended on the last step (so a next-step autoreset resets it).
struct Slot {
    env: Box<dyn Env>,
    autoreset: bool,
}

/// What one env's reset or step gave, besides its observation.
struct Outcome {
    reward: f64,
    terminated: bool,
    truncated: bool,
    info: Info,
    /// The last observation and info of an episode that a same-step autoreset ended.
    last: Option<(Obs, Info)>,
}

/// A call applied to every env.
enum Op<'a> {
    /// Reset env i with `seeds[i]`.
    Reset(&'a [Option<u64>]),
    /// Step env i with `actions[i]`, autoresetting in the given mode.
    Step(&'a [Action], Autoreset),
}

/// Resets or steps `slot` (env number `i`) and writes its observation into `row`.
fn apply_one<T: Elem>(
    i: usize,
    slot: &mut Slot,
    op: &Op<'_>,
    row: &mut [T],
) -> anyhow::Result<Outcome> {
    let reset = |slot: &mut Slot, seed| -> anyhow::Result<(Obs, Outcome)> {
        slot.autoreset = false;
        let (obs, info) = slot.env.reset(seed)?;
        let outcome = Outcome {
            reward: 0.0,
            terminated: false,
            truncated: false,
            info,
            last: None,
        };
        Ok((obs, outcome))
    };
    let (obs, outcome) = match op {
        Op::Reset(seeds) => reset(slot, seeds[i])?,
        Op::Step(_, Autoreset::NextStep) if slot.autoreset => reset(slot, None)?,
        Op::Step(actions, mode) => {
            let step = slot.env.step(&actions[i])?;
            let ended = step.terminated || step.truncated;
            slot.autoreset = ended;
            let (obs, info, last) = if ended && *mode == Autoreset::SameStep {
                let (obs, reset) = reset(slot, None)?;
                (obs, reset.info, Some((step.obs, step.info)))
            } else {
                (step.obs, step.info, None)
            };
            let outcome = Outcome {
                reward: step.reward,
                terminated: step.terminated,
                truncated: step.truncated,
                info,
                last,
            };
            (obs, outcome)
        }
    };
    let src = T::of(&obs)
        .filter(|s| s.len() == row.len())
        .ok_or_else(|| {
            anyhow::anyhow!(
                "returned a {:?} observation of shape {:?}; its space holds {} elements",
                obs.dtype(),
                obs.shape,
                row.len()
            )
        })?;
    row.copy_from_slice(src);
    Ok(outcome)
}

/// Applies `op` to every env, on `pool` when there is one, writing observations into one buffer.
fn apply<T: Elem>(
    slots: &mut [Slot],
    op: &Op<'_>,
    numel: usize,
    pool: Option<&rayon::ThreadPool>,
) -> (Vec<T>, Vec<anyhow::Result<Outcome>>) {
    let n = slots.len();
    let mut buf = vec![T::default(); n * numel];
    let mut out: Vec<Option<anyhow::Result<Outcome>>> = (0..n).map(|_| None).collect();
    let work = |(i, ((slot, row), o)): (usize, ((&mut Slot, &mut [T]), &mut Option<_>))| {
        *o = Some(apply_one(i, slot, op, row));
    };
    match pool {
        Some(pool) => pool.install(|| {
            slots
                .par_iter_mut()
                .zip(buf.par_chunks_mut(numel))
                .zip(out.par_iter_mut())
                .enumerate()
                .for_each(work)
        }),
        None => slots
            .iter_mut()
            .zip(buf.chunks_mut(numel))
            .zip(out.iter_mut())
            .enumerate()
            .for_each(work),
    }
    let out = out
        .into_iter()
        .map(|o| o.expect("every env was applied"))
        .collect();
    (buf, out)
}

/// The envs and the pool that steps them.
struct Inner {
    slots: Vec<Slot>,
    pool: Option<rayon::ThreadPool>,
}

/// n envs of one spec. Python sees `reset(seeds) -> (obs, infos)` and `step(actions) -> (obs,
/// rewards, terminated, truncated, infos)` with batched NumPy arrays and Gymnasium's vector
/// `infos`; `rlrt.RlrtVectorEnv` makes it a `gymnasium.vector.VectorEnv`.
#[pyclass(name = "VecEnv", module = "rlrt._rlrt")]
pub struct PyVecEnv {
    inner: Mutex<Inner>,
    autoreset: Autoreset,
    observation_space: Space,
    action_space: Space,
    resolved: String,
    threads: usize,
    n: usize,
}

type StepResult<'py> = (
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Bound<'py, PyDict>,
);

impl PyVecEnv {
    /// Applies `op` with the GIL released and converts the results.
    fn run<'py>(&self, py: Python<'py>, op: Op<'_>) -> PyResult<StepResult<'py>> {
        let mut guard = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        let inner: &mut Inner = &mut guard;
        let numel = self.observation_space.numel();
        let n = inner.slots.len();
        let mut shape = vec![n];
        shape.extend_from_slice(self.observation_space.shape());
        let dtype = match &self.observation_space {
            Space::Box { dtype, .. } => *dtype,
            Space::Discrete(_) => {
                return Err(RlrtError::new_err(
                    "rlrt.vector needs a Box observation space; this env's is Discrete",
                ))
            }
        };
        let op = &op;
        let (obs, outcomes) = match dtype {
            DType::U8 => {
                let (buf, out) =
                    py.detach(|| apply::<u8>(&mut inner.slots, op, numel, inner.pool.as_ref()));
                (PyArray1::from_vec(py, buf).reshape(shape)?.into_any(), out)
            }
            DType::F32 => {
                let (buf, out) =
                    py.detach(|| apply::<f32>(&mut inner.slots, op, numel, inner.pool.as_ref()));
                (PyArray1::from_vec(py, buf).reshape(shape)?.into_any(), out)
            }
        };
        let mut done = Vec::with_capacity(n);
        for (i, o) in outcomes.into_iter().enumerate() {
            done.push(o.map_err(|e| py_err(e.context(format!("env {i} of {n}"))))?);
        }
        let rewards = PyArray1::from_iter(py, done.iter().map(|o| o.reward));
        let terminated = PyArray1::from_iter(py, done.iter().map(|o| o.terminated));
        let truncated = PyArray1::from_iter(py, done.iter().map(|o| o.truncated));
        let infos: Vec<&Info> = done.iter().map(|o| &o.info).collect();
        let infos = convert::vector_info(py, &infos)?;
        if done.iter().any(|o| o.last.is_some()) {
            final_infos(py, &mut done, &infos)?;
        }
        Ok((
            obs,
            rewards.into_any(),
            terminated.into_any(),
            truncated.into_any(),
            infos,
        ))
    }
}

/// Adds the last observations and infos of the episodes a same-step autoreset ended to `infos`,
/// as Gymnasium's `SyncVectorEnv` does: `final_obs`, an object array of n entries (the
/// observation, or `None` for an env that did not end); `final_info`, those envs' infos in the
/// vector layout; and the masks `_final_obs`, `_final_info` of the envs that ended.
fn final_infos(py: Python<'_>, done: &mut [Outcome], infos: &Bound<'_, PyDict>) -> PyResult<()> {
    let n = done.len();
    let mask: Vec<bool> = done.iter().map(|o| o.last.is_some()).collect();
    let mut last_obs: Vec<Py<PyAny>> = Vec::with_capacity(n);
    let mut last_infos: Vec<Info> = Vec::with_capacity(n);
    for o in done.iter_mut() {
        match o.last.take() {
            Some((obs, info)) => {
                last_obs.push(convert::obs(py, obs)?.unbind());
                last_infos.push(info);
            }
            None => {
                last_obs.push(py.None());
                last_infos.push(Info::new());
            }
        }
    }
    let last_infos: Vec<&Info> = last_infos.iter().collect();
    infos.set_item("final_obs", PyArray1::from_vec(py, last_obs))?;
    infos.set_item("_final_obs", PyArray1::from_slice(py, &mask))?;
    infos.set_item("final_info", convert::vector_info(py, &last_infos)?)?;
    infos.set_item("_final_info", PyArray1::from_vec(py, mask))?;
    Ok(())
}

#[pymethods]
impl PyVecEnv {
    /// `VecEnv(spec, n, threads=0, seed=0, wrappers=None, package_dirs=[],
    /// autoreset="NextStep")`: n envs, env i built with seed `seed + i`, stepped on `threads`
    /// threads (0: one per core, at most n), autoreset in the mode a Gymnasium `AutoresetMode`
    /// value names (`"NextStep"` or `"SameStep"`).
    #[new]
    #[pyo3(signature = (spec, n, threads = 0, seed = 0, wrappers = None, package_dirs = Vec::new(), autoreset = "NextStep"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        spec: &str,
        n: usize,
        threads: usize,
        seed: u64,
        wrappers: Option<&str>,
        package_dirs: Vec<PathBuf>,
        autoreset: &str,
    ) -> PyResult<Self> {
        let autoreset = Autoreset::parse(autoreset)?;
        if n == 0 {
            return Err(RlrtError::new_err("n must be at least 1"));
        }
        let threads = match threads {
            0 => std::thread::available_parallelism().map_or(1, |c| c.get()),
            t => t,
        }
        .min(n);
        let built = py.detach(|| {
            let mut slots = Vec::with_capacity(n);
            let mut resolved = String::new();
            for i in 0..n {
                let (env, r) =
                    crate::env::build(spec, seed.wrapping_add(i as u64), wrappers, &package_dirs)?;
                resolved = r;
                slots.push(Slot {
                    env,
                    autoreset: false,
                });
            }
            let pool = match threads {
                1 => None,
                t => Some(
                    rayon::ThreadPoolBuilder::new()
                        .num_threads(t)
                        .thread_name(|i| format!("rlrt-vector-{i}"))
                        .build()?,
                ),
            };
            anyhow::Ok((slots, pool, resolved))
        });
        let (slots, pool, resolved) = built.map_err(py_err)?;
        let first = &slots[0].env;
        Ok(PyVecEnv {
            observation_space: first.observation_space(),
            action_space: first.action_space(),
            inner: Mutex::new(Inner { slots, pool }),
            autoreset,
            resolved,
            threads,
            n,
        })
    }

    /// The env's component string with every default filled in.
    #[getter]
    fn resolved(&self) -> &str {
        &self.resolved
    }

    /// The number of threads stepping the envs.
    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }

    /// One env's observation space as a dict.
    fn observation_space<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        convert::space(py, &self.observation_space)
    }

    /// One env's action space as a dict.
    fn action_space<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        convert::space(py, &self.action_space)
    }

    /// Resets every env, env i with `seeds[i]`; returns `(obs, rewards, terminated, truncated,
    /// infos)` like `step` (rewards 0, flags false).
    fn reset<'py>(&self, py: Python<'py>, seeds: Vec<Option<u64>>) -> PyResult<StepResult<'py>> {
        let n = self.n;
        if seeds.len() != n {
            return Err(RlrtError::new_err(format!(
                "{} seeds for {n} envs: give one seed (or None) per env",
                seeds.len()
            )));
        }
        self.run(py, Op::Reset(&seeds))
    }

    /// Steps every env, autoresetting in this VecEnv's mode (see the module docs).
    fn step<'py>(&self, py: Python<'py>, actions: &Bound<'py, PyAny>) -> PyResult<StepResult<'py>> {
        let n = self.n;
        let actions = convert::actions(actions, &self.action_space, n)?;
        self.run(py, Op::Step(&actions, self.autoreset))
    }

    /// The autoreset mode as a Gymnasium `AutoresetMode` value: `"NextStep"` or `"SameStep"`.
    #[getter]
    fn autoreset(&self) -> &'static str {
        match self.autoreset {
            Autoreset::NextStep => "NextStep",
            Autoreset::SameStep => "SameStep",
        }
    }
}
