//! Adam (Kingma & Ba 2015) as in `torch.optim.Adam`, over plain buffers ([`Adam::step_buffers`])
//! or [`Param`]s ([`Adam::step`]), with its moments exposed so a checkpoint can store them and a
//! resumed run continues bit for bit.

use super::ELEMENTWISE_CHUNK;
use crate::checkpoint::Tensors;
use crate::param::Param;
use crate::threads;

/// Adam's hyper-parameters (PyTorch's defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamConfig {
    /// Learning rate.
    pub lr: f32,
    /// Decay of the first moment.
    pub beta1: f32,
    /// Decay of the second moment.
    pub beta2: f32,
    /// Added to the denominator.
    pub eps: f32,
}

impl Default for AdamConfig {
    fn default() -> AdamConfig {
        AdamConfig {
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
}

/// Adam's state: the step count and, per parameter buffer, the two moment estimates (with the
/// parameters' names when it steps [`Param`]s, for checkpoints).
#[derive(Debug, Clone)]
pub struct Adam {
    /// Hyper-parameters (may be changed between steps).
    pub cfg: AdamConfig,
    step: u64,
    names: Vec<String>,
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
}

impl Adam {
    /// A fresh optimiser (moments are allocated on the first step).
    pub fn new(cfg: AdamConfig) -> Adam {
        Adam {
            cfg,
            step: 0,
            names: Vec::new(),
            m: Vec::new(),
            v: Vec::new(),
        }
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// One update of every parameter from its accumulated gradient (gradients are left as they
    /// are: zero them before the next backward pass). The parameter list must be the same, in the
    /// same order, at every step.
    pub fn step(&mut self, params: &mut [&mut Param<f32>]) {
        if self.names.is_empty() {
            self.names = params.iter().map(|p| p.name().to_string()).collect();
        }
        assert!(
            self.names.len() == params.len()
                && self
                    .names
                    .iter()
                    .zip(params.iter())
                    .all(|(n, p)| n == p.name()),
            "Adam: the parameter list changed"
        );
        let shared: Vec<_> = params.iter().map(|p| p.shared_grad()).collect();
        let guards: Vec<_> = shared
            .iter()
            .map(|g| g.lock().unwrap_or_else(|e| e.into_inner()))
            .collect();
        let grads: Vec<&[f32]> = guards.iter().map(|g| g.as_slice()).collect();
        let mut values: Vec<&mut [f32]> = params.iter_mut().map(|p| p.value_mut()).collect();
        self.step_buffers(&mut values, &grads);
    }

    /// One update of each buffer `params[i]` from its gradient `grads[i]`: the Adam update. The
    /// buffers must have the same lengths, in the same order, at every step.
    pub fn step_buffers(&mut self, params: &mut [&mut [f32]], grads: &[&[f32]]) {
        assert_eq!(params.len(), grads.len(), "Adam: one gradient per buffer");
        if self.m.is_empty() {
            self.m = params.iter().map(|p| vec![0.0; p.len()]).collect();
            self.v = self.m.clone();
        }
        assert_eq!(
            self.m.len(),
            params.len(),
            "Adam: the parameter list changed"
        );
        self.step += 1;
        let AdamConfig {
            lr,
            beta1,
            beta2,
            eps,
        } = self.cfg;
        let bias1 = 1.0 - (beta1 as f64).powi(self.step as i32);
        let bias2 = 1.0 - (beta2 as f64).powi(self.step as i32);
        let step_size = (lr as f64 / bias1) as f32;
        let bias2_sqrt = bias2.sqrt() as f32;
        for (((w, g), m), v) in params
            .iter_mut()
            .zip(grads)
            .zip(&mut self.m)
            .zip(&mut self.v)
        {
            assert!(
                w.len() == m.len() && g.len() == m.len(),
                "Adam: a buffer changed its length"
            );
            // One pass over (w, m, v, g), in chunks spread over the worker threads.
            let chunks: Vec<_> = w
                .chunks_mut(ELEMENTWISE_CHUNK)
                .zip(m.chunks_mut(ELEMENTWISE_CHUNK))
                .zip(v.chunks_mut(ELEMENTWISE_CHUNK))
                .zip(g.chunks(ELEMENTWISE_CHUNK))
                .collect();
            threads::map(chunks, |(((w, m), v), g)| {
                for (((w, m), v), g) in w.iter_mut().zip(m).zip(v).zip(g) {
                    *m = beta1 * *m + (1.0 - beta1) * g;
                    *v = beta2 * *v + (1.0 - beta2) * g * g;
                    *w -= step_size * *m / (v.sqrt() / bias2_sqrt + eps);
                }
            });
        }
    }

    /// Writes the step count and the moments into `out` as `{prefix}.m.{param}`,
    /// `{prefix}.v.{param}` and metadata `{prefix}.step`.
    pub fn to_tensors(&self, prefix: &str, shapes: &[&Param<f32>], out: &mut Tensors) {
        out.set_metadata(&format!("{prefix}.step"), &self.step.to_string());
        for (i, name) in self.names.iter().enumerate() {
            let shape = shapes
                .iter()
                .find(|p| p.name() == name)
                .map(|p| p.shape().to_vec())
                .unwrap_or_else(|| vec![self.m[i].len()]);
            out.insert(&format!("{prefix}.m.{name}"), &shape, self.m[i].clone());
            out.insert(&format!("{prefix}.v.{name}"), &shape, self.v[i].clone());
        }
    }

    /// Restores the state written by [`Adam::to_tensors`] for the given parameters.
    pub fn load_tensors(
        &mut self,
        prefix: &str,
        params: &[&Param<f32>],
        from: &Tensors,
    ) -> anyhow::Result<()> {
        let step: u64 = from
            .metadata(&format!("{prefix}.step"))
            .ok_or_else(|| anyhow::anyhow!("checkpoint has no {prefix}.step"))?
            .parse()?;
        self.step = step;
        self.names = params.iter().map(|p| p.name().to_string()).collect();
        self.m.clear();
        self.v.clear();
        if step == 0 {
            self.names.clear();
            return Ok(());
        }
        for p in params {
            self.m.push(
                from.get_like(&format!("{prefix}.m.{}", p.name()), p.shape())?
                    .to_vec(),
            );
            self.v.push(
                from.get_like(&format!("{prefix}.v.{}", p.name()), p.shape())?
                    .to_vec(),
            );
        }
        Ok(())
    }
}
