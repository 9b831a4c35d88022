//! An LSTM layer with hand-written backpropagation through time.
//!
//! Gates in PyTorch's order `i, f, g, o`:
//! `[i f g o] = [σ σ tanh σ](x_t W_x + h_{t−1} W_h + b)`, `c_t = f ⊙ c_{t−1} + i ⊙ g`,
//! `h_t = o ⊙ tanh(c_t)`. Weights are row-major `W_x: input × 4H`, `W_h: H × 4H`, `b: 4H`
//! (the transpose of PyTorch's `weight_ih_l0` / `weight_hh_l0`, with its two biases summed).
//!
//! [`Lstm::forward`] runs a batch of sequences (time-major, `[T, B, input]`) from a zero state and
//! keeps what [`Lstm::backward`] needs; [`Lstm::step`] advances a single state for acting.
//! Generic over `f32` (training) and `f64` (gradient checks).

use rlrt_nn::kernels::gemm::{matmul as mm, Layout};
use rlrt_nn::Float;

/// LSTM weights.
#[derive(Debug, Clone, PartialEq)]
pub struct Lstm<E> {
    /// Input width.
    pub input: usize,
    /// Hidden (and cell) width `H`.
    pub hidden: usize,
    /// Input weights, `input × 4H`, row-major.
    pub wx: Vec<E>,
    /// Recurrent weights, `H × 4H`, row-major.
    pub wh: Vec<E>,
    /// Bias, `4H`.
    pub b: Vec<E>,
}

/// Gradients of an [`Lstm`]'s weights (same shapes).
#[derive(Debug, Clone, PartialEq)]
pub struct LstmGrads<E> {
    /// `∂L/∂W_x`.
    pub wx: Vec<E>,
    /// `∂L/∂W_h`.
    pub wh: Vec<E>,
    /// `∂L/∂b`.
    pub b: Vec<E>,
}

/// What [`Lstm::forward`] keeps for the backward pass.
#[derive(Debug, Clone)]
pub struct LstmTape<E> {
    /// Sequence length.
    pub steps: usize,
    /// Batch size.
    pub batch: usize,
    /// The inputs, `[T, B, input]`.
    x: Vec<E>,
    /// Activated gates `[T, B, 4H]`.
    gates: Vec<E>,
    /// Cell states `[T + 1, B, H]` (index 0 is the zero initial state).
    c: Vec<E>,
    /// Hidden states `[T + 1, B, H]` (index 0 is the zero initial state).
    h: Vec<E>,
}

impl<E> LstmTape<E> {
    /// The hidden states `h_1 … h_T`, `[T, B, H]`.
    pub fn outputs(&self) -> &[E] {
        let bh = self.h.len() / (self.steps + 1);
        &self.h[bh..]
    }
}

/// The recurrent state of one sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct LstmState<E> {
    /// Hidden state `h`.
    pub h: Vec<E>,
    /// Cell state `c`.
    pub c: Vec<E>,
}

impl<E: Float> LstmState<E> {
    /// The zero state of width `hidden`.
    pub fn zeros(hidden: usize) -> Self {
        LstmState {
            h: vec![E::ZERO; hidden],
            c: vec![E::ZERO; hidden],
        }
    }
}

fn tanh<E: Float>(x: E) -> E {
    E::cast(x.as_f64().tanh())
}

impl<E: Float> Lstm<E> {
    /// Weights drawn by `init(fan)` (e.g. uniform in `±1/√H`, PyTorch's default).
    pub fn new(input: usize, hidden: usize, mut init: impl FnMut() -> E) -> Self {
        let g = 4 * hidden;
        Lstm {
            input,
            hidden,
            wx: (0..input * g).map(|_| init()).collect(),
            wh: (0..hidden * g).map(|_| init()).collect(),
            b: (0..g).map(|_| init()).collect(),
        }
    }

    /// Zero gradients of this layer's shapes.
    pub fn zero_grads(&self) -> LstmGrads<E> {
        LstmGrads {
            wx: vec![E::ZERO; self.wx.len()],
            wh: vec![E::ZERO; self.wh.len()],
            b: vec![E::ZERO; self.b.len()],
        }
    }

    /// Activates pre-activations `z` (`4H`) in place and returns the new `(c, h)` from `c_prev`.
    fn cell(&self, z: &mut [E], c_prev: &[E], c: &mut [E], h: &mut [E]) {
        let hd = self.hidden;
        for j in 0..hd {
            let i = z[j].sigmoid();
            let f = z[hd + j].sigmoid();
            let g = tanh(z[2 * hd + j]);
            let o = z[3 * hd + j].sigmoid();
            z[j] = i;
            z[hd + j] = f;
            z[2 * hd + j] = g;
            z[3 * hd + j] = o;
            c[j] = f * c_prev[j] + i * g;
            h[j] = o * tanh(c[j]);
        }
    }

    /// Runs `batch` sequences of `steps` inputs (`x` is `[T, B, input]`) from the zero state.
    pub fn forward(&self, x: &[E], steps: usize, batch: usize) -> LstmTape<E> {
        let (hd, g) = (self.hidden, 4 * self.hidden);
        assert_eq!(
            x.len(),
            steps * batch * self.input,
            "Lstm::forward: input size"
        );
        let mut gates = vec![E::ZERO; steps * batch * g];
        for row in gates.chunks_exact_mut(g) {
            row.copy_from_slice(&self.b);
        }
        mm(
            (steps * batch, g, self.input),
            &mut gates,
            Layout::row_major(g),
            true,
            x,
            Layout::row_major(self.input),
            &self.wx,
            Layout::row_major(g),
        );
        let bh = batch * hd;
        let mut c = vec![E::ZERO; (steps + 1) * bh];
        let mut h = vec![E::ZERO; (steps + 1) * bh];
        for t in 0..steps {
            let z = &mut gates[t * batch * g..(t + 1) * batch * g];
            let (h_prev, h_next) = h.split_at_mut((t + 1) * bh);
            let h_prev = &h_prev[t * bh..];
            mm(
                (batch, g, hd),
                z,
                Layout::row_major(g),
                true,
                h_prev,
                Layout::row_major(hd),
                &self.wh,
                Layout::row_major(g),
            );
            let (c_prev, c_next) = c.split_at_mut((t + 1) * bh);
            let c_prev = &c_prev[t * bh..];
            for b in 0..batch {
                self.cell(
                    &mut z[b * g..(b + 1) * g],
                    &c_prev[b * hd..(b + 1) * hd],
                    &mut c_next[b * hd..(b + 1) * hd],
                    &mut h_next[b * hd..(b + 1) * hd],
                );
            }
        }
        LstmTape {
            steps,
            batch,
            x: x.to_vec(),
            gates,
            c,
            h,
        }
    }

    /// Backpropagates `dh` (`∂L/∂h_t`, `[T, B, H]`) through the whole sequence, adding the weight
    /// gradients into `grads`.
    pub fn backward(&self, tape: &LstmTape<E>, dh: &[E], grads: &mut LstmGrads<E>) {
        let (hd, g) = (self.hidden, 4 * self.hidden);
        let (steps, batch) = (tape.steps, tape.batch);
        let bh = batch * hd;
        assert_eq!(dh.len(), steps * bh, "Lstm::backward: dh size");
        let mut dz = vec![E::ZERO; steps * batch * g];
        let mut dh_next = vec![E::ZERO; bh];
        let mut dc_next = vec![E::ZERO; bh];
        for t in (0..steps).rev() {
            let gates = &tape.gates[t * batch * g..(t + 1) * batch * g];
            let c_prev = &tape.c[t * bh..(t + 1) * bh];
            let c = &tape.c[(t + 1) * bh..(t + 2) * bh];
            let dzt = &mut dz[t * batch * g..(t + 1) * batch * g];
            for b in 0..batch {
                for j in 0..hd {
                    let k = b * hd + j;
                    let gi = b * g;
                    let (i, f, gg, o) = (
                        gates[gi + j],
                        gates[gi + hd + j],
                        gates[gi + 2 * hd + j],
                        gates[gi + 3 * hd + j],
                    );
                    let tc = tanh(c[k]);
                    let dhk = dh[t * bh + k] + dh_next[k];
                    let one = E::cast(1.0);
                    let dc = dc_next[k] + dhk * o * (one - tc * tc);
                    dzt[gi + j] = dc * gg * i * (one - i);
                    dzt[gi + hd + j] = dc * c_prev[k] * f * (one - f);
                    dzt[gi + 2 * hd + j] = dc * i * (one - gg * gg);
                    dzt[gi + 3 * hd + j] = dhk * tc * o * (one - o);
                    dc_next[k] = dc * f;
                }
            }
            // dW_h += h_{t−1}ᵀ dz_t; dh_{t−1} = dz_t W_hᵀ.
            let h_prev = &tape.h[t * bh..(t + 1) * bh];
            mm(
                (hd, g, batch),
                &mut grads.wh,
                Layout::row_major(g),
                true,
                h_prev,
                Layout::col_major(hd),
                dzt,
                Layout::row_major(g),
            );
            mm(
                (batch, hd, g),
                &mut dh_next,
                Layout::row_major(hd),
                false,
                dzt,
                Layout::row_major(g),
                &self.wh,
                Layout::col_major(g),
            );
        }
        // dW_x += Xᵀ dZ over all steps at once; db += column sums of dZ.
        mm(
            (self.input, g, steps * batch),
            &mut grads.wx,
            Layout::row_major(g),
            true,
            &tape.x,
            Layout::col_major(self.input),
            &dz,
            Layout::row_major(g),
        );
        for row in dz.chunks_exact(g) {
            for (acc, v) in grads.b.iter_mut().zip(row) {
                *acc += *v;
            }
        }
    }

    /// Advances one sequence's `state` by input `x`.
    pub fn step(&self, x: &[E], state: &mut LstmState<E>) {
        let (hd, g) = (self.hidden, 4 * self.hidden);
        assert_eq!(x.len(), self.input, "Lstm::step: input size");
        let mut z = self.b.clone();
        mm(
            (1, g, self.input),
            &mut z,
            Layout::row_major(g),
            true,
            x,
            Layout::row_major(self.input),
            &self.wx,
            Layout::row_major(g),
        );
        mm(
            (1, g, hd),
            &mut z,
            Layout::row_major(g),
            true,
            &state.h,
            Layout::row_major(hd),
            &self.wh,
            Layout::row_major(g),
        );
        let c_prev = state.c.clone();
        self.cell(&mut z, &c_prev, &mut state.c, &mut state.h);
    }
}
