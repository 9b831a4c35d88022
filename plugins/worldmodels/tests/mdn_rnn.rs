//! The MDN-RNN against finite differences, and learning on a synthetic sequence task.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rlrt_worldmodels::lstm::LstmState;
use rlrt_worldmodels::mdn::mixture_nll;
use rlrt_worldmodels::rnn::{MdnRnn, SeqBatch};
use rlrt_worldmodels::train::{adam, train_step};

fn random_batch(
    rng: &mut ChaCha8Rng,
    steps: usize,
    batch: usize,
    z: usize,
    a: usize,
) -> SeqBatch<f64> {
    let rows = steps * batch;
    let mut x = Vec::new();
    for _ in 0..rows {
        x.extend((0..z).map(|_| rng.gen_range(-1.5..1.5)));
        let act = rng.gen_range(0..a);
        x.extend((0..a).map(|j| if j == act { 1.0 } else { 0.0 }));
    }
    let target = (0..rows * z).map(|_| rng.gen_range(-1.5..1.5)).collect();
    // The second window ends early: its last steps are masked.
    let mask = (0..rows)
        .map(|r| {
            if r % batch == 1 && r / batch >= steps - 2 {
                0.0
            } else {
                1.0
            }
        })
        .collect();
    SeqBatch {
        steps,
        batch,
        x,
        target,
        mask,
    }
}

#[test]
fn mdn_rnn_gradient_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (z, a, h, k) = (3, 2, 4, 3);
    let mut model: MdnRnn<f64> = MdnRnn::new(z, a, h, k, || rng.gen::<f64>());
    // Larger weights than the default init, so every gate works away from its linear range.
    for p in model.params_mut() {
        p.iter_mut().for_each(|v| *v *= 2.0);
    }
    let batch = random_batch(&mut rng, 6, 3, z, a);
    let (loss, grads) = model.loss_and_grads(&batch);
    assert!((loss - model.loss(&batch)).abs() < 1e-12);
    let analytic: Vec<Vec<f64>> = grads.parts().iter().map(|g| g.to_vec()).collect();
    let names = ["lstm.wx", "lstm.wh", "lstm.b", "mdn.w", "mdn.b"];
    let eps = 1e-5;
    let (mut checked, mut worst) = (0, 0.0f64);
    for (part, name) in names.iter().enumerate() {
        for (i, &got) in analytic[part].iter().enumerate() {
            let orig = model.params_mut()[part][i];
            model.params_mut()[part][i] = orig + eps;
            let up = model.loss(&batch);
            model.params_mut()[part][i] = orig - eps;
            let down = model.loss(&batch);
            model.params_mut()[part][i] = orig;
            let numeric = (up - down) / (2.0 * eps);
            let err = (numeric - got).abs() / (numeric.abs() + got.abs()).max(1e-4);
            worst = worst.max(err);
            assert!(
                err < 1e-6,
                "{name}[{i}]: analytic {got:e}, numeric {numeric:e} (rel. error {err:e})"
            );
            checked += 1;
        }
    }
    eprintln!("{checked} weights, worst relative error {worst:e}");
    assert_eq!(checked, 5 * 16 + 4 * 16 + 16 + 4 * 27 + 27);
}

#[test]
fn mixture_nll_gradient_and_value() {
    // One Gaussian, unit variance: NLL is ½ ln 2π + ½ x².
    let y = [0.3f64, 0.0, 0.0];
    let v = mixture_nll(&y, &[2.0], 1, None);
    assert!((v - (0.5 * (std::f64::consts::TAU).ln() + 2.0)).abs() < 1e-12);
    // Two dims, three Gaussians: finite differences on the head output.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let y: Vec<f64> = (0..18).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let x = [0.4, -0.7];
    let mut g = vec![0.0; 18];
    mixture_nll(&y, &x, 3, Some((&mut g, 1.0)));
    for i in 0..18 {
        let mut p = y.clone();
        p[i] += 1e-6;
        let up = mixture_nll(&p, &x, 3, None);
        p[i] -= 2e-6;
        let down = mixture_nll(&p, &x, 3, None);
        let numeric = (up - down) / 2e-6;
        assert!(
            (numeric - g[i]).abs() < 1e-7,
            "y[{i}]: {} vs {numeric}",
            g[i]
        );
    }
}

#[test]
fn step_matches_the_sequence_forward() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (z, a, h, k) = (3, 2, 5, 2);
    let model: MdnRnn<f64> = MdnRnn::new(z, a, h, k, || rng.gen::<f64>());
    let batch = random_batch(&mut rng, 7, 1, z, a);
    let tape = model.lstm.forward(&batch.x, 7, 1);
    let mut state = LstmState::zeros(h);
    for t in 0..7 {
        let x = &batch.x[t * (z + a)..(t + 1) * (z + a)];
        model.step(&x[..z], &x[z..], &mut state);
        for j in 0..h {
            assert!((state.h[j] - tape.outputs()[t * h + j]).abs() < 1e-12);
        }
    }
}

/// `z_{t+1}`: dimension 0 follows `0.8 z_t + 0.5 · (action effect) + noise`; dimension 1 is ±1 at
/// random (bimodal), plus noise. A single Gaussian cannot fit dimension 1 and, without the inputs,
/// cannot fit dimension 0 either.
fn synthetic_batch(rng: &mut ChaCha8Rng, steps: usize, batch: usize) -> SeqBatch<f32> {
    let (zd, ad) = (2, 3);
    let mut x = vec![0.0f32; steps * batch * (zd + ad)];
    let mut target = vec![0.0f32; steps * batch * zd];
    let noise = |rng: &mut ChaCha8Rng| -> f32 {
        let (u1, u2): (f64, f64) = (1.0 - rng.gen::<f64>(), rng.gen());
        ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32 * 0.05
    };
    for b in 0..batch {
        let mut z = [rng.gen_range(-1.0f32..1.0), 1.0];
        for t in 0..steps {
            let act = rng.gen_range(0..ad);
            let r = t * batch + b;
            x[r * (zd + ad)..r * (zd + ad) + zd].copy_from_slice(&z);
            x[r * (zd + ad) + zd + act] = 1.0;
            let effect = [0.0, 1.0, -1.0][act];
            let next = [
                0.8 * z[0] + 0.5 * effect + noise(rng),
                if rng.gen::<bool>() { 1.0 } else { -1.0 } + noise(rng),
            ];
            target[r * zd..(r + 1) * zd].copy_from_slice(&next);
            z = next;
        }
    }
    SeqBatch {
        steps,
        batch,
        x,
        target,
        mask: vec![1.0; steps * batch],
    }
}

#[test]
fn nll_decreases_on_a_synthetic_sequence_task() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut model: MdnRnn<f32> = MdnRnn::new(2, 3, 32, 5, || rng.gen::<f64>());
    let mut adam = adam(5e-3);
    let held_out = synthetic_batch(&mut rng, 20, 64);
    // The best single Gaussian per dimension, fitted to the held-out targets themselves.
    let baseline: f64 = (0..2)
        .map(|d| {
            let v: Vec<f64> = held_out
                .target
                .iter()
                .skip(d)
                .step_by(2)
                .map(|&v| v as f64)
                .collect();
            let m = v.iter().sum::<f64>() / v.len() as f64;
            let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64;
            0.5 * (std::f64::consts::TAU * std::f64::consts::E * var).ln()
        })
        .sum::<f64>()
        / 2.0;
    let before = model.loss(&held_out);
    for _ in 0..400 {
        let batch = synthetic_batch(&mut rng, 20, 16);
        let (loss, _) = train_step(&mut model, &mut adam, std::slice::from_ref(&batch), 1.0);
        assert!(loss.is_finite());
    }
    let after = model.loss(&held_out);
    eprintln!("held-out NLL per dimension: {before:.3} before, {after:.3} after; single Gaussian {baseline:.3}");
    assert!(
        after < before - 1.0,
        "NLL went from {before} to only {after}"
    );
    assert!(
        after < baseline - 1.0,
        "NLL {after} is not well below the single-Gaussian {baseline}"
    );
}
