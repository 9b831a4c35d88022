//! Every layer's gradients (input, weight, bias) against central finite differences in f64,
//! through dfdx's tape: loss = Σ y ⊙ r for a fixed random r.

mod common;

use common::{random, rng};
use rlrt_nn::dfdx::prelude::*;
use rlrt_nn::layers::flatten;
use rlrt_nn::{Activation, Conv2d, ConvTranspose2d, Layer, Linear, Param, Sequential};

const STEP: f64 = 1e-6;
const TOLERANCE: f64 = 1e-5;

/// `|a − b| / max(|a|, |b|, 1e-3)`: relative, with a floor for gradients that are nearly zero.
fn rel_err(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1e-3)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Checks the analytic gradients of `loss(model, x)` against finite differences, for the input
/// and every parameter; `taped` returns the input gradient and leaves the parameter gradients in
/// the model. Returns the largest relative error seen.
fn check<M>(
    model: &mut M,
    x: &[f64],
    params: impl Fn(&mut M) -> Vec<&mut Param<f64>>,
    loss: impl Fn(&M, &[f64]) -> f64,
    taped: impl Fn(&M, &[f64]) -> Vec<f64>,
) -> f64 {
    for p in params(model) {
        p.zero_grad();
    }
    let dx = taped(model, x);
    let mut worst: f64 = 0.0;
    for i in 0..x.len() {
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[i] += STEP;
        xm[i] -= STEP;
        let num = (loss(model, &xp) - loss(model, &xm)) / (2.0 * STEP);
        worst = worst.max(rel_err(num, dx[i]));
    }
    let n_params = params(model).len();
    for pi in 0..n_params {
        let (len, analytic) = {
            let p = &mut params(model)[pi];
            let g = p.grad().clone();
            (p.len(), g)
        };
        assert!(
            analytic.iter().any(|g| *g != 0.0),
            "parameter {pi} got no gradient"
        );
        for (j, &expected) in analytic.iter().enumerate().take(len) {
            let orig = params(model)[pi].value()[j];
            params(model)[pi].value_mut()[j] = orig + STEP;
            let lp = loss(model, x);
            params(model)[pi].value_mut()[j] = orig - STEP;
            let lm = loss(model, x);
            params(model)[pi].value_mut()[j] = orig;
            worst = worst.max(rel_err((lp - lm) / (2.0 * STEP), expected));
        }
    }
    worst
}

fn dev() -> Cpu {
    Cpu::default()
}

#[test]
fn conv2d_gradients_match_finite_differences() {
    let mut r = rng(10);
    for (act, (c, h, w, o, k, s, p, n)) in [
        (Activation::Identity, (2, 7, 6, 3, 3, 2, 1, 2)),
        (Activation::Sigmoid, (3, 8, 8, 2, 4, 2, 0, 3)),
        (Activation::Relu, (1, 6, 7, 2, 3, 1, 2, 2)),
    ] {
        let mut layer = Conv2d::<f64>::new("conv", c, o, (h, w), k, s, p, act, &mut r).unwrap();
        let g = layer.geometry();
        let x = random(n * c * h * w, &mut r);
        let weights = random(n * o * g.positions(), &mut r);
        let shape = (n, c, h, w);
        let err = check(
            &mut layer,
            &x,
            |l| l.layer_mut().params_mut().into_iter().collect(),
            |l, x| {
                dot(
                    &l.forward(dev().tensor_from_vec(x.to_vec(), shape)).as_vec(),
                    &weights,
                )
            },
            |l, x| {
                let xt = dev().tensor_from_vec(x.to_vec(), shape);
                let y = l.forward(xt.leaky_trace());
                let wt = dev().tensor_from_vec(weights.clone(), *y.shape());
                let grads = (y * wt).sum::<Rank0, _>().backward();
                grads.get(&xt).as_vec()
            },
        );
        println!("Conv2d {act:?}: max rel err {err:.2e}");
        assert!(err <= TOLERANCE, "Conv2d {act:?}: max rel err {err}");
    }
}

#[test]
fn conv_transpose2d_gradients_match_finite_differences() {
    let mut r = rng(11);
    for (act, (ci, h, w, o, k, s, p, n)) in [
        (Activation::Identity, (3, 3, 2, 2, 4, 2, 1, 2)),
        (Activation::Sigmoid, (2, 2, 2, 3, 5, 2, 0, 2)),
        (Activation::Relu, (2, 3, 3, 2, 3, 1, 0, 2)),
    ] {
        let mut layer =
            ConvTranspose2d::<f64>::new("deconv", ci, o, (h, w), k, s, p, act, &mut r).unwrap();
        let g = layer.geometry();
        let x = random(n * ci * h * w, &mut r);
        let weights = random(n * g.input_len(), &mut r);
        let shape = (n, ci, h, w);
        let err = check(
            &mut layer,
            &x,
            |l| l.layer_mut().params_mut().into_iter().collect(),
            |l, x| {
                dot(
                    &l.forward(dev().tensor_from_vec(x.to_vec(), shape)).as_vec(),
                    &weights,
                )
            },
            |l, x| {
                let xt = dev().tensor_from_vec(x.to_vec(), shape);
                let y = l.forward(xt.leaky_trace());
                let wt = dev().tensor_from_vec(weights.clone(), *y.shape());
                let grads = (y * wt).sum::<Rank0, _>().backward();
                grads.get(&xt).as_vec()
            },
        );
        println!("ConvTranspose2d {act:?}: max rel err {err:.2e}");
        assert!(
            err <= TOLERANCE,
            "ConvTranspose2d {act:?}: max rel err {err}"
        );
    }
}

#[test]
fn linear_gradients_match_finite_differences() {
    let mut r = rng(12);
    for (act, (n, inp, out)) in [
        (Activation::Identity, (1, 7, 70)),
        (Activation::Sigmoid, (4, 6, 5)),
        (Activation::Relu, (9, 8, 4)),
    ] {
        let mut layer = Linear::<f64>::new("fc", inp, out, act, &mut r);
        let x = random(n * inp, &mut r);
        let weights = random(n * out, &mut r);
        let err = check(
            &mut layer,
            &x,
            |l| l.layer_mut().params_mut().into_iter().collect(),
            |l, x| {
                dot(
                    &l.forward(dev().tensor_from_vec(x.to_vec(), (n, inp)))
                        .as_vec(),
                    &weights,
                )
            },
            |l, x| {
                let xt = dev().tensor_from_vec(x.to_vec(), (n, inp));
                let y = l.forward(xt.leaky_trace());
                let wt = dev().tensor_from_vec(weights.clone(), *y.shape());
                let grads = (y * wt).sum::<Rank0, _>().backward();
                grads.get(&xt).as_vec()
            },
        );
        println!("Linear {act:?}: max rel err {err:.2e}");
        assert!(err <= TOLERANCE, "Linear {act:?}: max rel err {err}");
    }
}

/// A conv → transposed conv → linear chain as one `Sequential` op, and the same layers chained
/// as separate dfdx ops through `flatten`, give the same gradients, matching finite differences.
#[test]
fn sequential_gradients_match_finite_differences_and_layer_by_layer() {
    let mut r = rng(13);
    let conv =
        Conv2d::<f64>::new("conv", 2, 3, (7, 7), 3, 2, 0, Activation::Sigmoid, &mut r).unwrap();
    let deconv =
        ConvTranspose2d::<f64>::new("deconv", 3, 2, (3, 3), 4, 2, 1, Activation::Relu, &mut r)
            .unwrap();
    let fc = Linear::<f64>::new("fc", 2 * 6 * 6, 4, Activation::Sigmoid, &mut r);
    let (c1, d1, f1) = (conv.clone(), deconv.clone(), fc.clone());
    let layers: Vec<Layer<f64>> = vec![conv.into(), deconv.into(), fc.into()];
    let mut seq = Sequential::new(layers).unwrap();
    let n = 3;
    let x = random(n * seq.in_len(), &mut r);
    let weights = random(n * seq.out_len(), &mut r);
    let in_len = seq.in_len();
    let err = check(
        &mut seq,
        &x,
        |s| s.params_mut(),
        |s, x| {
            dot(
                &s.forward(dev().tensor_from_vec(x.to_vec(), (n, in_len)), false)
                    .as_vec(),
                &weights,
            )
        },
        |s, x| {
            let xt = dev().tensor_from_vec(x.to_vec(), (n, in_len));
            let y = s.forward(xt.leaky_trace(), true);
            let wt = dev().tensor_from_vec(weights.clone(), *y.shape());
            let grads = (y * wt).sum::<Rank0, _>().backward();
            grads.get(&xt).as_vec()
        },
    );
    println!("Sequential: max rel err {err:.2e}");
    assert!(err <= TOLERANCE, "Sequential: max rel err {err}");

    // The same network as three dfdx ops.
    let xt = dev().tensor_from_vec(x.clone(), (n, 2, 7, 7));
    let h = d1.forward(c1.forward(xt.leaky_trace()));
    let y = f1.forward(flatten(h));
    let wt = dev().tensor_from_vec(weights.clone(), *y.shape());
    let grads = (y * wt).sum::<Rank0, _>().backward();
    let dx_layers = grads.get(&xt).as_vec();
    for p in seq.params() {
        p.zero_grad();
    }
    let xt2 = dev().tensor_from_vec(x.clone(), (n, in_len));
    let y2 = seq.forward(xt2.leaky_trace(), true);
    let wt2 = dev().tensor_from_vec(weights.clone(), *y2.shape());
    let dx_seq = (y2 * wt2).sum::<Rank0, _>().backward().get(&xt2).as_vec();
    assert_eq!(
        dx_layers, dx_seq,
        "layer-by-layer and Sequential input gradients differ"
    );
    let layer_grads: Vec<Vec<f64>> = [c1.layer(), d1.layer(), f1.layer()]
        .iter()
        .flat_map(|l| l.params())
        .map(|p| p.grad().clone())
        .collect();
    let seq_grads: Vec<Vec<f64>> = seq.params().iter().map(|p| p.grad().clone()).collect();
    assert_eq!(
        layer_grads, seq_grads,
        "layer-by-layer and Sequential parameter gradients differ"
    );
}
