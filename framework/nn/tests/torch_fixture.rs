//! Values and gradients against PyTorch's `F.conv2d` / `F.conv_transpose2d` in f64, from the
//! fixture `fixtures/torch_conv.safetensors` (made by `fixtures/make_torch_fixture.py`).

use ::safetensors::SafeTensors;
use rlrt_nn::dfdx::prelude::*;
use rlrt_nn::{Activation, Conv2d, ConvTranspose2d, Param};

const FIXTURE: &[u8] = include_bytes!("fixtures/torch_conv.safetensors");
const TOLERANCE: f64 = 1e-12;

struct Case {
    shape: Vec<usize>,
    tensors: Vec<(String, Vec<usize>, Vec<f64>)>,
}

impl Case {
    fn get(&self, key: &str) -> &[f64] {
        &self
            .tensors
            .iter()
            .find(|(k, _, _)| k == key)
            .unwrap_or_else(|| panic!("fixture lacks {key}"))
            .2
    }
    fn shape_of(&self, key: &str) -> &[usize] {
        &self.tensors.iter().find(|(k, _, _)| k == key).unwrap().1
    }
}

fn load_case(st: &SafeTensors, name: &str) -> Option<Case> {
    let mut tensors = Vec::new();
    for key in ["x", "w", "b", "r", "y", "gx", "gw", "gb", "meta"] {
        let view = st.tensor(&format!("{name}.{key}")).ok()?;
        let data = view
            .data()
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().unwrap()))
            .collect();
        tensors.push((key.to_string(), view.shape().to_vec(), data));
    }
    let shape = tensors[0].1.clone();
    Some(Case { shape, tensors })
}

fn set(p: &mut Param<f64>, v: &[f64]) {
    assert_eq!(p.len(), v.len());
    p.value_mut().copy_from_slice(v);
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Runs `forward` on the case's x with a tape; returns y and the input gradient of Σ y ⊙ r.
fn run(
    case: &Case,
    forward: impl Fn(
        Tensor<(usize, usize, usize, usize), f64, Cpu, OwnedTape<f64, Cpu>>,
    ) -> Tensor<(usize, usize, usize, usize), f64, Cpu, OwnedTape<f64, Cpu>>,
) -> [Vec<f64>; 2] {
    let dev = Cpu::default();
    let s = &case.shape;
    let x = dev.tensor_from_vec(case.get("x").to_vec(), (s[0], s[1], s[2], s[3]));
    let y = forward(x.leaky_trace());
    let yv = y.as_vec();
    let r = dev.tensor_from_vec(case.get("r").to_vec(), *y.shape());
    let grads = (y * r).sum::<Rank0, _>().backward();
    [yv, grads.get(&x).as_vec()]
}

fn check(case: &Case, name: &str, got: [Vec<f64>; 4]) {
    for (key, g) in ["y", "gx", "gw", "gb"].iter().zip(got) {
        let err = max_abs_diff(&g, case.get(key));
        assert!(
            err < TOLERANCE,
            "{name}.{key}: max abs diff {err} against PyTorch"
        );
    }
}

#[test]
fn conv2d_matches_pytorch() {
    let st = SafeTensors::deserialize(FIXTURE).unwrap();
    let mut cases = 0;
    while let Some(case) = load_case(&st, &format!("conv{cases}")) {
        let (s, w) = (case.shape.clone(), case.shape_of("w").to_vec());
        let meta = case.get("meta");
        let (stride, pad) = (meta[0] as usize, meta[1] as usize);
        let mut conv = Conv2d::<f64>::new(
            "c",
            s[1],
            w[0],
            (s[2], s[3]),
            w[2],
            stride,
            pad,
            Activation::Identity,
            &mut rand::thread_rng(),
        )
        .unwrap();
        let [pw, pb] = conv.layer_mut().params_mut();
        set(pw, case.get("w"));
        set(pb, case.get("b"));
        let [y, gx] = run(&case, |x| conv.forward(x));
        let got = [
            y,
            gx,
            conv.layer().weight().grad().clone(),
            conv.layer().bias().grad().clone(),
        ];
        check(&case, &format!("conv{cases}"), got);
        cases += 1;
    }
    assert_eq!(cases, 4, "fixture should hold 4 conv cases");
}

#[test]
fn conv_transpose2d_matches_pytorch() {
    let st = SafeTensors::deserialize(FIXTURE).unwrap();
    let mut cases = 0;
    while let Some(case) = load_case(&st, &format!("convt{cases}")) {
        let (s, w) = (case.shape.clone(), case.shape_of("w").to_vec());
        let meta = case.get("meta");
        let (stride, pad) = (meta[0] as usize, meta[1] as usize);
        let mut deconv = ConvTranspose2d::<f64>::new(
            "d",
            s[1],
            w[1],
            (s[2], s[3]),
            w[2],
            stride,
            pad,
            Activation::Identity,
            &mut rand::thread_rng(),
        )
        .unwrap();
        let [pw, pb] = deconv.layer_mut().params_mut();
        set(pw, case.get("w"));
        set(pb, case.get("b"));
        let [y, gx] = run(&case, |x| deconv.forward(x));
        let got = [
            y,
            gx,
            deconv.layer().weight().grad().clone(),
            deconv.layer().bias().grad().clone(),
        ];
        check(&case, &format!("convt{cases}"), got);
        cases += 1;
    }
    assert_eq!(cases, 4, "fixture should hold 4 transposed-conv cases");
}
