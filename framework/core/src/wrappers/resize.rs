use super::ObservationTransform;
use crate::obs::{Obs, ObsData};
use crate::space::{DType, Space};
use crate::Result;
use anyhow::bail;

/// Resizes u8 images (`[H, W]` or `[H, W, C]`) to `[height, width(, C)]` by area averaging
/// (each output pixel is the coverage-weighted mean of the input pixels under it, as OpenCV's
/// `INTER_AREA` for downscaling).
#[derive(Debug, Clone)]
pub struct Resize {
    height: usize,
    width: usize,
}

impl Resize {
    /// A resize to `height × width`.
    pub fn new(height: usize, width: usize) -> Result<Self> {
        anyhow::ensure!(
            height > 0 && width > 0,
            "Resize: size must be positive, got {height}x{width}"
        );
        Ok(Resize { height, width })
    }

    /// Per output index: the input indices it covers, with weights summing to 1.
    fn weights(input: usize, output: usize) -> Vec<Vec<(usize, f32)>> {
        let scale = input as f64 / output as f64;
        (0..output)
            .map(|o| {
                let (lo, hi) = (o as f64 * scale, (o + 1) as f64 * scale);
                let mut taps = Vec::new();
                let mut i = lo.floor() as usize;
                while (i as f64) < hi && i < input {
                    let cover = (hi.min(i as f64 + 1.0) - lo.max(i as f64)).max(0.0);
                    if cover > 1e-12 {
                        taps.push((i, (cover / scale) as f32));
                    }
                    i += 1;
                }
                taps
            })
            .collect()
    }

    /// Resizes one image of `h × w × c` bytes.
    pub fn resize(&self, src: &[u8], h: usize, w: usize, c: usize) -> Vec<u8> {
        let (wy, wx) = (Self::weights(h, self.height), Self::weights(w, self.width));
        let mut out = vec![0u8; self.height * self.width * c];
        let mut acc = vec![0f32; c];
        for (oy, ty) in wy.iter().enumerate() {
            for (ox, tx) in wx.iter().enumerate() {
                acc.iter_mut().for_each(|a| *a = 0.0);
                for &(iy, fy) in ty {
                    for &(ix, fx) in tx {
                        let base = (iy * w + ix) * c;
                        for (ch, a) in acc.iter_mut().enumerate() {
                            *a += fy * fx * src[base + ch] as f32;
                        }
                    }
                }
                let base = (oy * self.width + ox) * c;
                for (ch, a) in acc.iter().enumerate() {
                    out[base + ch] = a.round().clamp(0.0, 255.0) as u8;
                }
            }
        }
        out
    }

    fn out_shape(&self, shape: &[usize]) -> Result<Vec<usize>> {
        match shape.len() {
            2 => Ok(vec![self.height, self.width]),
            3 => Ok(vec![self.height, self.width, shape[2]]),
            _ => bail!("Resize needs images of shape [H, W] or [H, W, C], got {shape:?}"),
        }
    }
}

impl ObservationTransform for Resize {
    fn output_space(&self, input: &Space) -> Result<Space> {
        match input {
            Space::Box {
                dtype: DType::U8,
                shape,
                ..
            } => {
                let out = self.out_shape(shape)?;
                // One output frame, and the input rows the weights cover: a lower bound of what
                // resizing holds (later wrappers and buffers keep several frames).
                let bytes = out.iter().map(|&d| d as u128).product::<u128>();
                crate::memory::ensure_lower_bound_fits(
                    &format!(
                        "Resize({}, {}) of {shape:?} frames (one {out:?} frame)",
                        self.height, self.width
                    ),
                    bytes,
                    |available| {
                        let side = ((available / 2) as f64
                            / out.get(2).copied().unwrap_or(1) as f64)
                            .sqrt();
                        format!("frames of about {0}x{0} fit; give Resize a smaller size (e.g. Resize(64, 64))", side as u64)
                    },
                )?;
                Ok(Space::pixels(&out))
            }
            other => bail!("Resize needs u8 images, got {other:?}"),
        }
    }
    fn reset(&mut self, obs: Obs) -> Result<Obs> {
        self.step(obs)
    }
    fn step(&mut self, obs: Obs) -> Result<Obs> {
        let shape = self.out_shape(&obs.shape)?;
        let ObsData::U8(src) = &obs.data else {
            bail!("Resize needs u8 images")
        };
        let c = obs.shape.get(2).copied().unwrap_or(1);
        Ok(Obs::u8(
            &shape,
            self.resize(src, obs.shape[0], obs.shape[1], c),
        ))
    }
}
