//! The `nn` benchmark: DQN train step (B = 128), DQN batch-1 forward, VAE train step (B = 128),
//! and peak memory, each followed by the same workload in PyTorch when `python3` (or the
//! interpreter `RLRT_BENCH_PYTHON` names) has `torch` (the script is
//! `framework/cli/bench/torch_bench.py`, embedded here). `rlrt bench nn` runs it and prints each
//! [`Measurement`] as a JSON line.
//!
//! PyTorch runs each workload in its default f32 layout and with `channels_last` (and, on a CPU
//! with AMX or AVX512-BF16, with bf16 autocast and `channels_last`); the headline record's
//! reference is the fastest f32 configuration, and every configuration also gets a record of its
//! own (`<workload>_ms_vs_torch_<config>`), so the slower ones stay visible.
//!
//! Workloads: [`DqnLearner::update`] — the function the `Dqn` agent calls for every learning
//! step — with its default hyper-parameters on the Nature CNN (`4 × 96 × 96`, 20 actions): online
//! forward + backward on `s`, target forward on `s'`, Huber loss on the chosen actions, gradient
//! clipping at norm 10, Adam, soft update τ = 0.01; the agent's greedy action for one observation
//! ([`QNetwork::q_values`] and [`argmax`]); the World Models VAE with latent 128 on
//! `3 × 64 × 64` (loss Σ(x̂ − x)² + KL, Adam).
//!
//! Where the products of [`Precision::Bf16`] run on AVX512-BF16 ([`isa_for`]), the
//! two train steps are also measured with `precision: Bf16` in the same rounds, as
//! `<workload>_bf16_ms` records whose reference is PyTorch's bf16 autocast + `channels_last`.
//! Elsewhere one line on stderr says why those records are missing (an emulated bf16 step
//! measures the emulator, not bf16 hardware).

use std::process::Command;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use rlrt_nn::bf16::{isa_for, Isa, Precision};
use rlrt_nn::dqn::{DqnBatch, DqnLearner, UpdateConfig};
use rlrt_nn::nets::{argmax, standard_normal, QNetSpec, QNetwork, Vae};
use rlrt_nn::optim::{Adam, AdamConfig};
use rlrt_nn::threads;

/// The benchmark group name.
pub const GROUP: &str = "nn";

const TORCH_SCRIPT: &str = include_str!("../../bench/torch_bench.py");

/// One measured quantity (`rlrt bench` prints it as `{"bench": "nn", "metric", "value", "unit",
/// "reference", "ratio", "note"}`).
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// What was measured, e.g. `dqn_train_step_b128_ms`.
    pub metric: String,
    /// The measured value.
    pub value: f64,
    /// Unit of `value` and `reference`.
    pub unit: &'static str,
    /// The same workload in PyTorch, measured in the same run, when available.
    pub reference: Option<f64>,
    /// Threads, rounds, what was measured and what the reference was (or why there is none).
    pub note: String,
}

/// How to run the benchmark.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchOptions {
    /// Worker threads (for Rust and PyTorch alike).
    pub threads: usize,
    /// Timed iterations of each train step (the batch-1 forward runs 20× as many).
    pub iters: usize,
    /// Run the PyTorch reference when available.
    pub torch: bool,
    /// Rounds of (Rust, then PyTorch) per workload; each side reports its best round median,
    /// which makes the comparison robust to other load on the machine.
    pub rounds: usize,
}

impl Default for BenchOptions {
    fn default() -> BenchOptions {
        BenchOptions {
            threads: threads::default_threads(),
            iters: 15,
            torch: true,
            rounds: 3,
        }
    }
}

/// Runs the benchmark with the default options.
pub fn run() -> anyhow::Result<Vec<Measurement>> {
    run_with(&BenchOptions::default())
}

fn median_ms(mut step: impl FnMut(), iters: usize, warmup: usize) -> f64 {
    for _ in 0..warmup {
        step();
    }
    let mut times: Vec<f64> = (0..iters.max(1))
        .map(|_| {
            let t = Instant::now();
            step();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// Resets the peak resident set size of this process (Linux); false when unsupported.
fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// Peak resident set size since the last reset, in MB (Linux).
fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// The Python interpreter that runs the PyTorch reference: `RLRT_BENCH_PYTHON`, else `python3`.
fn python() -> String {
    std::env::var("RLRT_BENCH_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// The PyTorch reference: version string, or why there is none.
fn torch_version() -> Result<String, String> {
    let py = python();
    let out = Command::new(&py)
        .args(["-c", "import torch; print(torch.__version__)"])
        .output()
        .map_err(|e| format!("no {py}: {e} (RLRT_BENCH_PYTHON names another interpreter)"))?;
    if !out.status.success() {
        return Err(format!(
            "{py} has no torch (RLRT_BENCH_PYTHON names another interpreter)"
        ));
    }
    Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// How PyTorch runs a workload (`torch_bench.py`'s CONFIG).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum TorchConfig {
    /// f32, NCHW tensors: PyTorch's default.
    F32,
    /// f32, networks and inputs in `torch.channels_last` memory format.
    F32ChannelsLast,
    /// `torch.autocast` to bf16 around the forward passes, channels-last.
    Bf16AutocastChannelsLast,
}

impl TorchConfig {
    /// The script's name for it.
    fn name(self) -> &'static str {
        match self {
            TorchConfig::F32 => "f32",
            TorchConfig::F32ChannelsLast => "f32_channels_last",
            TorchConfig::Bf16AutocastChannelsLast => "bf16_autocast_channels_last",
        }
    }
}

/// The PyTorch configurations worth measuring on this CPU: both f32 layouts always; bf16
/// autocast only where the CPU has bf16 matrix instructions (elsewhere PyTorch emulates bf16,
/// many times slower than f32, so it is no one's fastest configuration).
fn torch_configs() -> (Vec<TorchConfig>, Option<&'static str>) {
    let flags = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let has_bf16 = flags
        .split_whitespace()
        .any(|f| f == "amx_bf16" || f == "avx512_bf16");
    let mut configs = vec![TorchConfig::F32, TorchConfig::F32ChannelsLast];
    if has_bf16 {
        configs.push(TorchConfig::Bf16AutocastChannelsLast);
        (configs, None)
    } else {
        (
            configs,
            Some("bf16 autocast not measured: this CPU has neither amx_bf16 nor avx512_bf16"),
        )
    }
}

/// Runs one workload in PyTorch: (median ms, peak RSS MB).
fn torch_run(
    workload: &str,
    threads: usize,
    iters: usize,
    config: TorchConfig,
) -> anyhow::Result<(f64, f64)> {
    let script =
        std::env::temp_dir().join(format!("rlrt_nn_torch_bench_{}.py", std::process::id()));
    std::fs::write(&script, TORCH_SCRIPT)?;
    let out = Command::new(python())
        .arg(&script)
        .args([
            workload,
            &threads.to_string(),
            &iters.to_string(),
            config.name(),
        ])
        .output();
    let _ = std::fs::remove_file(&script);
    let out = out?;
    anyhow::ensure!(
        out.status.success(),
        "torch_bench.py {workload} {} failed: {}",
        config.name(),
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout.lines().last().unwrap_or_default();
    let v: serde_json::Value = serde_json::from_str(line)?;
    let get = |k: &str| {
        v[k].as_f64()
            .ok_or_else(|| anyhow::anyhow!("torch_bench.py printed no {k}"))
    };
    Ok((get("ms")?, get("peak_rss_mb")?))
}

fn dqn_batch(obs_len: usize, n: usize, n_actions: usize, rng: &mut ChaCha8Rng) -> DqnBatch {
    DqnBatch {
        obs: (0..n * obs_len).map(|_| rng.gen::<f32>()).collect(),
        actions: (0..n).map(|_| rng.gen_range(0..n_actions)).collect(),
        rewards: (0..n).map(|_| rng.gen::<f32>()).collect(),
        next_obs: (0..n * obs_len).map(|_| rng.gen::<f32>()).collect(),
        terminated: (0..n).map(|i| i % 5 == 0).collect(),
    }
}

/// One measured workload: (median ms, peak RSS MB if measurable).
struct Measured {
    ms: f64,
    peak_mb: Option<f64>,
}

fn bench_dqn_train(iters: usize) -> anyhow::Result<Measured> {
    bench_dqn_train_in(iters, Precision::F32)
}

fn bench_dqn_train_bf16(iters: usize) -> anyhow::Result<Measured> {
    bench_dqn_train_in(iters, Precision::Bf16)
}

fn bench_dqn_train_in(iters: usize, precision: Precision) -> anyhow::Result<Measured> {
    let spec = QNetSpec::nature_cnn(20);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let reset = reset_peak_rss();
    let cfg = UpdateConfig {
        precision,
        ..UpdateConfig::default()
    };
    let mut learner = DqnLearner::new(&spec, cfg, 0)?;
    let batch = dqn_batch(learner.online().obs_len(), 128, 20, &mut rng);
    let warmup = 3;
    let mut times = Vec::with_capacity(iters);
    for i in 0..warmup + iters.max(1) {
        // The batch is copied outside the timed region (a replay buffer builds a fresh one).
        let b = batch.clone();
        let t = Instant::now();
        learner.update(b)?;
        if i >= warmup {
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    times.sort_by(f64::total_cmp);
    Ok(Measured {
        ms: times[times.len() / 2],
        peak_mb: reset.then(peak_rss_mb).flatten(),
    })
}

fn bench_dqn_forward(iters: usize) -> anyhow::Result<Measured> {
    let q = QNetwork::new(&QNetSpec::nature_cnn(20), 0)?;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let obs: Vec<f32> = (0..q.obs_len()).map(|_| rng.gen()).collect();
    let mut sink = 0;
    let ms = median_ms(|| sink += argmax(&q.q_values(&obs)), iters, 20);
    std::hint::black_box(sink);
    Ok(Measured { ms, peak_mb: None })
}

fn bench_vae_train(iters: usize) -> anyhow::Result<Measured> {
    bench_vae_train_in(iters, Precision::F32)
}

fn bench_vae_train_bf16(iters: usize) -> anyhow::Result<Measured> {
    bench_vae_train_in(iters, Precision::Bf16)
}

fn bench_vae_train_in(iters: usize, precision: Precision) -> anyhow::Result<Measured> {
    let reset = reset_peak_rss();
    let mut vae = Vae::new(128, 0)?;
    vae.set_precision(precision)?;
    let mut adam = Adam::new(AdamConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let n = 128;
    let images: Vec<f32> = (0..n * vae.image_len()).map(|_| rng.gen()).collect();
    let eps = standard_normal(n * vae.latent(), &mut rng);
    let ms = median_ms(
        || {
            vae.train_step(&mut adam, images.clone(), eps.clone(), 1.0);
        },
        iters,
        2,
    );
    Ok(Measured {
        ms,
        peak_mb: reset.then(peak_rss_mb).flatten(),
    })
}

/// A workload's timing function: one measurement of `iters` timed iterations.
type WorkloadFn = fn(usize) -> anyhow::Result<Measured>;

/// One workload of the benchmark.
struct Workload {
    /// The records' metric prefix, also `torch_bench.py`'s workload name.
    name: &'static str,
    /// Measures it in f32.
    run: WorkloadFn,
    /// Measures it with `precision: Bf16`, for the workloads that have that setting.
    bf16: Option<WorkloadFn>,
    /// Timed iterations per round.
    iters: usize,
    /// What is measured, the opening of every note (empty or ending in `"; "`).
    what: &'static str,
}

/// The three workloads, `iters` timed iterations for each train step.
fn workloads(iters: usize) -> [Workload; 3] {
    [
        Workload {
            name: "dqn_train_step_b128",
            run: bench_dqn_train,
            bf16: Some(bench_dqn_train_bf16),
            iters,
            what:
                "DqnLearner::update, the Dqn agent's own learning step, default hyper-parameters; ",
        },
        Workload {
            name: "dqn_forward_b1",
            run: bench_dqn_forward,
            bf16: None,
            iters: iters * 20,
            what: "the Dqn agent's greedy action (QNetwork::q_values, argmax); ",
        },
        Workload {
            name: "vae_train_step_b128",
            run: bench_vae_train,
            bf16: Some(bench_vae_train_bf16),
            iters,
            what: "",
        },
    ]
}

/// The PyTorch side of the benchmark.
struct Torch {
    /// PyTorch's version, or why there is no reference.
    version: Result<String, String>,
    /// The configurations measured on this CPU.
    configs: Vec<TorchConfig>,
    /// Why bf16 autocast is not among them, where it is not.
    bf16_note: Option<&'static str>,
}

/// A PyTorch configuration's best round: (median ms, peak RSS MB), or why there is none.
type TorchBest = Result<(f64, f64), String>;

impl Torch {
    /// The reference `opts` ask for, on this CPU.
    fn detect(opts: &BenchOptions) -> Torch {
        let version = if opts.torch {
            torch_version()
        } else {
            Err("PyTorch reference disabled".into())
        };
        let (configs, bf16_note) = torch_configs();
        Torch {
            version,
            configs,
            bf16_note,
        }
    }

    /// Runs one round of workload `name` in every configuration, keeping in `best` (one entry
    /// per configuration) the faster time and the larger peak memory.
    fn run_round(&self, name: &str, threads: usize, iters: usize, best: &mut [TorchBest]) {
        for (best, &config) in best.iter_mut().zip(&self.configs) {
            if let Err(why) = &self.version {
                *best = Err(why.clone());
                continue;
            }
            *best = match (torch_run(name, threads, iters, config), &*best) {
                (Ok((ms, mb)), Ok((best_ms, best_mb))) => Ok((ms.min(*best_ms), mb.max(*best_mb))),
                (Ok(r), Err(_)) => Ok(r),
                (Err(e), _) => Err(format!("PyTorch run failed: {e}")),
            };
        }
    }

    /// The reference of the f32 records: PyTorch's fastest f32 configuration and its best
    /// round.
    fn fastest_f32(&self, best: &[TorchBest]) -> Option<(TorchConfig, (f64, f64))> {
        self.configs
            .iter()
            .zip(best)
            .filter(|(c, _)| matches!(c, TorchConfig::F32 | TorchConfig::F32ChannelsLast))
            .filter_map(|(c, r)| r.as_ref().ok().map(|r| (*c, *r)))
            .min_by(|a, b| a.1 .0.total_cmp(&b.1 .0))
    }

    /// The best round of bf16 autocast + channels_last, if it was measured.
    fn bf16_autocast(&self, best: &[TorchBest]) -> Option<TorchBest> {
        self.configs
            .iter()
            .zip(best)
            .find(|(c, _)| **c == TorchConfig::Bf16AutocastChannelsLast)
            .map(|(_, r)| r.clone())
    }
}

/// Whether the bf16 train steps are measured: only where `Precision::Bf16` runs on
/// AVX512-BF16. Elsewhere one line on stderr says why not.
fn bf16_measured() -> bool {
    match isa_for(Precision::Bf16) {
        Ok(Isa::Avx512Bf16) => true,
        Ok(isa) => {
            eprintln!(
                "nn: bf16 records not measured: precision Bf16 runs on the {} path here (no                  AVX512-BF16 instructions on this CPU, or RLRT_NN_ISA forces another path)",
                isa.name()
            );
            false
        }
        Err(e) => {
            eprintln!("nn: bf16 records not measured: {e}");
            false
        }
    }
}

impl Measured {
    /// The best of two rounds: the faster time, the larger peak memory.
    fn best_of(self, other: Measured) -> Measured {
        Measured {
            ms: self.ms.min(other.ms),
            peak_mb: match (self.peak_mb, other.peak_mb) {
                (Some(a), Some(b)) => Some(a.max(b)),
                (a, b) => a.or(b),
            },
        }
    }
}

/// The best rounds of one workload on each side.
struct BestRounds {
    /// Rust in f32.
    rust: Measured,
    /// Rust with `precision: Bf16` (ms), where measured.
    rust_bf16: Option<f64>,
    /// PyTorch, one entry per [`Torch::configs`].
    torch: Vec<TorchBest>,
}

/// Runs `opts.rounds` rounds of workload `w`: Rust (f32, then bf16 when `bf16`), then every
/// PyTorch configuration.
fn run_rounds(
    w: &Workload,
    bf16: bool,
    opts: &BenchOptions,
    torch: &Torch,
) -> anyhow::Result<BestRounds> {
    let bf16_workload = w.bf16.filter(|_| bf16);
    let mut rust_bf16: Option<f64> = None;
    let mut rust: Option<Measured> = None;
    let mut torch_best: Vec<TorchBest> = vec![Err(String::new()); torch.configs.len()];
    for _ in 0..opts.rounds.max(1) {
        let m = (w.run)(w.iters)?;
        rust = Some(match rust {
            Some(best) => best.best_of(m),
            None => m,
        });
        if let Some(bf16_workload) = bf16_workload {
            let ms = bf16_workload(w.iters)?.ms;
            rust_bf16 = Some(rust_bf16.map_or(ms, |best| best.min(ms)));
        }
        torch.run_round(w.name, opts.threads, w.iters, &mut torch_best);
    }
    Ok(BestRounds {
        rust: rust.expect("at least one round"),
        rust_bf16,
        torch: torch_best,
    })
}

/// Runs every workload in Rust, each followed by PyTorch when available.
pub fn run_with(opts: &BenchOptions) -> anyhow::Result<Vec<Measurement>> {
    threads::set_num_threads(opts.threads)?;
    let torch = Torch::detect(opts);
    let bf16 = bf16_measured();
    let mut records = Vec::new();
    for w in workloads(opts.iters) {
        let best = run_rounds(&w, bf16, opts, &torch)?;
        records.extend(records_of(&w, &best, opts, &torch));
    }
    Ok(records)
}

/// The records of workload `w`: its time and peak memory against PyTorch's fastest f32
/// configuration, its bf16 time, and its time against every PyTorch configuration.
fn records_of(
    w: &Workload,
    best: &BestRounds,
    opts: &BenchOptions,
    torch: &Torch,
) -> Vec<Measurement> {
    let (name, what) = (w.name, w.what);
    let iters = w.iters;
    let rounds = format!(
        "{} threads, best of {} round medians of {iters}",
        opts.threads, opts.rounds
    );
    let fastest = torch.fastest_f32(&best.torch);
    let note = headline_note(what, &rounds, torch, fastest, &best.torch);
    let mut records = vec![Measurement {
        metric: format!("{name}_ms"),
        value: best.rust.ms,
        unit: "ms",
        reference: fastest.map(|(_, (ms, _))| ms),
        note: note.clone(),
    }];
    if let Some(peak) = best.rust.peak_mb {
        records.push(Measurement {
            metric: format!("{name}_peak_rss_mb"),
            value: peak,
            unit: "MB",
            reference: fastest.map(|(_, (_, mb))| mb),
            note: format!("peak resident memory of the process during the workload; {note}"),
        });
    }
    if let Some(ms) = best.rust_bf16 {
        records.push(bf16_record(w, &rounds, ms, torch, &best.torch));
    }
    records.extend(per_config_records(w, &rounds, best, torch));
    records
}

/// The note of a workload's f32 records: what was measured, the rounds, and the reference
/// (PyTorch's fastest f32 configuration) or why there is none.
fn headline_note(
    what: &str,
    rounds: &str,
    torch: &Torch,
    fastest: Option<(TorchConfig, (f64, f64))>,
    torch_best: &[TorchBest],
) -> String {
    match (&torch.version, fastest) {
        (Ok(v), Some((config, _))) => format!(
            "{what}{rounds}; reference: PyTorch {v} CPU in its fastest f32 configuration here ({}), same workload, run right after each round{}",
            config.name(),
            torch.bf16_note.map(|n| format!("; {n}")).unwrap_or_default()
        ),
        (Ok(_), None) => format!(
            "{what}{rounds}; no reference: {}",
            torch_best
                .iter()
                .find_map(|r| r.as_ref().err().cloned())
                .unwrap_or_default()
        ),
        (Err(why), _) => format!("{what}{rounds}; no reference: {why}"),
    }
}

/// The bf16 train step (`ms`) against PyTorch's bf16 autocast + channels_last.
fn bf16_record(
    w: &Workload,
    rounds: &str,
    ms: f64,
    torch: &Torch,
    torch_best: &[TorchBest],
) -> Measurement {
    let (reference, why) = match (&torch.version, torch.bf16_autocast(torch_best)) {
        (Ok(v), Some(Ok((t, _)))) => (
            Some(t),
            format!(
                "reference: PyTorch {v} CPU, bf16 autocast + channels_last, same workload, run right after each round"
            ),
        ),
        (Ok(_), Some(Err(e))) => (None, format!("no reference: {e}")),
        (Ok(_), None) => (
            None,
            "no reference: PyTorch bf16 autocast not measured on this CPU".to_string(),
        ),
        (Err(e), _) => (None, format!("no reference: {e}")),
    };
    let (name, what) = (w.name, w.what);
    Measurement {
        metric: format!("{name}_bf16_ms"),
        value: ms,
        unit: "ms",
        reference,
        note: format!(
            "{what}precision Bf16 on the {} path; {rounds}; {why}",
            Isa::Avx512Bf16.name()
        ),
    }
}

/// Every measured PyTorch configuration's own figure, the slower ones included, against
/// rlrt's f32 time (none without PyTorch).
fn per_config_records(
    w: &Workload,
    rounds: &str,
    best: &BestRounds,
    torch: &Torch,
) -> Vec<Measurement> {
    let Ok(v) = &torch.version else {
        return Vec::new();
    };
    let (name, what) = (w.name, w.what);
    torch
        .configs
        .iter()
        .zip(&best.torch)
        .filter_map(|(config, best_torch)| {
            let (ms, _) = best_torch.as_ref().ok()?;
            Some(Measurement {
                metric: format!("{name}_ms_vs_torch_{}", config.name()),
                value: best.rust.ms,
                unit: "ms",
                reference: Some(*ms),
                note: format!(
                    "{what}{rounds}; reference: PyTorch {v} CPU, configuration {}",
                    config.name()
                ),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_short_round_without_pytorch_gives_every_headline_record() {
        let opts = BenchOptions {
            threads: 1,
            iters: 1,
            torch: false,
            rounds: 1,
        };
        let records = run_with(&opts).unwrap();
        let f32_ms: Vec<&str> = records
            .iter()
            .filter(|m| m.unit == "ms" && !m.metric.ends_with("_bf16_ms"))
            .map(|m| m.metric.as_str())
            .collect();
        assert_eq!(
            f32_ms,
            [
                "dqn_train_step_b128_ms",
                "dqn_forward_b1_ms",
                "vae_train_step_b128_ms"
            ]
        );
        for m in &records {
            assert!(m.value > 0.0, "{m:?}");
            assert_eq!(m.reference, None, "{m:?}");
            assert!(
                m.note.contains("no reference: PyTorch reference disabled"),
                "{m:?}"
            );
            if m.unit == "MB" {
                assert!(
                    m.metric == "dqn_train_step_b128_peak_rss_mb"
                        || m.metric == "vae_train_step_b128_peak_rss_mb",
                    "{m:?}"
                );
            }
        }
    }
}
