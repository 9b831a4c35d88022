//! The networks: shapes and names, training that lowers the loss, checkpoints, exact resume.

mod common;

use rand::Rng;
use rlrt_nn::nets::standard_normal;
use rlrt_nn::{AdamConfig, DqnBatch, DqnLearner, QNetSpec, QNetwork, UpdateConfig, Vae};

fn temp_path(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!(
        "rlrt-nn-test-{}-{name}.safetensors",
        std::process::id()
    ))
}

fn small_cnn() -> QNetSpec {
    QNetSpec::NatureCnn {
        channels: 2,
        height: 36,
        width: 36,
        n_actions: 3,
    }
}

fn mlp() -> QNetSpec {
    QNetSpec::Mlp {
        inputs: 12,
        hidden: vec![32, 32],
        n_actions: 4,
    }
}

fn random_batch(spec: &QNetSpec, n: usize, seed: u64) -> DqnBatch {
    let q = QNetwork::new(spec, 0).unwrap();
    let mut r = common::rng(seed);
    let obs_len = q.obs_len();
    DqnBatch {
        obs: (0..n * obs_len).map(|_| r.gen_range(0.0..1.0)).collect(),
        actions: (0..n).map(|_| r.gen_range(0..q.n_actions())).collect(),
        rewards: (0..n).map(|_| r.gen_range(-1.0..1.0)).collect(),
        next_obs: (0..n * obs_len).map(|_| r.gen_range(0.0..1.0)).collect(),
        terminated: (0..n).map(|i| i % 5 == 0).collect(),
    }
}

fn bits(q: &QNetwork) -> Vec<u32> {
    q.params()
        .iter()
        .flat_map(|p| p.value().iter().map(|v| v.to_bits()))
        .collect()
}

#[test]
fn nature_cnn_has_pytorch_names_shapes_and_init() {
    let q = QNetwork::new(&QNetSpec::nature_cnn(20), 7).unwrap();
    let shapes: Vec<(String, Vec<usize>)> = q
        .params()
        .iter()
        .map(|p| (p.name().to_string(), p.shape().to_vec()))
        .collect();
    let expected: Vec<(&str, Vec<usize>)> = vec![
        ("conv1.weight", vec![32, 4, 8, 8]),
        ("conv1.bias", vec![32]),
        ("conv2.weight", vec![64, 32, 4, 4]),
        ("conv2.bias", vec![64]),
        ("conv3.weight", vec![64, 64, 3, 3]),
        ("conv3.bias", vec![64]),
        ("fc1.weight", vec![512, 4096]),
        ("fc1.bias", vec![512]),
        ("out.weight", vec![20, 512]),
        ("out.bias", vec![20]),
    ];
    assert_eq!(
        shapes,
        expected
            .into_iter()
            .map(|(n, s)| (n.to_string(), s))
            .collect::<Vec<_>>()
    );
    // PyTorch's default: uniform in ±1/√fan_in, so the standard deviation is bound/√3.
    let w = q.params()[6].value();
    let bound = 1.0 / 4096f32.sqrt();
    assert!(w.iter().all(|v| v.abs() <= bound));
    let std = (w.iter().map(|v| v * v).sum::<f32>() / w.len() as f32).sqrt();
    assert!(
        (std / (bound / 3f32.sqrt()) - 1.0).abs() < 0.01,
        "fc1 weight std {std}"
    );
    assert_eq!(q.q_values(&vec![0.5; 2 * q.obs_len()]).len(), 40);
    // The same seed gives the same network.
    assert_eq!(
        bits(&q),
        bits(&QNetwork::new(&QNetSpec::nature_cnn(20), 7).unwrap())
    );
}

#[test]
fn dqn_training_lowers_the_loss_cnn_and_mlp() {
    for spec in [small_cnn(), mlp()] {
        // γ = 0: the targets are the rewards, so the loss must fall steadily.
        let cfg = UpdateConfig {
            gamma: 0.0,
            adam: AdamConfig {
                lr: 3e-3,
                ..AdamConfig::default()
            },
            ..UpdateConfig::default()
        };
        let mut learner = DqnLearner::new(&spec, cfg, 1).unwrap();
        let batch = random_batch(&spec, 32, 2);
        let first = learner.update(batch.clone()).unwrap().loss;
        let mut last = first;
        for _ in 0..100 {
            last = learner.update(batch.clone()).unwrap().loss;
        }
        assert!(last < 0.25 * first, "{spec:?}: loss {first} -> {last}");
        assert_eq!(learner.updates(), 101);
    }
}

#[test]
fn double_dqn_and_bootstrapping_train() {
    let cfg = UpdateConfig {
        double_dqn: true,
        tau: 0.5,
        ..UpdateConfig::default()
    };
    let mut learner = DqnLearner::new(&mlp(), cfg, 3).unwrap();
    let batch = random_batch(&mlp(), 16, 4);
    let stats: Vec<_> = (0..5)
        .map(|_| learner.update(batch.clone()).unwrap())
        .collect();
    assert!(stats
        .iter()
        .all(|s| s.loss.is_finite() && s.grad_norm > 0.0));
    assert_ne!(
        bits(learner.online()),
        bits(learner.target()),
        "soft update with tau < 1 should lag"
    );
}

#[test]
fn training_is_deterministic_and_resumes_bit_for_bit() {
    for spec in [small_cnn(), mlp()] {
        let cfg = UpdateConfig::default();
        let batches: Vec<DqnBatch> = (0..5).map(|i| random_batch(&spec, 16, 10 + i)).collect();
        let mut a = DqnLearner::new(&spec, cfg, 5).unwrap();
        for b in &batches[..3] {
            a.update(b.clone()).unwrap();
        }
        let path = temp_path(&format!("resume-{}", spec.n_actions()));
        a.save(&path).unwrap();
        let stats_a: Vec<_> = batches[3..]
            .iter()
            .map(|b| a.update(b.clone()).unwrap())
            .collect();

        let mut b = DqnLearner::new(&spec, cfg, 99).unwrap();
        b.load(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(b.updates(), 3);
        let stats_b: Vec<_> = batches[3..]
            .iter()
            .map(|x| b.update(x.clone()).unwrap())
            .collect();
        assert_eq!(stats_a, stats_b);
        assert_eq!(bits(a.online()), bits(b.online()));
        assert_eq!(bits(a.target()), bits(b.target()));

        // Same seed, same batches, fresh run: the same bits (no dependence on thread timing).
        let mut c = DqnLearner::new(&spec, cfg, 5).unwrap();
        for x in &batches {
            c.update(x.clone()).unwrap();
        }
        assert_eq!(bits(a.online()), bits(c.online()));
    }
}

#[test]
fn qnetwork_save_load_round_trip_gives_identical_outputs() {
    let q = QNetwork::new(&small_cnn(), 11).unwrap();
    let path = temp_path("qnet");
    q.save_safetensors(&path).unwrap();
    let mut loaded = QNetwork::new(&small_cnn(), 12).unwrap();
    let obs: Vec<f32> = (0..3 * q.obs_len())
        .map(|i| (i % 17) as f32 / 17.0)
        .collect();
    assert_ne!(q.q_values(&obs), loaded.q_values(&obs));
    loaded.load_safetensors(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    assert_eq!(q.q_values(&obs), loaded.q_values(&obs));
    // A checkpoint of another architecture is refused.
    let mut other = QNetwork::new(&mlp(), 0).unwrap();
    q.save_safetensors(&path).unwrap();
    assert!(other.load_safetensors(&path).is_err());
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn vae_names_round_trip_and_training() {
    let latent = 8;
    let mut vae = Vae::new(latent, 21).unwrap();
    let path = temp_path("vae");
    vae.save_safetensors(&path).unwrap();
    let saved = rlrt_nn::Tensors::<f32>::load(&path).unwrap();
    let names: Vec<&str> = saved.names().collect();
    for n in [
        "encoder.conv1.weight",
        "encoder.conv4.bias",
        "encoder.fc_mu.weight",
        "encoder.fc_logvar.bias",
        "decoder.fc1.weight",
        "decoder.deconv1.weight",
        "decoder.deconv4.bias",
    ] {
        assert!(names.contains(&n), "missing {n} in {names:?}");
    }
    assert_eq!(
        saved.get("encoder.fc_mu.weight").unwrap().0,
        &[latent, 1024]
    );
    assert_eq!(
        saved.get("decoder.deconv1.weight").unwrap().0,
        &[1024, 128, 5, 5]
    );
    assert_eq!(
        saved.get("decoder.deconv4.weight").unwrap().0,
        &[32, 3, 6, 6]
    );

    let mut r = common::rng(22);
    let n = 4;
    // Smooth images: a colour gradient per image.
    let images: Vec<f32> = (0..n)
        .flat_map(|i| {
            (0..3 * 64 * 64).map(move |j| {
                ((j % 64) as f32 / 64.0 + i as f32 * 0.1 + (j / 4096) as f32 * 0.2).fract()
            })
        })
        .collect();
    let mut loaded = Vae::new(latent, 23).unwrap();
    loaded.load_safetensors(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    assert_eq!(vae.encode(&images), loaded.encode(&images));
    let z = standard_normal(n * latent, &mut r);
    assert_eq!(vae.decode(&z), loaded.decode(&z));
    assert!(vae.decode(&z).iter().all(|v| *v > 0.0 && *v < 1.0));

    let mut adam = rlrt_nn::Adam::new(AdamConfig::default());
    let eps = standard_normal(n * latent, &mut r);
    let first = vae.train_step(&mut adam, images.clone(), eps.clone(), 1.0);
    let mut last = first;
    for _ in 0..25 {
        last = vae.train_step(&mut adam, images.clone(), eps.clone(), 1.0);
    }
    assert!(first.total.is_finite() && first.kl >= 0.0);
    assert!(
        last.total < 0.5 * first.total,
        "VAE loss {first:?} -> {last:?}"
    );
}
