//! Writing an observation to a `.npy` array or a `.png` image.

use anyhow::{bail, Context, Result};
use rlrt_core::{Obs, ObsData};
use std::path::Path;

/// Writes `obs` to `path`, as NumPy `.npy` or (for u8 `[H, W]`, `[H, W, 3]`) `.png`.
pub fn write(obs: &Obs, path: &Path) -> Result<()> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("npy") => write_npy(obs, path),
        Some("png") => write_png(obs, path),
        _ => bail!(
            "{}: the observation file must end in .npy or .png",
            path.display()
        ),
    }
}

fn write_npy(obs: &Obs, path: &Path) -> Result<()> {
    let (descr, body): (&str, Vec<u8>) = match &obs.data {
        ObsData::U8(v) => ("|u1", v.clone()),
        ObsData::F32(v) => ("<f4", v.iter().flat_map(|x| x.to_le_bytes()).collect()),
    };
    let shape = match obs.shape.len() {
        1 => format!("({},)", obs.shape[0]),
        _ => format!(
            "({})",
            obs.shape
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    // Magic (6) + version (2) + header length (2) + header + newline, padded to a multiple of 64.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(&body);
    std::fs::write(path, out).with_context(|| format!("writing {}", path.display()))
}

fn write_png(obs: &Obs, path: &Path) -> Result<()> {
    let ObsData::U8(data) = &obs.data else {
        bail!(
            "PNG output needs a u8 image; use .npy for {:?}",
            obs.dtype()
        )
    };
    let color = match obs.shape.as_slice() {
        [_, _] => png::ColorType::Grayscale,
        [_, _, 3] => png::ColorType::Rgb,
        other => bail!("PNG output needs an [H, W] or [H, W, 3] image, got {other:?}; use .npy"),
    };
    let file =
        std::fs::File::create(path).with_context(|| format!("writing {}", path.display()))?;
    let mut enc = png::Encoder::new(
        std::io::BufWriter::new(file),
        obs.shape[1] as u32,
        obs.shape[0] as u32,
    );
    enc.set_color(color);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header()?.write_image_data(data)?;
    Ok(())
}
