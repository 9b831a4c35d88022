//! Fitting the VAE on a dataset of frames (the `Fit` stage), CleanRL-style: one loop, top to
//! bottom.
//!
//! Writes into the stage directory:
//! - `vae.safetensors`: the parameters (PyTorch names; metadata `latent`, `batches`, `seed`);
//! - `loss.csv`: `batch, loss, recon, kl, wall_time_s`, means over `log_every` batches;
//! - `reconstructions.png`: `preview` frames of the dataset (top row) and their reconstructions
//!   from μ (bottom row), drawn 2× larger;
//! - `loss.png`: the loss curve (total in black, reconstruction in blue, KL in red, each scaled
//!   to its own range).

use crate::abstraction::VaeAbstraction;
use crate::image::{frame_shape, push_chw, to_hwc, write_curves, write_grid};
use crate::{VaeConfig, CHECKPOINT};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rlrt_core::anyhow::{bail, ensure, Context};
use rlrt_core::context::Progress;
use rlrt_core::dataset::Reader;
use rlrt_core::metrics::MetricsTable;
use rlrt_core::{Abstraction, DType, FitContext, Result};
use rlrt_nn::nets::standard_normal;
use rlrt_nn::{Adam, AdamConfig, Tensors, Vae, VaeLoss};
use std::path::Path;
use std::time::Instant;

/// Columns of `loss.csv`.
pub const LOSS_COLUMNS: [&str; 5] = ["batch", "loss", "recon", "kl", "wall_time_s"];

/// Salt that separates the batch-sampling stream from the initialisation stream of one seed.
const SAMPLING_STREAM: u64 = 0x5641_455f_6261_7463;

/// Opens a dataset and checks it holds `[64, 64, 3]` byte frames.
pub fn open_dataset(path: &Path) -> Result<Reader> {
    let reader = Reader::open(path)?;
    ensure!(
        reader.dtype() == DType::U8 && reader.shape() == frame_shape(),
        "{}: the VAE trains on [64, 64, 3] byte frames, the dataset holds {:?} {:?}; collect it with `view: [Resize(64, 64)]`",
        path.display(),
        reader.dtype(),
        reader.shape()
    );
    ensure!(!reader.is_empty(), "{} holds no frames", path.display());
    Ok(reader)
}

/// Trains a fresh VAE (initialised from `seed`) on `reader`'s frames; returns it and every
/// batch's loss. Batches are drawn uniformly with replacement from a stream derived from `seed`,
/// so the result depends only on the config, the data, the seed and the thread count.
pub fn train(
    cfg: &VaeConfig,
    reader: &Reader,
    seed: u64,
    progress: &dyn Progress,
    mut log: Option<&mut MetricsTable>,
) -> Result<(Vae, Vec<VaeLoss>)> {
    crate::ensure_vae_fits(cfg.latent, 4)?;
    let mut vae = Vae::new(cfg.latent, seed)?;
    vae.set_precision(cfg.precision)?;
    let mut adam = Adam::new(AdamConfig {
        lr: cfg.learning_rate as f32,
        ..AdamConfig::default()
    });
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ SAMPLING_STREAM);
    let kl_floor = (cfg.kl_tolerance * cfg.latent as f64) as f32;
    let started = Instant::now();

    let mut losses = Vec::with_capacity(cfg.batches as usize);
    let mut frame = Vec::new();
    let mut last_kl = f32::INFINITY;
    for batch in 0..cfg.batches {
        // 1. A batch of frames, uniformly from the dataset.
        let mut images = Vec::with_capacity(cfg.batch * vae.image_len());
        for _ in 0..cfg.batch {
            reader.read_bytes(rng.gen_range(0..reader.len()), &mut frame)?;
            push_chw(&frame, &mut images);
        }
        let eps = standard_normal(cfg.batch * cfg.latent, &mut rng);
        // 2. The KL floor: the KL term has no gradient while the batch KL is below it (decided
        //    from the previous batch's KL, which saves a second forward pass).
        let kl_weight = if last_kl < kl_floor {
            0.0
        } else {
            cfg.kl_weight as f32
        };
        // 3. Loss, backward, Adam.
        let mut step = vae.train_step(&mut adam, images, eps, kl_weight);
        last_kl = step.kl;
        step.total = step.recon + cfg.kl_weight as f32 * step.kl.max(kl_floor);
        if !step.total.is_finite() {
            bail!(
                "VAE training diverged at batch {batch}: loss {}; lower learning_rate",
                step.total
            );
        }
        losses.push(step);

        let done = batch + 1;
        progress.set_position(done);
        if done % cfg.log_every == 0 || done == cfg.batches {
            let recent = &losses[losses.len() - ((done - 1) % cfg.log_every + 1) as usize..];
            let mean = |f: fn(&VaeLoss) -> f32| {
                recent.iter().map(|l| f(l) as f64).sum::<f64>() / recent.len() as f64
            };
            let (total, recon, kl) = (mean(|l| l.total), mean(|l| l.recon), mean(|l| l.kl));
            progress.set_message(&format!(
                "batch {done}/{}: loss {total:.1} (recon {recon:.1}, kl {kl:.1})",
                cfg.batches
            ));
            if let Some(table) = log.as_deref_mut() {
                table.append(&[
                    done.into(),
                    total.into(),
                    recon.into(),
                    kl.into(),
                    started.elapsed().as_secs_f64().into(),
                ])?;
            }
        }
    }
    Ok((vae, losses))
}

/// The `Fit` stage: trains on `ctx.dataset` and writes the checkpoint and pictures into
/// `ctx.build.stage_dir`.
pub fn fit(cfg: &VaeConfig, ctx: &FitContext<'_>) -> Result<()> {
    let dir = ctx.build.stage_dir;
    let reader = open_dataset(ctx.dataset)?;
    tracing::info!(
        frames = reader.len(),
        batches = cfg.batches,
        batch = cfg.batch,
        latent = cfg.latent,
        "fitting the VAE"
    );
    // A fit always starts from scratch: an earlier, interrupted one's log is replaced.
    let loss_csv = dir.join("loss.csv");
    if loss_csv.exists() {
        std::fs::remove_file(&loss_csv)?;
    }
    let mut table = MetricsTable::open(&loss_csv, &LOSS_COLUMNS)?;
    let (vae, losses) = train(
        cfg,
        &reader,
        ctx.build.seed,
        ctx.build.progress,
        Some(&mut table),
    )?;

    // The checkpoint, written then renamed so a crash never leaves half a file.
    let mut tensors = Tensors::new();
    vae.to_tensors("", &mut tensors);
    tensors.set_metadata("latent", &cfg.latent.to_string());
    tensors.set_metadata("batches", &cfg.batches.to_string());
    tensors.set_metadata("seed", &ctx.build.seed.to_string());
    let tmp = dir.join(format!("{CHECKPOINT}.tmp"));
    tensors.save(&tmp)?;
    std::fs::rename(&tmp, dir.join(CHECKPOINT))?;

    write_reconstructions(&dir.join("reconstructions.png"), vae, &reader, cfg.preview)?;
    let series = |f: fn(&VaeLoss) -> f32| losses.iter().map(|l| f(l) as f64).collect::<Vec<_>>();
    let (total, recon, kl) = (series(|l| l.total), series(|l| l.recon), series(|l| l.kl));
    write_curves(
        &dir.join("loss.png"),
        &[
            (&total, [0, 0, 0]),
            (&recon, [40, 90, 200]),
            (&kl, [200, 40, 40]),
        ],
    )
    .context("drawing loss.png")?;
    if let Some(last) = losses.last() {
        tracing::info!(
            loss = last.total,
            recon = last.recon,
            kl = last.kl,
            "VAE fitted"
        );
    }
    Ok(())
}

/// Draws `n` frames spread evenly over the dataset above their reconstructions from μ.
fn write_reconstructions(path: &Path, vae: Vae, reader: &Reader, n: usize) -> Result<()> {
    if n == 0 {
        return Ok(());
    }
    let n = n.min(reader.len() as usize);
    let mut inputs = Vec::with_capacity(n);
    let mut frame = Vec::new();
    for i in 0..n {
        reader.read_bytes(i as u64 * reader.len() / n as u64, &mut frame)?;
        inputs.push(frame.clone());
    }
    let mut model = VaeAbstraction::new(vae);
    let obs: Vec<_> = inputs
        .iter()
        .map(|f| rlrt_core::Obs::u8(&frame_shape(), f.clone()))
        .collect();
    let latents = model.encode(&obs)?;
    let mut chw = Vec::new();
    let recon: Vec<Vec<u8>> = latents
        .iter()
        .map(|z| {
            chw = model.vae().decode(z);
            to_hwc(&chw)
        })
        .collect();
    write_grid(path, &[inputs, recon], 2)
}
