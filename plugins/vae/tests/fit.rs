//! The VAE fitted on a small synthetic dataset: its loss falls, the fit is deterministic, it
//! writes its files, and the loaded abstraction encodes to μ and decodes to frames.

use rlrt_core::context::{NoArtifacts, NoProgress};
use rlrt_core::dataset::Writer;
use rlrt_core::{Abstraction, AbstractionConfig, BuildContext, FitContext, Obs, Space};
use rlrt_vae::fit::{open_dataset, train};
use rlrt_vae::image::{frame_bytes, push_chw};
use rlrt_vae::VaeConfig;
use std::path::Path;

/// 48 frames of a green field with a red 16×16 square at one of 48 positions.
fn synthetic_dataset(path: &Path) {
    let mut w = Writer::create(path, &Space::pixels(&[64, 64, 3]), 48).unwrap();
    for i in 0..48usize {
        let (y0, x0) = ((i / 8) * 8, (i % 8) * 6);
        let mut px = vec![0u8; 64 * 64 * 3];
        for y in 0..64 {
            for x in 0..64 {
                let inside = (y0..y0 + 16).contains(&y) && (x0..x0 + 16).contains(&x);
                let c = if inside { [220, 30, 30] } else { [40, 160, 60] };
                px[(y * 64 + x) * 3..(y * 64 + x) * 3 + 3].copy_from_slice(&c);
            }
        }
        w.push(&Obs::u8(&[64, 64, 3], px)).unwrap();
    }
    w.finish().unwrap();
}

fn small() -> VaeConfig {
    VaeConfig {
        latent: 8,
        batch: 16,
        batches: 40,
        learning_rate: 1e-3,
        log_every: 10,
        preview: 4,
        ..VaeConfig::default()
    }
}

#[test]
fn loss_falls_and_training_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("frames.rlds");
    synthetic_dataset(&data);
    let reader = open_dataset(&data).unwrap();
    let (_, losses) = train(&small(), &reader, 7, &NoProgress, None).unwrap();
    assert_eq!(losses.len(), 40);
    let mean = |l: &[rlrt_nn::VaeLoss]| l.iter().map(|x| x.total).sum::<f32>() / l.len() as f32;
    let (first, last) = (mean(&losses[..5]), mean(&losses[35..]));
    assert!(
        last < 0.5 * first,
        "mean loss of the first 5 batches {first}, of the last 5 {last}"
    );
    let (_, again) = train(&small(), &reader, 7, &NoProgress, None).unwrap();
    assert_eq!(again, losses, "same seed, same losses");
}

#[test]
fn fit_writes_its_files_and_the_loaded_abstraction_encodes_to_mu() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("frames.rlds");
    synthetic_dataset(&data);
    let stage = dir.path().join("vae");
    std::fs::create_dir_all(&stage).unwrap();
    let cfg = VaeConfig {
        batches: 10,
        ..small()
    };
    let build = BuildContext {
        seed: 3,
        stage_dir: &stage,
        artifacts: &NoArtifacts,
        progress: &NoProgress,
    };
    cfg.fit(&FitContext {
        dataset: &data,
        build,
    })
    .unwrap();
    for f in [
        "vae.safetensors",
        "loss.csv",
        "reconstructions.png",
        "loss.png",
    ] {
        assert!(stage.join(f).exists(), "{f} missing");
    }
    let csv = std::fs::read_to_string(stage.join("loss.csv")).unwrap();
    assert!(
        csv.starts_with("batch,loss,recon,kl,wall_time_s\n10,"),
        "{csv}"
    );

    let mut z = cfg.load(&stage, &build).unwrap();
    assert_eq!(
        (z.latent_dim(), z.input_space()),
        (8, Space::pixels(&[64, 64, 3]))
    );
    let reader = open_dataset(&data).unwrap();
    let frames: Vec<Obs> = (0..3).map(|i| reader.get(i).unwrap()).collect();
    let latents = z.encode(&frames).unwrap();
    assert_eq!(latents.len(), 3);
    // μ, not a sample: the same frame encodes the same alone and in a batch, every time.
    assert_eq!(z.encode(&frames[1..2]).unwrap()[0], latents[1]);
    let vae = rlrt_vae::VaeAbstraction::load(&stage.join("vae.safetensors"), 8).unwrap();
    let mut chw = Vec::new();
    push_chw(frame_bytes(&frames[2]).unwrap(), &mut chw);
    assert_eq!(vae.vae().encode(&chw).0, latents[2]);
    let decoded = z.decode(&latents).unwrap().unwrap();
    assert_eq!(decoded[0].shape, vec![64, 64, 3]);
    // `encode: Sample`: μ + σ·ε, seeded by the stage that loads it — near μ, never equal, and
    // the same seed draws the same samples.
    let sampling = VaeConfig {
        encode: rlrt_vae::Encoding::Sample,
        ..cfg.clone()
    };
    let sample = |seed: u64| {
        let ctx = BuildContext { seed, ..build };
        sampling
            .load(&stage, &ctx)
            .unwrap()
            .encode(&frames)
            .unwrap()
    };
    let (a, b, c) = (sample(1), sample(1), sample(2));
    assert_eq!(a, b);
    assert_ne!(a, c);
    let (logvar, mu) = (vae.vae().encode(&chw).1, &latents[2]);
    for ((s, m), lv) in a[2].iter().zip(mu).zip(&logvar) {
        assert_ne!(s, m);
        // Within 6 σ of μ.
        assert!(
            (s - m).abs() <= 6.0 * (0.5 * lv).exp(),
            "{s} vs μ {m}, log σ² {lv}"
        );
    }
    // A wrong latent size in the config is refused.
    assert!(rlrt_vae::VaeAbstraction::load(&stage.join("vae.safetensors"), 16).is_err());
    // Frames of another size are refused with the fix in the message.
    let err = z
        .encode(&[Obs::u8(&[96, 96, 3], vec![0; 96 * 96 * 3])])
        .unwrap_err();
    assert!(err.to_string().contains("Resize(64, 64)"), "{err}");
}

#[test]
fn config_defaults_and_validation() {
    use rlrt_core::Validate;
    let c = VaeConfig::default();
    assert_eq!((c.latent, c.batch, c.batches), (128, 128, 5000));
    assert!(c.validate().is_ok());
    assert!(VaeConfig {
        latent: 0,
        ..c.clone()
    }
    .validate()
    .is_err());
    assert!(VaeConfig {
        learning_rate: -1.0,
        ..c.clone()
    }
    .validate()
    .is_err());
    assert!(VaeConfig {
        kl_tolerance: f64::NAN,
        ..c
    }
    .validate()
    .is_err());
}
