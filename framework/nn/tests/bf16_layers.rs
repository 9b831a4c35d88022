//! bf16 layers against exact arithmetic, on the emulated path (any CPU), and the AVX512-BF16
//! kernels against the emulator where the CPU has them.
//!
//! ## The tolerance
//! bf16 keeps 8 significant bits (7 stored), so one ulp is `2⁻⁷` of the value's power of two
//! and rounding an f32 to nearest bf16 has relative error at most `u = 2⁻⁸` (half an ulp; not
//! `2⁻⁹`, which would need 9 bits). A product of two rounded operands is off by at most
//! `(1 + u)² − 1 = 2u + u² = 2⁻⁷ + 2⁻¹⁶` of `|x|·|w|`, and is then exact in f32. Accumulating `k` such products in f32 adds at most
//! `k · 2⁻²⁴` of the sum of their magnitudes, and the f32 bias addition `2⁻²⁴` more. So every
//! output of a bf16 product satisfies
//!
//! ```text
//! |y_bf16 − y_exact| ≤ (2⁻⁷ + 2⁻¹⁶ + (k + 2)·2⁻²⁴) · Σ |x_i|·|w_i| (+ |b|)
//! ```
//!
//! with `y_exact` the f64 result. The scale `Σ |x_i|·|w_i|` is the same layer evaluated in f64
//! on `|x|` and `|w|`; the backward products (`dy · w` for the input gradient, `dyᵀ · x` for the
//! weight gradient) obey the same bound with the layer's backward pass on absolute values as
//! the scale. The bound is relative to the sum of magnitudes, not to the result: where terms
//! cancel, the result's own relative error can be larger.

mod common;

use common::rng;
use rand::Rng;
use rlrt_nn::bf16::{self, has_avx512bf16, Isa};
use rlrt_nn::dfdx::prelude::*;
use rlrt_nn::nets::standard_normal;
use rlrt_nn::{
    Activation, Adam, AdamConfig, Conv2d, ConvTranspose2d, DqnBatch, DqnLearner, Float, Layer,
    Linear, Precision, QNetSpec, Sequential, UpdateConfig, Vae,
};

/// The bound above for reductions of at most `k` terms.
fn tolerance(k: usize) -> f64 {
    2f64.powi(-7) + 2f64.powi(-16) + (k as f64 + 2.0) * 2f64.powi(-24)
}

/// One test network; `seed` draws the parameters.
fn build<E: Float>(case: usize, seed: u64) -> Sequential<E> {
    let r = &mut rng(seed);
    let id = Activation::Identity;
    let layers: Vec<Layer<E>> = match case {
        // A strided, padded convolution (patch length 48).
        0 => vec![Conv2d::<E>::new("c", 3, 8, (12, 12), 4, 2, 1, id, r)
            .unwrap()
            .into()],
        // A transposed convolution.
        1 => vec![ConvTranspose2d::<E>::new("d", 8, 3, (5, 5), 4, 2, 1, id, r)
            .unwrap()
            .into()],
        // A wide linear layer (k = 200).
        2 => vec![Linear::<E>::new("l", 200, 16, id, r).into()],
        // A convolution with many positions (the transposed-weight orientation).
        3 => vec![Conv2d::<E>::new("c", 4, 16, (20, 20), 3, 1, 0, id, r)
            .unwrap()
            .into()],
        // A chain: convolution → transposed convolution → linear, smooth and kinked activations.
        _ => vec![
            Conv2d::<E>::new("c", 2, 3, (7, 7), 3, 2, 0, Activation::Sigmoid, r)
                .unwrap()
                .into(),
            ConvTranspose2d::<E>::new("d", 3, 2, (3, 3), 4, 2, 1, Activation::Relu, r)
                .unwrap()
                .into(),
            Linear::<E>::new("l", 2 * 6 * 6, 4, Activation::Sigmoid, r).into(),
        ],
    };
    Sequential::new(layers).unwrap()
}

/// Reductions of at most this many terms in `case` (patch length, batch × positions, features),
/// with room for the per-thread partial sums.
fn reduction_len(case: usize, n: usize) -> usize {
    [48 + n * 36, 128 + n * 100, 200 + n, 36 + n * 324, 0][case.min(4)] + 16
}

/// The f64 twin of `net` with the same parameter values (through `f`, e.g. `abs`).
fn twin(case: usize, net: &Sequential<f32>, f: fn(f64) -> f64) -> Sequential<f64> {
    let mut t = build::<f64>(case, 0);
    for (dst, src) in t.params_mut().into_iter().zip(net.params()) {
        for (d, s) in dst.value_mut().iter_mut().zip(src.value()) {
            *d = f(*s as f64);
        }
    }
    t
}

/// Output, input gradient and parameter gradients of `loss = Σ y ⊙ r` for a batch `x`.
fn run<E: Float>(net: &Sequential<E>, x: &[E], r: &[E]) -> (Vec<E>, Vec<E>, Vec<Vec<E>>)
where
    Cpu: Device<E>,
{
    net.zero_grad();
    let dev = Cpu::default();
    let n = x.len() / net.in_len();
    let xt = dev.tensor_from_vec(x.to_vec(), (n, net.in_len()));
    let y = net.forward(xt.leaky_trace(), true);
    let yv = y.as_vec();
    let rt = dev.tensor_from_vec(r.to_vec(), *y.shape());
    let grads = (y * rt).sum::<Rank0, _>().backward();
    let dx = grads.get(&xt).as_vec();
    let pg = net.params().iter().map(|p| p.grad().clone()).collect();
    (yv, dx, pg)
}

fn to64(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| x as f64).collect()
}

fn uniform(n: usize, r: &mut impl Rng) -> Vec<f32> {
    (0..n).map(|_| r.gen_range(-1.0..1.0)).collect()
}

/// Checks `|got − exact| ≤ tol · scale` element-wise; returns the largest
/// `|got − exact| / scale` (the bound's factor actually used).
fn within(what: &str, got: &[f32], exact: &[f64], scale: &[f64], tol: f64) -> f64 {
    assert_eq!(got.len(), exact.len());
    let mut worst: f64 = 0.0;
    for (i, ((&g, &e), &s)) in got.iter().zip(exact).zip(scale).enumerate() {
        let err = (g as f64 - e).abs();
        assert!(
            err <= tol * s + 1e-30,
            "{what}[{i}]: bf16 {g} vs exact {e}: error {err:.3e} > {tol:.3e} × scale {s:.3e}"
        );
        if s > 0.0 {
            worst = worst.max(err / s);
        }
    }
    worst
}

/// `max |a − b| / max |b|`: the error relative to the largest value.
fn rel_to_max(a: &[f32], b: &[f32]) -> f64 {
    let top = b.iter().fold(0f64, |m, v| m.max(v.abs() as f64));
    let err = a
        .iter()
        .zip(b)
        .fold(0f64, |m, (x, y)| m.max((*x as f64 - *y as f64).abs()));
    err / top.max(f64::MIN_POSITIVE)
}

#[test]
fn bf16_outputs_and_gradients_are_within_the_derived_bound_of_exact() {
    let n = 4;
    for case in 0..4 {
        let mut net = build::<f32>(case, 100 + case as u64);
        let r = &mut rng(200 + case as u64);
        let x = uniform(n * net.in_len(), r);
        let w = uniform(n * net.out_len(), r);
        let (y32, dx32, g32) = run(&net, &x, &w);
        net.set_isa(Isa::Emulated).unwrap();
        let (y, dx, g) = run(&net, &x, &w);
        assert_ne!(y, y32, "case {case}: the bf16 path changed nothing");

        let exact = twin(case, &net, |v| v);
        let (ye, dxe, ge) = run(&exact, &to64(&x), &to64(&w));
        let abs = twin(case, &net, f64::abs);
        let absv = |v: &[f32]| v.iter().map(|x| x.abs() as f64).collect::<Vec<_>>();
        let (ys, dxs, gs) = run(&abs, &absv(&x), &absv(&w));

        let tol = tolerance(reduction_len(case, n));
        let fy = within(&format!("case {case} y"), &y, &ye, &ys, tol);
        let fdx = within(&format!("case {case} dx"), &dx, &dxe, &dxs, tol);
        // Weight gradients (index 0); bias gradients are f32 sums of dy with no bf16 product.
        let fdw = within(&format!("case {case} dw"), &g[0], &ge[0], &gs[0], tol);
        let sum_tol = (reduction_len(case, n) as f64 + 2.0) * 2f64.powi(-24);
        let fdb = within(&format!("case {case} db"), &g[1], &ge[1], &gs[1], sum_tol);
        println!(
            "case {case}: error / Σ|terms| forward {fy:.2e}, dx {fdx:.2e}, dw {fdw:.2e}, db \
             {fdb:.2e} (bound {tol:.2e}); bf16 vs f32 relative to max: y {:.2e}, dx {:.2e}, dw \
             {:.2e}",
            rel_to_max(&y, &y32),
            rel_to_max(&dx, &dx32),
            rel_to_max(&g[0], &g32[0]),
        );
    }
}

/// Central finite differences in f64 (step 1e-6) of the exact network, against the bf16
/// network's analytic gradients. The bf16 network itself is piecewise constant at the scale of
/// its rounding (a weight changed by less than half a bf16 step computes the same products), so
/// its own finite differences say nothing; its gradient must approximate the true one.
///
/// Tolerance: per tensor, `max |g_bf16 − g_fd| ≤ 2⁻⁵ · max |g_fd|`, four times the bound of one
/// product (2⁻⁷ of its sum of magnitudes): a gradient of the first layer passes through six
/// bf16 products (three forward, three backward), whose errors mostly do not add up in the same
/// direction. This is an engineering tolerance, not a proven bound; the measured errors are
/// printed.
#[test]
fn bf16_gradients_match_finite_differences_at_bf16_tolerance() {
    let case = 4;
    let mut net = build::<f32>(case, 13);
    net.set_isa(Isa::Emulated).unwrap();
    let n = 3;
    let r = &mut rng(14);
    let x = uniform(n * net.in_len(), r);
    let w = uniform(n * net.out_len(), r);
    let (_, dx, grads) = run(&net, &x, &w);
    let mut exact = twin(case, &net, |v| v);
    let (x64, w64) = (to64(&x), to64(&w));
    let loss = |s: &Sequential<f64>, x: &[f64]| -> f64 {
        s.predict(x).iter().zip(&w64).map(|(a, b)| a * b).sum()
    };
    let step = 1e-6;
    let fd_x: Vec<f64> = (0..x64.len())
        .map(|i| {
            let (mut xp, mut xm) = (x64.clone(), x64.clone());
            xp[i] += step;
            xm[i] -= step;
            (loss(&exact, &xp) - loss(&exact, &xm)) / (2.0 * step)
        })
        .collect();
    let mut fd_params = Vec::new();
    for pi in 0..exact.params().len() {
        let mut fd = Vec::new();
        for j in 0..exact.params()[pi].len() {
            let orig = exact.params()[pi].value()[j];
            exact.params_mut()[pi].value_mut()[j] = orig + step;
            let lp = loss(&exact, &x64);
            exact.params_mut()[pi].value_mut()[j] = orig - step;
            let lm = loss(&exact, &x64);
            exact.params_mut()[pi].value_mut()[j] = orig;
            fd.push((lp - lm) / (2.0 * step));
        }
        fd_params.push(fd);
    }
    let tol = 2f64.powi(-5);
    let norm_err = |got: &[f32], fd: &[f64]| -> f64 {
        let top = fd.iter().fold(0f64, |m, v| m.max(v.abs()));
        let err = got
            .iter()
            .zip(fd)
            .fold(0f64, |m, (g, f)| m.max((*g as f64 - f).abs()));
        err / top
    };
    let e = norm_err(&dx, &fd_x);
    println!("input gradient: max error / max |gradient| = {e:.2e} (tolerance {tol:.2e})");
    assert!(e <= tol, "input gradient off by {e:.3e}");
    for (pi, (g, fd)) in grads.iter().zip(&fd_params).enumerate() {
        let e = norm_err(g, fd);
        println!("parameter {pi}: max error / max |gradient| = {e:.2e}");
        assert!(e <= tol, "parameter {pi} gradient off by {e:.3e}");
    }
}

/// The AVX512-BF16 kernels give the emulator's bits: raw products of many shapes and magnitudes,
/// and a network's outputs and gradients. Runs only on a CPU with AVX512-BF16.
#[test]
fn avx512bf16_kernels_equal_the_emulator_bit_for_bit() {
    if !has_avx512bf16() {
        println!(
            "NOT RUN: this CPU has no AVX512-BF16 instructions; the AVX512-BF16 kernels were not \
             compared with the emulator (the emulator's own tests are the evidence here)"
        );
        return;
    }
    let r = &mut rng(31);
    let mut compared = 0usize;
    for &(m, n, k) in &[
        (1, 1, 1),
        (7, 15, 3),
        (8, 16, 32),
        (9, 33, 65),
        (64, 48, 200),
    ] {
        for scale in [1e-20f32, 1e-3, 1.0, 3.0, 1e18] {
            let lhs: Vec<f32> = (0..m * k).map(|_| r.gen_range(-1.0..1.0) * scale).collect();
            let rhs: Vec<f32> = (0..k * n).map(|_| r.gen_range(-1.0..1.0)).collect();
            let init: Vec<f32> = (0..m * n).map(|_| r.gen_range(-10.0..10.0)).collect();
            for accumulate in [false, true] {
                let (mut a, mut b) = (init.clone(), init.clone());
                bf16::matmul_row_major(Isa::Emulated, (m, n, k), &mut a, accumulate, &lhs, &rhs)
                    .unwrap();
                bf16::matmul_row_major(Isa::Avx512Bf16, (m, n, k), &mut b, accumulate, &lhs, &rhs)
                    .unwrap();
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    bits(&a),
                    bits(&b),
                    "{m}x{n}x{k} scale {scale} acc {accumulate}"
                );
                compared += a.len();
            }
        }
    }
    for case in 0..5 {
        let mut net = build::<f32>(case, 40 + case as u64);
        let r = &mut rng(41);
        let x = uniform(3 * net.in_len(), r);
        let w = uniform(3 * net.out_len(), r);
        net.set_isa(Isa::Emulated).unwrap();
        let emulated = run(&net, &x, &w);
        net.set_isa(Isa::Avx512Bf16).unwrap();
        let hardware = run(&net, &x, &w);
        assert_eq!(emulated, hardware, "case {case}: network results differ");
        compared += emulated.0.len() + emulated.1.len();
    }
    println!("AVX512-BF16 equals the emulator on {compared} values");
}

/// A random batch for a DQN on `spec`.
fn dqn_batch(obs_len: usize, n_actions: usize, n: usize, seed: u64) -> DqnBatch {
    let r = &mut rng(seed);
    DqnBatch {
        obs: (0..n * obs_len).map(|_| r.gen_range(0.0..1.0)).collect(),
        actions: (0..n).map(|_| r.gen_range(0..n_actions)).collect(),
        rewards: (0..n).map(|_| r.gen_range(-1.0..1.0)).collect(),
        next_obs: (0..n * obs_len).map(|_| r.gen_range(0.0..1.0)).collect(),
        terminated: (0..n).map(|i| i % 5 == 0).collect(),
    }
}

/// `precision: Bf16` reaches the networks: the products run on a bf16 path, the loss of the
/// first update is the f32 one within bf16 tolerance, and the master weights stay f32 (Adam's
/// steps are not rounded to bf16).
#[test]
fn a_bf16_dqn_learner_runs_bf16_products_on_f32_master_weights() {
    let spec = QNetSpec::NatureCnn {
        channels: 2,
        height: 36,
        width: 36,
        n_actions: 3,
    };
    let f32_cfg = UpdateConfig::default();
    let bf16_cfg = UpdateConfig {
        precision: Precision::Bf16,
        ..f32_cfg
    };
    let mut a = DqnLearner::new(&spec, f32_cfg, 9).unwrap();
    let mut b = DqnLearner::new(&spec, bf16_cfg, 9).unwrap();
    assert_eq!(a.isa(), Isa::F32);
    assert!(b.isa().is_bf16(), "{:?}", b.isa());
    assert_eq!(b.isa(), bf16::isa_for(Precision::Bf16).unwrap());
    let batch = dqn_batch(a.online().obs_len(), 3, 32, 10);
    let (sa, sb) = (
        a.update(batch.clone()).unwrap(),
        b.update(batch.clone()).unwrap(),
    );
    let rel = (sa.loss - sb.loss).abs() / sa.loss.abs();
    println!(
        "first update: loss f32 {} bf16 {} (relative difference {rel:.2e}); grad norm {} vs {}",
        sa.loss, sb.loss, sa.grad_norm, sb.grad_norm
    );
    assert!(sa.loss != sb.loss, "bf16 computed the f32 loss exactly");
    assert!(rel < 2f64.powi(-5), "loss differs by {rel:.3e}");
    // After a few steps some weights carry more than bf16's 8 significant bits.
    for _ in 0..3 {
        b.update(batch.clone()).unwrap();
    }
    let not_bf16 = b
        .online()
        .params()
        .iter()
        .flat_map(|p| p.value().to_vec())
        .filter(|v| bf16::round::round_to_bf16(*v) != *v)
        .count();
    assert!(not_bf16 > 0, "master weights were rounded to bf16");
    // Switching the precision back between updates takes effect.
    b.cfg.precision = Precision::F32;
    b.update(batch).unwrap();
    assert_eq!(b.isa(), Isa::F32);
}

/// A bf16 VAE: its loss is the f32 loss within bf16 tolerance, and training lowers it.
#[test]
fn a_bf16_vae_trains() {
    let latent = 8;
    let mut f = Vae::new(latent, 21).unwrap();
    let mut b = f.clone();
    b.set_precision(Precision::Bf16).unwrap();
    assert!(b.isa().is_bf16() && f.isa() == Isa::F32);
    let n = 4;
    let images: Vec<f32> = (0..n)
        .flat_map(|i| {
            (0..3 * 64 * 64).map(move |j| {
                ((j % 64) as f32 / 64.0 + i as f32 * 0.1 + (j / 4096) as f32 * 0.2).fract()
            })
        })
        .collect();
    let r = &mut rng(22);
    let eps = standard_normal(n * latent, r);
    let (mut af, mut ab) = (
        Adam::new(AdamConfig::default()),
        Adam::new(AdamConfig::default()),
    );
    let lf = f.train_step(&mut af, images.clone(), eps.clone(), 1.0);
    let first = b.train_step(&mut ab, images.clone(), eps.clone(), 1.0);
    let rel = ((lf.total - first.total) / lf.total).abs();
    println!("VAE loss f32 {lf:?} bf16 {first:?} (relative difference {rel:.2e})");
    assert!(rel < 2f32.powi(-5), "VAE loss differs by {rel:.3e}");
    let mut last = first;
    for _ in 0..25 {
        last = b.train_step(&mut ab, images.clone(), eps.clone(), 1.0);
    }
    assert!(
        last.total < 0.5 * first.total,
        "bf16 VAE loss {first:?} -> {last:?}"
    );
}
