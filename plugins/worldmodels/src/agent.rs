//! The World Models agent: CMA-ES over linear controllers on `[z, h]`, one episode per rollout.
//!
//! The runner's training episodes are fitness evaluations. Generation `g` asks CMA-ES for
//! `population` candidates; candidate `k` plays episodes `k·rollouts … (k+1)·rollouts − 1` of the
//! generation (its fitness is the mean return, using the env's reward, never a shaped one), and when
//! the last candidate's last episode ends the fitness values are told (CMA-ES minimises, so it is
//! told `−fitness`) and one row goes to `generations.csv` in the stage directory:
//! `generation, episodes, env_steps, wall_time_s, best, mean, worst, sigma, best_ever`.
//!
//! Observations are latent vectors `z` (`Encode("vae")` in the view). The agent runs the MDN-RNN
//! itself: after choosing `a_t` from `[z_t, h_t]` it advances `h_{t+1} = LSTM([z_t, a_t], h_t)`.
//! `h` starts at zero in every episode ([`Agent::begin_episode`]).
//!
//! Greedy actions use the CMA-ES mean with a separate recurrent state, so they do not disturb
//! training; that state is reset by `begin_episode` and `begin_eval_episode`.
//!
//! The episodes of a generation do not depend on one another, so with `workers` above 1 the
//! agent hands them out as [`CandidatePlayer`]s ([`Agent::players`]): the runner plays them on
//! that many threads, each with its own env, and commits their returns in episode order. Episode
//! `i` is reset with the seed of index `i` and played by candidate `i / rollouts` however many
//! workers there are, so `generations.csv` and the CMA-ES state do not depend on the count.

use crate::cmaes::CmaEs;
use crate::controller::{Controller, Output};
use crate::lstm::LstmState;
use crate::rnn::MdnRnn;
use crate::WorldModelsConfig;
use anyhow::{ensure, Context};
use rlrt_core::metrics::MetricsTable;
use rlrt_core::{ActMode, Action, Agent, EpisodePlayer, Metrics, Obs, Space, Transition};
use rlrt_nn::Tensors;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Columns of `generations.csv`.
pub const GENERATION_COLUMNS: [&str; 9] = [
    "generation",
    "episodes",
    "env_steps",
    "wall_time_s",
    "best",
    "mean",
    "worst",
    "sigma",
    "best_ever",
];

/// The counters and per-episode state saved with a checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Progress {
    /// Episode index within the current generation.
    episode_in_generation: usize,
    /// Return sum per candidate in the current generation.
    return_sums: Vec<f64>,
    /// Return of the running episode so far.
    episode_return: f64,
    episodes: u64,
    env_steps: u64,
    wall_time_s: f64,
    best_ever: Option<f64>,
    h: Vec<f32>,
    c: Vec<f32>,
    greedy_h: Vec<f32>,
    greedy_c: Vec<f32>,
}

/// The World Models agent.
pub struct WorldModelsAgent {
    cfg: WorldModelsConfig,
    rnn: Arc<MdnRnn<f32>>,
    controller: Controller,
    es: CmaEs,
    /// The candidates of the current generation (empty between generations).
    population: Vec<Vec<f64>>,
    /// Parameters of the best candidate seen (by fitness).
    best_params: Vec<f64>,
    state: LstmState<f32>,
    greedy_state: LstmState<f32>,
    progress: Progress,
    generations: MetricsTable,
    started: Instant,
    wall_offset: f64,
    stage_dir: PathBuf,
    /// Threads that may play the generation's episodes at once.
    workers: usize,
}

impl WorldModelsAgent {
    /// An agent for `observation_space` (latent vectors) and `action_space`, driving `rnn`.
    pub fn new(
        cfg: &WorldModelsConfig,
        rnn: MdnRnn<f32>,
        observation_space: &Space,
        action_space: &Space,
        seed: u64,
        stage_dir: &Path,
    ) -> anyhow::Result<WorldModelsAgent> {
        ensure!(
            observation_space.shape() == [rnn.z_dim],
            "WorldModels: observations must be latent vectors of {} (put `Encode(\"{}\")` last in the view), got {observation_space:?}",
            rnn.z_dim,
            cfg.vae
        );
        let output = Output::for_space(action_space)?;
        let action_width = match output {
            Output::Argmax(n) => n,
            Output::CarRacing => 3,
        };
        ensure!(
            action_width == rnn.action_dim,
            "WorldModels: the MDN-RNN of stage `{}` was trained on {}-wide actions, this env's actions are {action_width} wide",
            cfg.rnn,
            rnn.action_dim
        );
        let controller = Controller {
            inputs: rnn.z_dim + rnn.hidden(),
            output,
        };
        let n = controller.num_params();
        let es = CmaEs::with_covariance(
            vec![0.0; n],
            cfg.sigma0,
            cfg.population,
            seed,
            cfg.covariance == crate::Covariance::Diagonal,
        )?;
        let hidden = rnn.hidden();
        tracing::info!(
            parameters = n,
            population = cfg.population,
            rollouts = cfg.rollouts,
            "World Models controller created"
        );
        Ok(WorldModelsAgent {
            cfg: cfg.clone(),
            controller,
            es,
            population: Vec::new(),
            best_params: vec![0.0; n],
            state: LstmState::zeros(hidden),
            greedy_state: LstmState::zeros(hidden),
            progress: Progress {
                episode_in_generation: 0,
                return_sums: vec![0.0; cfg.population],
                episode_return: 0.0,
                episodes: 0,
                env_steps: 0,
                wall_time_s: 0.0,
                best_ever: None,
                h: Vec::new(),
                c: Vec::new(),
                greedy_h: Vec::new(),
                greedy_c: Vec::new(),
            },
            generations: MetricsTable::open(
                &stage_dir.join("generations.csv"),
                &GENERATION_COLUMNS,
            )?,
            started: Instant::now(),
            wall_offset: 0.0,
            stage_dir: stage_dir.to_path_buf(),
            rnn: Arc::new(rnn),
            workers: cfg
                .workers
                .unwrap_or_else(rlrt_nn::threads::default_threads),
        })
    }

    /// Number of controller parameters.
    pub fn num_params(&self) -> usize {
        self.controller.num_params()
    }

    /// The CMA-ES optimiser.
    pub fn es(&self) -> &CmaEs {
        &self.es
    }

    /// The best candidate's parameters so far (zeros before the first generation ends).
    pub fn best_params(&self) -> &[f64] {
        &self.best_params
    }

    /// The candidate playing the current episode.
    fn candidate(&self) -> usize {
        self.progress.episode_in_generation / self.cfg.rollouts
    }

    fn act_with(&self, theta: &[f64], z: &[f32], state: &mut LstmState<f32>) -> Action {
        act_with(&self.controller, &self.rnn, theta, z, state)
    }

    /// Adds the return of the episode that just ended to its candidate's sum, and tells CMA-ES
    /// when it was the generation's last.
    fn end_episode(&mut self, episode_return: f64) -> anyhow::Result<()> {
        let k = self.candidate();
        self.progress.return_sums[k] += episode_return;
        self.progress.episode_return = 0.0;
        self.progress.episodes += 1;
        self.progress.episode_in_generation += 1;
        if self.progress.episode_in_generation == self.cfg.population * self.cfg.rollouts {
            self.finish_generation()?;
        }
        Ok(())
    }

    fn finish_generation(&mut self) -> anyhow::Result<()> {
        let r = self.cfg.rollouts as f64;
        let fitness: Vec<f64> = self.progress.return_sums.iter().map(|s| s / r).collect();
        let (best_k, best) =
            fitness
                .iter()
                .cloned()
                .enumerate()
                .fold(
                    (0, f64::NEG_INFINITY),
                    |a, (k, f)| if f > a.1 { (k, f) } else { a },
                );
        if self.progress.best_ever.is_none_or(|b| best > b) {
            self.progress.best_ever = Some(best);
            self.best_params = self.population[best_k].clone();
        }
        let told: Vec<f64> = fitness.iter().map(|f| -f).collect();
        let g = self.es.tell(&told)?;
        let worst = fitness.iter().cloned().fold(f64::INFINITY, f64::min);
        self.generations.append(&[
            g.generation.into(),
            self.progress.episodes.into(),
            self.progress.env_steps.into(),
            self.wall_time().into(),
            best.into(),
            (-g.mean).into(),
            worst.into(),
            g.sigma.into(),
            self.progress.best_ever.into(),
        ])?;
        tracing::info!(
            generation = g.generation,
            best,
            mean = -g.mean,
            sigma = g.sigma,
            "CMA-ES generation"
        );
        self.population.clear();
        self.progress.episode_in_generation = 0;
        self.progress.return_sums.iter_mut().for_each(|s| *s = 0.0);
        Ok(())
    }

    fn wall_time(&self) -> f64 {
        self.wall_offset + self.started.elapsed().as_secs_f64()
    }
}

/// The controller's action for `z` and the recurrent state, which then advances by one step.
fn act_with(
    controller: &Controller,
    rnn: &MdnRnn<f32>,
    theta: &[f64],
    z: &[f32],
    state: &mut LstmState<f32>,
) -> Action {
    let mut x = Vec::with_capacity(z.len() + state.h.len());
    x.extend_from_slice(z);
    x.extend_from_slice(&state.h);
    let action = controller.act(theta, &x);
    let encoded = Controller::encode_action(&action, rnn.action_dim);
    rnn.step(z, &encoded, state);
    action
}

/// The outcome keys of a [`CandidatePlayer`]: the episode's return and its decisions.
const OUTCOME_RETURN: &str = "return";
const OUTCOME_STEPS: &str = "env_steps";

/// One training episode of one candidate, played away from the agent: the candidate's
/// parameters, the MDN-RNN (shared) and a recurrent state of its own.
pub struct CandidatePlayer {
    controller: Controller,
    rnn: Arc<MdnRnn<f32>>,
    theta: Vec<f64>,
    state: LstmState<f32>,
    episode_return: f64,
    steps: u64,
}

impl EpisodePlayer for CandidatePlayer {
    fn begin(&mut self, _obs: &Obs) -> rlrt_core::Result<()> {
        self.state = LstmState::zeros(self.rnn.hidden());
        self.episode_return = 0.0;
        self.steps = 0;
        Ok(())
    }

    fn act(&mut self, obs: &Obs) -> rlrt_core::Result<Action> {
        let z = latent(obs)?;
        Ok(act_with(
            &self.controller,
            &self.rnn,
            &self.theta,
            z,
            &mut self.state,
        ))
    }

    fn observe(&mut self, t: &Transition<'_>) -> rlrt_core::Result<()> {
        self.episode_return += t.reward;
        self.steps += 1;
        Ok(())
    }

    fn outcome(&self) -> rlrt_core::Result<Metrics> {
        Ok(Metrics::from([
            (OUTCOME_RETURN.to_string(), self.episode_return),
            (OUTCOME_STEPS.to_string(), self.steps as f64),
        ]))
    }
}

fn latent(obs: &Obs) -> anyhow::Result<&[f32]> {
    obs.as_f32()
        .context("WorldModels: observations must be f32 latent vectors (Encode(\"vae\"))")
}

impl Agent for WorldModelsAgent {
    fn begin_episode(&mut self, _obs: &Obs) -> rlrt_core::Result<()> {
        if self.population.is_empty() {
            self.population = self.es.ask();
        }
        self.state = LstmState::zeros(self.rnn.hidden());
        self.greedy_state = LstmState::zeros(self.rnn.hidden());
        self.progress.episode_return = 0.0;
        Ok(())
    }

    fn begin_eval_episode(&mut self, _obs: &Obs) -> rlrt_core::Result<()> {
        self.greedy_state = LstmState::zeros(self.rnn.hidden());
        Ok(())
    }

    fn act(&mut self, obs: &Obs, mode: ActMode) -> rlrt_core::Result<Action> {
        let z = latent(obs)?;
        match mode {
            ActMode::Explore => {
                ensure!(
                    !self.population.is_empty(),
                    "WorldModels: act before begin_episode"
                );
                let mut state = std::mem::replace(&mut self.state, LstmState::zeros(0));
                let theta = &self.population[self.candidate()];
                let a = self.act_with(theta, z, &mut state);
                self.state = state;
                Ok(a)
            }
            ActMode::Greedy => {
                let mut state = std::mem::replace(&mut self.greedy_state, LstmState::zeros(0));
                let a = self.act_with(self.es.mean(), z, &mut state);
                self.greedy_state = state;
                Ok(a)
            }
        }
    }

    fn observe(&mut self, t: &Transition<'_>) -> rlrt_core::Result<()> {
        self.progress.episode_return += t.reward;
        self.progress.env_steps += 1;
        if t.terminated || t.truncated {
            self.end_episode(self.progress.episode_return)?;
        }
        Ok(())
    }

    fn workers(&self) -> usize {
        self.workers
    }

    fn players(&mut self, max: usize) -> rlrt_core::Result<Vec<Box<dyn EpisodePlayer>>> {
        if self.workers <= 1 || max == 0 {
            return Ok(Vec::new());
        }
        if self.population.is_empty() {
            self.population = self.es.ask();
        }
        let first = self.progress.episode_in_generation;
        let last = (self.cfg.population * self.cfg.rollouts).min(first.saturating_add(max));
        Ok((first..last)
            .map(|e| {
                Box::new(CandidatePlayer {
                    controller: self.controller,
                    rnn: self.rnn.clone(),
                    theta: self.population[e / self.cfg.rollouts].clone(),
                    state: LstmState::zeros(0),
                    episode_return: 0.0,
                    steps: 0,
                }) as Box<dyn EpisodePlayer>
            })
            .collect())
    }

    fn commit_played(&mut self, outcome: &Metrics) -> rlrt_core::Result<()> {
        let (Some(&ret), Some(&steps)) = (outcome.get(OUTCOME_RETURN), outcome.get(OUTCOME_STEPS))
        else {
            anyhow::bail!("WorldModels: an episode outcome without `{OUTCOME_RETURN}` and `{OUTCOME_STEPS}`: {outcome:?}");
        };
        ensure!(
            !self.population.is_empty(),
            "WorldModels: an episode committed before its generation's candidates were handed out"
        );
        // What `begin_episode` and the episode's transitions would have left.
        self.state = LstmState::zeros(self.rnn.hidden());
        self.greedy_state = LstmState::zeros(self.rnn.hidden());
        self.progress.env_steps += steps as u64;
        self.end_episode(ret)
    }

    fn learn(&mut self) -> rlrt_core::Result<Option<Metrics>> {
        Ok(None)
    }

    fn state_metrics(&self) -> Metrics {
        let mut m = Metrics::new();
        m.insert("generation".into(), self.es.generation() as f64);
        m.insert("sigma".into(), self.es.sigma());
        m.insert("candidate".into(), self.candidate() as f64);
        m
    }

    fn save(&self, dir: &Path) -> rlrt_core::Result<()> {
        self.es.save(dir)?;
        let mut p = self.progress.clone();
        p.wall_time_s = self.wall_time();
        p.h = self.state.h.clone();
        p.c = self.state.c.clone();
        p.greedy_h = self.greedy_state.h.clone();
        p.greedy_c = self.greedy_state.c.clone();
        std::fs::write(dir.join("progress.json"), serde_json::to_vec_pretty(&p)?)?;
        let mut arrays = Tensors::<f64>::new();
        let n = self.best_params.len();
        arrays.insert(
            "population",
            &[self.population.len(), n],
            self.population.concat(),
        );
        arrays.insert("best", &[n], self.best_params.clone());
        arrays.save(dir.join("controller.safetensors"))?;
        Ok(())
    }

    fn load(&mut self, dir: &Path) -> rlrt_core::Result<()> {
        let es = CmaEs::load(dir)?;
        ensure!(
            es.dim() == self.controller.num_params() && es.population() == self.cfg.population,
            "{}: the checkpoint's CMA-ES has {} parameters and population {}, this config {} and {}",
            dir.display(),
            es.dim(),
            es.population(),
            self.controller.num_params(),
            self.cfg.population
        );
        let path = dir.join("progress.json");
        let p: Progress = serde_json::from_slice(&std::fs::read(&path)?)
            .with_context(|| format!("{} is damaged", path.display()))?;
        let path = dir.join("controller.safetensors");
        let mut arrays = Tensors::<f64>::load(&path)?;
        let n = es.dim();
        let rows = match arrays.shape("population") {
            Some(&[rows, _]) => rows,
            _ => anyhow::bail!(
                "{}: no population array of shape [rows, {n}]",
                path.display()
            ),
        };
        let mismatch = || format!("{} does not match the CMA-ES state", path.display());
        self.population = arrays
            .take("population", &[rows, n])
            .with_context(mismatch)?
            .chunks(n.max(1))
            .map(<[f64]>::to_vec)
            .collect();
        self.best_params = arrays.take("best", &[n]).with_context(mismatch)?;
        let hidden = self.rnn.hidden();
        let restore = |h: &[f32], c: &[f32]| {
            if h.len() == hidden && c.len() == hidden {
                LstmState {
                    h: h.to_vec(),
                    c: c.to_vec(),
                }
            } else {
                LstmState::zeros(hidden)
            }
        };
        self.state = restore(&p.h, &p.c);
        self.greedy_state = restore(&p.greedy_h, &p.greedy_c);
        // The runner has cut the table back to the checkpoint's rows before the agent was built.
        self.generations =
            MetricsTable::open(&self.stage_dir.join("generations.csv"), &GENERATION_COLUMNS)?;
        self.wall_offset = p.wall_time_s;
        self.started = Instant::now();
        self.es = es;
        self.progress = p;
        Ok(())
    }
}
