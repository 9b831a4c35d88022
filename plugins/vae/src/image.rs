//! Frame layouts and pictures: `[64, 64, 3]` bytes (how `Resize(64, 64)` leaves a frame) to the
//! VAE's `3 × 64 × 64` floats in `[0, 1]` and back, and the PNGs a fit writes.

use rlrt_core::{Obs, Result};
use rlrt_nn::nets::{VAE_IMAGE_CHANNELS, VAE_IMAGE_SIZE};
use std::io::BufWriter;
use std::path::Path;

/// Bytes of one frame: `64 · 64 · 3`.
pub const FRAME_BYTES: usize = VAE_IMAGE_SIZE * VAE_IMAGE_SIZE * VAE_IMAGE_CHANNELS;

/// The frame shape the VAE takes, `[64, 64, 3]` (height, width, RGB).
pub fn frame_shape() -> [usize; 3] {
    [VAE_IMAGE_SIZE, VAE_IMAGE_SIZE, VAE_IMAGE_CHANNELS]
}

/// Appends one `[64, 64, 3]` byte frame to `out` as `3 × 64 × 64` floats in `[0, 1]`.
pub fn push_chw(hwc: &[u8], out: &mut Vec<f32>) {
    debug_assert_eq!(hwc.len(), FRAME_BYTES);
    let plane = VAE_IMAGE_SIZE * VAE_IMAGE_SIZE;
    let start = out.len();
    out.resize(start + FRAME_BYTES, 0.0);
    let dst = &mut out[start..];
    for (p, px) in hwc.chunks_exact(VAE_IMAGE_CHANNELS).enumerate() {
        for (c, &v) in px.iter().enumerate() {
            dst[c * plane + p] = v as f32 / 255.0;
        }
    }
}

/// One `3 × 64 × 64` float image in `[0, 1]` as `[64, 64, 3]` bytes.
pub fn to_hwc(chw: &[f32]) -> Vec<u8> {
    let plane = VAE_IMAGE_SIZE * VAE_IMAGE_SIZE;
    let mut out = vec![0u8; FRAME_BYTES];
    for p in 0..plane {
        for c in 0..VAE_IMAGE_CHANNELS {
            out[p * VAE_IMAGE_CHANNELS + c] =
                (chw[c * plane + p] * 255.0).round().clamp(0.0, 255.0) as u8;
        }
    }
    out
}

/// Checks that `obs` is a `[64, 64, 3]` byte frame and returns its bytes.
pub fn frame_bytes(obs: &Obs) -> Result<&[u8]> {
    let want = frame_shape();
    match obs.as_u8() {
        Some(b) if obs.shape == want => Ok(b),
        _ => rlrt_core::anyhow::bail!(
            "the VAE encodes {want:?} byte frames, got a {:?} {:?} observation; put `Resize(64, 64)` before it",
            obs.dtype(),
            obs.shape
        ),
    }
}

/// Writes an RGB image of `width × height` pixels.
pub fn write_png(path: &Path, width: usize, height: usize, rgb: &[u8]) -> Result<()> {
    let file = std::fs::File::create(path)?;
    let mut enc = png::Encoder::new(BufWriter::new(file), width as u32, height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header()?.write_image_data(rgb)?;
    Ok(())
}

/// Writes rows of `[64, 64, 3]` frames as one picture, each frame drawn `scale` times larger,
/// with a 2-pixel gray gap between frames.
pub fn write_grid(path: &Path, rows: &[Vec<Vec<u8>>], scale: usize) -> Result<()> {
    let cols = rows.iter().map(Vec::len).max().unwrap_or(0).max(1);
    let (gap, cell) = (2, VAE_IMAGE_SIZE * scale);
    let width = cols * (cell + gap) + gap;
    let height = rows.len().max(1) * (cell + gap) + gap;
    let mut rgb = vec![128u8; width * height * 3];
    for (r, row) in rows.iter().enumerate() {
        for (c, frame) in row.iter().enumerate() {
            let (x0, y0) = (gap + c * (cell + gap), gap + r * (cell + gap));
            for y in 0..cell {
                for x in 0..cell {
                    let src = ((y / scale) * VAE_IMAGE_SIZE + x / scale) * 3;
                    let dst = ((y0 + y) * width + x0 + x) * 3;
                    rgb[dst..dst + 3].copy_from_slice(&frame[src..src + 3]);
                }
            }
        }
    }
    write_png(path, width, height, &rgb)
}

/// Draws `series` (one value per point, in order) as lines on white, each scaled between its own
/// minimum and maximum so their shapes compare; no axes text (see `loss.csv` for the numbers).
pub fn write_curves(path: &Path, series: &[(&[f64], [u8; 3])]) -> Result<()> {
    let (width, height, margin) = (640usize, 360usize, 12usize);
    let mut rgb = vec![255u8; width * height * 3];
    let mut plot = |x: usize, y: usize, color: [u8; 3]| {
        if x < width && y < height {
            let i = (y * width + x) * 3;
            rgb[i..i + 3].copy_from_slice(&color);
        }
    };
    for x in margin..width - margin {
        plot(x, height - margin, [0, 0, 0]);
    }
    for y in margin..=height - margin {
        plot(margin, y, [0, 0, 0]);
    }
    for (values, color) in series {
        let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        if values.len() < 2 || finite.is_empty() {
            continue;
        }
        let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let span = (hi - lo).max(1e-12);
        let (w, h) = ((width - 2 * margin) as f64, (height - 2 * margin) as f64);
        let point = |i: usize, v: f64| {
            let x = margin as f64 + w * i as f64 / (values.len() - 1) as f64;
            let y = (height - margin) as f64 - h * (v - lo) / span;
            (x, y)
        };
        for i in 1..values.len() {
            let (a, b) = (values[i - 1], values[i]);
            if !a.is_finite() || !b.is_finite() {
                continue;
            }
            let ((x0, y0), (x1, y1)) = (point(i - 1, a), point(i, b));
            let n = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as usize).max(1);
            for s in 0..=n {
                let t = s as f64 / n as f64;
                plot(
                    (x0 + t * (x1 - x0)).round() as usize,
                    (y0 + t * (y1 - y0)).round() as usize,
                    *color,
                );
            }
        }
    }
    write_png(path, width, height, &rgb)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chw_round_trip_keeps_every_byte() {
        let hwc: Vec<u8> = (0..FRAME_BYTES).map(|i| (i * 7 % 256) as u8).collect();
        let mut chw = Vec::new();
        push_chw(&hwc, &mut chw);
        assert_eq!(chw.len(), FRAME_BYTES);
        // Pixel 1's green is element 1·3 + 1 of the bytes and lands in plane 1 at index 1.
        assert_eq!(chw[64 * 64 + 1], hwc[4] as f32 / 255.0);
        assert_eq!(to_hwc(&chw), hwc);
    }
}
