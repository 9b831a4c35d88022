//! The shaping strip: frames of one greedy episode in a row, each with the abstraction's value
//! `V(Z(s))` and the shaping `F` of its step written under it, above a chart of both over the
//! whole episode — what the abstraction values, as a user sees it.

use crate::plot::{centred, count_format, count_ticks, register_font, tick_format, PALETTE};
use anyhow::{anyhow, ensure, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// One frame of the strip.
pub struct StripFrame {
    /// The episode step it shows (0: the first state).
    pub step: usize,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// RGB pixels, row-major.
    pub rgb: Vec<u8>,
}

/// Pixels per frame pixel.
const SCALE: u32 = 2;
const MARGIN: u32 = 8;
const TITLE: u32 = 56;
const CAPTION: u32 = 46;
const CHART: u32 = 300;

/// What drawing into a bitmap returns.
type Drawn = DrawResult<(), BitMapBackend<'static>>;

/// A part of the strip's bitmap.
type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Draws the strip into `path` (PNG): `frames` in a row with `values[step]` and `shaping[step]`
/// under each, and below them both series over every step of the episode (`values[t]` is
/// `V(Z(s_t))`, `shaping[t]` the `F` of the step from `s_t`).
pub fn shaping_strip(
    path: &Path,
    title: &str,
    frames: &[StripFrame],
    values: &[f64],
    shaping: &[f64],
) -> Result<()> {
    ensure!(!frames.is_empty(), "no frames to draw");
    ensure!(!values.is_empty(), "no values to draw");
    for (i, f) in frames.iter().enumerate() {
        ensure!(
            f.rgb.len() == (f.width * f.height * 3) as usize,
            "frame {i}: {} bytes for {}×{} RGB",
            f.rgb.len(),
            f.width,
            f.height
        );
    }
    register_font();
    let cell = frames.iter().map(|f| f.width).max().unwrap_or(1) * SCALE + MARGIN;
    let width = (cell * frames.len() as u32 + MARGIN).max(900);
    let frame_h = frames.iter().map(|f| f.height).max().unwrap_or(1) * SCALE;
    let height = TITLE + frame_h + CAPTION + CHART;
    let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
    let drawn = draw_strip(&root, title, frames, (values, shaping), (cell, frame_h));
    drawn.map_err(|e| anyhow!("drawing {}: {e}", path.display()))
}

/// The strip of [`shaping_strip`] on `root`: heading, frames in cells `cell` pixels wide and
/// `frame_h` high, and a chart of each series.
fn draw_strip(
    root: &Area<'_>,
    title: &str,
    frames: &[StripFrame],
    (values, shaping): (&[f64], &[f64]),
    (cell, frame_h): (u32, u32),
) -> Drawn {
    root.fill(&WHITE)?;
    let width = root.dim_in_pixel().0;
    root.draw(&Text::new(
        title.to_string(),
        ((width / 2) as i32, 8),
        centred(22, BLACK),
    ))?;
    root.draw(&Text::new(
        "frames of one greedy episode; under each: its step, V(Z(s)) and the shaping F of that step",
        ((width / 2) as i32, 34),
        centred(15, RGBColor(70, 70, 70)),
    ))?;
    for (i, f) in frames.iter().enumerate() {
        let x0 = MARGIN + i as u32 * cell;
        draw_frame(root, f, x0)?;
        let v = values.get(f.step).copied().unwrap_or(f64::NAN);
        let s = shaping.get(f.step).copied().unwrap_or(f64::NAN);
        draw_caption(root, f, x0, frame_h, (v, s))?;
    }
    let (_, body) = root.split_vertically(TITLE + frame_h + CAPTION);
    let (left, right) = body.split_horizontally(width / 2);
    let marks: Vec<usize> = frames.iter().map(|f| f.step).collect();
    draw_over_episode(&left, values, "V(Z(s))", PALETTE[0], &marks)?;
    draw_over_episode(&right, shaping, "F", PALETTE[1], &marks)?;
    root.present()
}

/// The pixels of frame `f`, scaled by [`SCALE`], with their left edge at `x0`.
fn draw_frame(root: &Area<'_>, f: &StripFrame, x0: u32) -> Drawn {
    for y in 0..f.height * SCALE {
        for x in 0..f.width * SCALE {
            let p = (((y / SCALE) * f.width + x / SCALE) * 3) as usize;
            let c = RGBColor(f.rgb[p], f.rgb[p + 1], f.rgb[p + 2]);
            root.draw_pixel(((x0 + x) as i32, (TITLE + y) as i32), &c)?;
        }
    }
    Ok(())
}

/// Under frame `f` (left edge `x0`, frames `frame_h` high): its step, and `V` and `F` of it.
fn draw_caption(
    root: &Area<'_>,
    f: &StripFrame,
    x0: u32,
    frame_h: u32,
    (v, s): (f64, f64),
) -> Drawn {
    let mid = (x0 + f.width * SCALE / 2) as i32;
    root.draw(&Text::new(
        format!("t = {}", f.step),
        (mid, (TITLE + frame_h + 4) as i32),
        centred(14, BLACK),
    ))?;
    root.draw(&Text::new(
        format!("V = {v:.3}, F = {s:.2e}"),
        (mid, (TITLE + frame_h + 22) as i32),
        centred(13, RGBColor(50, 50, 50)),
    ))
}

/// A chart of `series` (`name`, in `color`) over the steps of the episode, a grey line at
/// each step in `marks` (the frames shown).
fn draw_over_episode(
    area: &Area<'_>,
    series: &[f64],
    name: &str,
    color: RGBColor,
    marks: &[usize],
) -> Drawn {
    let (lo, hi) = value_range(series);
    let steps = series.len().max(2) as f64 - 1.0;
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .caption(format!("{name} over the episode"), ("sans-serif", 16))
        .x_label_area_size(36)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..steps, lo..hi)?;
    let y_fmt = tick_format(hi - lo);
    chart
        .configure_mesh()
        .x_labels(count_ticks(steps))
        .x_label_formatter(&count_format)
        .x_desc("step")
        .y_label_formatter(&y_fmt)
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for &m in marks {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(m as f64, lo), (m as f64, hi)],
            RGBColor(200, 200, 200),
        )))?;
    }
    chart.draw_series(LineSeries::new(
        series
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
            .map(|(t, &v)| (t as f64, v)),
        color.stroke_width(2),
    ))?;
    Ok(())
}

/// The y range of a chart of `series`: its finite values with 5 % to spare each side, ±1
/// around a constant, `-1..1` with no finite value.
fn value_range(series: &[f64]) -> (f64, f64) {
    let (lo, hi) = series
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if lo.is_finite() && hi > lo {
        (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
    } else if lo.is_finite() {
        (lo - 1.0, lo + 1.0)
    } else {
        (-1.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_frames_and_refuses_bad_input() {
        let dir = std::env::temp_dir().join(format!("rlrt-strip-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("strip.png");
        let frames: Vec<StripFrame> = [0, 5, 9]
            .iter()
            .map(|&step| StripFrame {
                step,
                width: 4,
                height: 3,
                rgb: vec![200; 36],
            })
            .collect();
        let values: Vec<f64> = (0..10).map(|t| t as f64 * 0.1).collect();
        let shaping: Vec<f64> = (0..10).map(|t| -(t as f64) * 1e-3).collect();
        shaping_strip(&path, "t", &frames, &values, &shaping).unwrap();
        assert!(std::fs::metadata(&path).unwrap().len() > 1000);
        assert!(shaping_strip(&path, "t", &[], &values, &shaping).is_err());
        let bad = [StripFrame {
            step: 0,
            width: 4,
            height: 3,
            rgb: vec![0; 5],
        }];
        assert!(shaping_strip(&path, "t", &bad, &values, &shaping).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
