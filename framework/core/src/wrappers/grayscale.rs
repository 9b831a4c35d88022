use super::ObservationTransform;
use crate::obs::{Obs, ObsData};
use crate::space::{DType, Space};
use crate::Result;
use anyhow::bail;

/// RGB `[H, W, 3]` u8 to luminance `[H, W]` u8 with ITU-R 601 weights (as OpenCV's
/// `COLOR_RGB2GRAY`, which Gymnasium's `GrayscaleObservation` uses).
#[derive(Debug, Clone, Default)]
pub struct Grayscale;

impl Grayscale {
    /// Converts one RGB image (`[H, W, 3]` u8, row-major) to gray.
    pub fn convert(rgb: &[u8]) -> Vec<u8> {
        rgb.chunks_exact(3)
            .map(|p| {
                // Fixed point as OpenCV: 0.299, 0.587, 0.114 scaled by 2^14, rounded.
                let v = 4899 * p[0] as u32 + 9617 * p[1] as u32 + 1868 * p[2] as u32;
                ((v + (1 << 13)) >> 14) as u8
            })
            .collect()
    }
}

impl ObservationTransform for Grayscale {
    fn output_space(&self, input: &Space) -> Result<Space> {
        match input {
            Space::Box {
                dtype: DType::U8,
                shape,
                ..
            } if shape.len() == 3 && shape[2] == 3 => Ok(Space::pixels(&shape[..2])),
            other => bail!("Grayscale needs RGB images ([H, W, 3] u8), got {other:?}"),
        }
    }
    fn reset(&mut self, obs: Obs) -> Result<Obs> {
        self.step(obs)
    }
    fn step(&mut self, obs: Obs) -> Result<Obs> {
        match &obs.data {
            ObsData::U8(rgb) if obs.shape.len() == 3 && obs.shape[2] == 3 => {
                Ok(Obs::u8(&obs.shape[..2], Grayscale::convert(rgb)))
            }
            _ => bail!(
                "Grayscale needs RGB images ([H, W, 3] u8), got shape {:?}",
                obs.shape
            ),
        }
    }
}
