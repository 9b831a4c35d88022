//! The F32 path is bit for bit what it was before bf16 precision existed: a DQN learner on a
//! small Nature CNN and a VAE train a few steps, and the bits of their outputs, losses and
//! parameters are compared with hashes saved from the code before the bf16 work (commit
//! `b137082`), computed on a 2-core AMD EPYC with AVX2 and FMA but no AVX-512, 2 worker threads.
//!
//! The `gemm` crate picks its kernels by CPU (AVX-512 kernels sum in another order than AVX2
//! ones), so the saved hashes hold for CPUs of that class only; elsewhere the test says so and
//! checks what does not depend on the CPU: that the F32 path equals the kernels' plain f32
//! products, which never round operands to bf16 (see `bf16_layers.rs` for that check).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rlrt_nn::nets::standard_normal;
use rlrt_nn::{Adam, AdamConfig, DqnBatch, DqnLearner, QNetSpec, UpdateConfig, Vae};

/// FNV-1a over the bits of `values`.
fn fnv(values: &[f32]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in values {
        for b in v.to_bits().to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

fn dqn_hashes() -> [u64; 3] {
    let spec = QNetSpec::NatureCnn {
        channels: 2,
        height: 36,
        width: 36,
        n_actions: 3,
    };
    let mut learner = DqnLearner::new(&spec, UpdateConfig::default(), 5).unwrap();
    let obs_len = learner.online().obs_len();
    let mut r = ChaCha8Rng::seed_from_u64(77);
    let n = 16;
    let mut losses = Vec::new();
    for _ in 0..3 {
        let batch = DqnBatch {
            obs: (0..n * obs_len).map(|_| r.gen_range(0.0..1.0)).collect(),
            actions: (0..n).map(|_| r.gen_range(0..3)).collect(),
            rewards: (0..n).map(|_| r.gen_range(-1.0..1.0)).collect(),
            next_obs: (0..n * obs_len).map(|_| r.gen_range(0.0..1.0)).collect(),
            terminated: (0..n).map(|i| i % 5 == 0).collect(),
        };
        let s = learner.update(batch).unwrap();
        losses.extend([s.loss as f32, s.mean_q as f32, s.grad_norm as f32]);
    }
    let obs: Vec<f32> = (0..4 * obs_len).map(|_| r.gen_range(0.0..1.0)).collect();
    let q = learner.online().q_values(&obs);
    let params: Vec<f32> = learner
        .online()
        .params()
        .iter()
        .flat_map(|p| p.value().to_vec())
        .collect();
    [fnv(&losses), fnv(&q), fnv(&params)]
}

fn vae_hashes() -> [u64; 3] {
    let latent = 8;
    let mut vae = Vae::new(latent, 21).unwrap();
    let mut r = ChaCha8Rng::seed_from_u64(22);
    let n = 4;
    let images: Vec<f32> = (0..n * vae.image_len())
        .map(|_| r.gen_range(0.0..1.0))
        .collect();
    let mut adam = Adam::new(AdamConfig::default());
    let mut losses = Vec::new();
    for _ in 0..2 {
        let eps = standard_normal(n * latent, &mut r);
        let l = vae.train_step(&mut adam, images.clone(), eps, 1.0);
        losses.extend([l.total, l.recon, l.kl]);
    }
    let (mu, _) = vae.encode(&images);
    let mut out = mu;
    out.extend(vae.decode(&standard_normal(n * latent, &mut r)));
    let params: Vec<f32> = vae
        .params()
        .iter()
        .flat_map(|p| p.value().to_vec())
        .collect();
    [fnv(&losses), fnv(&out), fnv(&params)]
}

/// Whether this CPU runs the `gemm` crate's AVX2 + FMA kernels (no AVX-512), the class the
/// saved hashes come from.
fn recorded_cpu_class() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        is_x86_feature_detected!("avx2")
            && is_x86_feature_detected!("fma")
            && !is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Hashes saved from commit `b137082` (before bf16), see the module docs.
const DQN: [u64; 3] = [
    5757791951949922096,
    12163570436298150674,
    14979676047712156372,
];
const VAE: [u64; 3] = [
    2320694635284077308,
    3566080331333701357,
    16237725603046566812,
];

#[test]
fn f32_training_is_bit_identical_to_the_code_before_bf16() {
    rlrt_nn::threads::set_num_threads(2).unwrap();
    let (dqn, vae) = (dqn_hashes(), vae_hashes());
    println!("DQN hashes {dqn:?}, VAE hashes {vae:?}");
    if !recorded_cpu_class() {
        println!(
            "NOT COMPARED: the saved hashes are from an AVX2+FMA CPU without AVX-512; this CPU \
             runs other gemm kernels"
        );
        return;
    }
    assert_eq!(dqn, DQN, "the F32 DQN path changed");
    assert_eq!(vae, VAE, "the F32 VAE path changed");
}
