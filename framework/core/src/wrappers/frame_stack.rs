use super::ObservationTransform;
use crate::obs::{Obs, ObsData};
use crate::space::Space;
use crate::Result;
use anyhow::bail;
use std::collections::VecDeque;

/// Stacks the last `k` observations into one `[k, ...]` observation, oldest first. At the start
/// of an episode the first observation fills the whole stack (as Gymnasium's `FrameStackObservation`
/// with `padding_type="reset"`), so a stack never mixes two episodes.
#[derive(Debug, Clone)]
pub struct FrameStack {
    k: usize,
    frames: VecDeque<Obs>,
}

impl FrameStack {
    /// A stack of `k ≥ 1` observations.
    pub fn new(k: usize) -> Result<Self> {
        anyhow::ensure!(k >= 1, "FrameStack: k must be at least 1, got {k}");
        Ok(FrameStack {
            k,
            frames: VecDeque::with_capacity(k),
        })
    }

    fn stacked(&self) -> Obs {
        let inner = &self.frames[0].shape;
        let mut shape = vec![self.k];
        shape.extend_from_slice(inner);
        let data = match &self.frames[0].data {
            ObsData::U8(_) => ObsData::U8(
                self.frames
                    .iter()
                    .flat_map(|f| f.as_u8().unwrap_or(&[]).iter().copied())
                    .collect(),
            ),
            ObsData::F32(_) => ObsData::F32(
                self.frames
                    .iter()
                    .flat_map(|f| f.as_f32().unwrap_or(&[]).iter().copied())
                    .collect(),
            ),
        };
        Obs { shape, data }
    }
}

impl ObservationTransform for FrameStack {
    fn output_space(&self, input: &Space) -> Result<Space> {
        match input {
            Space::Box {
                dtype,
                shape,
                low,
                high,
                elementwise,
            } => {
                let mut stacked = vec![self.k];
                stacked.extend_from_slice(shape);
                Ok(Space::Box {
                    dtype: *dtype,
                    shape: stacked,
                    low: *low,
                    high: *high,
                    // Every frame of the stack has the bounds of one frame.
                    elementwise: elementwise.as_ref().map(|b| crate::space::ElementBounds {
                        low: b.low.repeat(self.k),
                        high: b.high.repeat(self.k),
                    }),
                })
            }
            Space::Discrete(_) => bail!("FrameStack needs Box observations, got {input:?}"),
        }
    }
    fn reset(&mut self, obs: Obs) -> Result<Obs> {
        self.frames.clear();
        for _ in 0..self.k {
            self.frames.push_back(obs.clone());
        }
        Ok(self.stacked())
    }
    fn step(&mut self, obs: Obs) -> Result<Obs> {
        if self.frames.is_empty() {
            return self.reset(obs);
        }
        if obs.shape != self.frames[0].shape || obs.dtype() != self.frames[0].dtype() {
            bail!(
                "FrameStack: observation shape changed from {:?} to {:?}",
                self.frames[0].shape,
                obs.shape
            );
        }
        self.frames.pop_front();
        self.frames.push_back(obs);
        Ok(self.stacked())
    }
}
