//! Figures: mean curves with bands, one colour per agent, drawn with `plotters` into PNG files,
//! each under a title and a subtitle saying what the curves and bands are. Text is drawn with
//! DejaVu Sans, shipped in `assets/` (no system fonts needed).

use crate::curves::Band;
use anyhow::{anyhow, Result};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// Width of every figure, pixels.
pub const WIDTH: u32 = 1000;
/// Height of every figure, pixels.
pub const HEIGHT: u32 = 600;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the shipped font with plotters (once per process).
pub(crate) fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The font is compiled in, so this cannot fail except for a corrupt asset.
        if plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_err() {
            eprintln!("warning: the shipped font could not be loaded; figure labels are missing");
        }
    });
}

/// Colours of the agents' curves, in order (Tableau 10).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// One curve of a figure.
pub struct Series<'a> {
    /// Legend label.
    pub label: String,
    /// The curve and its band.
    pub band: &'a Band,
    /// The curve's colour: the agent's, the same on every figure of a report.
    pub color: RGBColor,
}

/// The colour of the agent at `index` in a report's agents.
pub fn agent_color(index: usize) -> RGBColor {
    PALETTE[index % PALETTE.len()]
}

/// The points of a band that can be drawn: every coordinate finite.
fn drawable(b: &Band) -> impl Iterator<Item = usize> + '_ {
    (0..b.x.len()).filter(|&i| {
        b.x[i].is_finite() && b.mean[i].is_finite() && b.lo[i].is_finite() && b.hi[i].is_finite()
    })
}

fn bounds(series: &[Series<'_>]) -> (f64, f64, f64, f64) {
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for i in drawable(s.band) {
            x = (x.0.min(s.band.x[i]), x.1.max(s.band.x[i]));
            y = (y.0.min(s.band.lo[i]), y.1.max(s.band.hi[i]));
        }
    }
    if !x.0.is_finite() {
        x = (0.0, 1.0);
        y = (0.0, 1.0);
    }
    // A warm-up that ends after the curve does is still shown (the run ended inside it).
    for w in series.iter().filter_map(|s| s.band.warmup_end) {
        if w.is_finite() {
            x = (x.0.min(w), x.1.max(w));
        }
    }
    if x.1 <= x.0 {
        x.1 = x.0 + 1.0;
    }
    if y.1 <= y.0 {
        y = (y.0 - 1.0, y.1 + 1.0);
    }
    let pad = 0.05 * (y.1 - y.0);
    (x.0.min(0.0), x.1, y.0 - pad, y.1 + pad)
}

/// A tick-label formatter for an axis spanning `range`: as many decimals as ticks about a tenth
/// of the range apart need (none for a range of 10 or more).
pub fn tick_format(range: f64) -> impl Fn(&f64) -> String {
    let step = range / 10.0;
    let decimals = if step > 0.0 && step.is_finite() {
        (-step.log10().floor()).clamp(0.0, 6.0) as usize
    } else {
        0
    };
    move |v: &f64| format!("{v:.decimals$}")
}

/// The subtitle of a figure: what the curve is and what its band shows, e.g. `mean over
/// repetitions, moving average over 10 episodes; band: 95 % percentile-bootstrap CI over 3
/// repetitions`, and, when a curve outlives some repetitions, how that is marked.
/// `smoothing` is `Some(window)` for smoothed curves, `None` for curves that are never smoothed.
pub fn subtitle(series: &[Series<'_>], smoothing: Option<usize>) -> String {
    let smoothed = match smoothing {
        Some(w) if w > 1 => format!("moving average over {w} episodes"),
        _ => "no smoothing".to_string(),
    };
    let reps: Vec<usize> = series.iter().map(|s| s.band.repetitions).collect();
    let (lo, hi) = (
        reps.iter().min().copied().unwrap_or(0),
        reps.iter().max().copied().unwrap_or(0),
    );
    let kind = series.first().map_or("95 % CI", |s| s.band.kind.words());
    let band = if hi <= 1 {
        "no band (one repetition)".to_string()
    } else if lo == hi {
        format!("band: {kind} over {hi} repetitions")
    } else {
        format!("band: {kind} over {lo}–{hi} repetitions (n per curve in the legend)")
    };
    let mut marks = Vec::new();
    if series.iter().any(|s| !s.band.drops().is_empty()) {
        marks.push("○ n = k: only k repetitions run on from there");
    }
    if series.iter().any(|s| s.band.warmup_end.is_some()) {
        marks.push("dashed: warm-up ends");
    }
    let marks = if marks.is_empty() {
        String::new()
    } else {
        format!("; {}", marks.join("; "))
    };
    format!("mean over repetitions, {smoothed}; {band}{marks}")
}

/// A tick-label formatter for a count axis (episodes, decisions): whole numbers.
pub(crate) fn count_format(v: &f64) -> String {
    format!("{:.0}", v.round())
}

/// Ticks on a count axis spanning `range`: no more than units, so that its "nice" steps are
/// whole numbers, and from 2 to 10.
pub(crate) fn count_ticks(range: f64) -> usize {
    (range.floor() as usize + 1).clamp(2, 10)
}

/// What drawing into a bitmap returns.
type Drawn = DrawResult<(), BitMapBackend<'static>>;

/// A figure's chart: `f64` on both axes, drawn into a bitmap.
type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws `series` (mean line and shaded band each) into a `WIDTH`×`HEIGHT` PNG at `path`, with
/// `title` and, under it, `subtitle` (see [`subtitle`]).
/// The x axis counts (episodes, decisions) when `x_counts` is set: its ticks are whole numbers,
/// at most one per unit. Each series is drawn in its own colour, with the points where its
/// number of repetitions falls marked `○ n = k` and the end of its warm-up as a dashed line.
pub fn line_chart(
    path: &Path,
    title: &str,
    subtitle: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
    x_counts: bool,
) -> Result<()> {
    register_font();
    let root = BitMapBackend::new(path, (WIDTH, HEIGHT)).into_drawing_area();
    draw_figure(
        &root,
        (title, subtitle),
        (x_label, y_label),
        series,
        x_counts,
    )
    .map_err(|e| anyhow!("drawing {}: {e}", path.display()))
}

/// The figure of [`line_chart`] on `root`: heading, axes, every series and the legend.
fn draw_figure(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    (title, subtitle): (&str, &str),
    axes: (&str, &str),
    series: &[Series<'_>],
    x_counts: bool,
) -> Drawn {
    root.fill(&WHITE)?;
    let (head, body) = root.split_vertically(64);
    draw_heading(&head, title, subtitle)?;
    let (x0, x1, y0, y1) = bounds(series);
    let mut chart = ChartBuilder::on(&body)
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    draw_mesh(&mut chart, axes, x_counts)?;
    // Warm-up ends already labelled (several agents often share one).
    let mut labelled: Vec<f64> = Vec::new();
    for s in series {
        draw_series(&mut chart, s, &mut labelled)?;
    }
    draw_legend(&mut chart)?;
    root.present()
}

/// Text of `size` pixels in `color`, anchored at its top centre.
pub(crate) fn centred(size: u32, color: RGBColor) -> TextStyle<'static> {
    ("sans-serif", size)
        .into_font()
        .color(&color)
        .pos(Pos::new(HPos::Center, VPos::Top))
}

/// The title and, under it, the subtitle, centred in `head`.
fn draw_heading(
    head: &DrawingArea<BitMapBackend<'_>, Shift>,
    title: &str,
    subtitle: &str,
) -> Drawn {
    head.draw(&Text::new(
        title.to_string(),
        ((WIDTH / 2) as i32, 6),
        centred(26, BLACK),
    ))?;
    head.draw(&Text::new(
        subtitle.to_string(),
        ((WIDTH / 2) as i32, 40),
        centred(17, RGBColor(70, 70, 70)),
    ))
}

/// The axes with their ticks, labels and grid; whole-number ticks on a count x axis.
fn draw_mesh(chart: &mut Chart<'_, '_>, (x_label, y_label): (&str, &str), x_counts: bool) -> Drawn {
    let (x, y) = (chart.x_range(), chart.y_range());
    let (x_range, y_range) = (x.end - x.start, y.end - y.start);
    let x_fmt: Box<dyn Fn(&f64) -> String> = if x_counts {
        Box::new(count_format)
    } else {
        Box::new(tick_format(x_range))
    };
    let y_fmt = tick_format(y_range);
    chart
        .configure_mesh()
        .x_labels(if x_counts { count_ticks(x_range) } else { 10 })
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
}

/// One series: its band (with more than one repetition), its mean line with a legend entry,
/// the points where its number of repetitions falls, and the end of its warm-up (labelled
/// unless a warm-up end at the same place is in `labelled`).
fn draw_series(chart: &mut Chart<'_, '_>, s: &Series<'_>, labelled: &mut Vec<f64>) -> Drawn {
    let (color, b) = (s.color, s.band);
    let points: Vec<usize> = drawable(b).collect();
    if points.is_empty() {
        return Ok(());
    }
    if b.repetitions > 1 {
        let mut outline: Vec<(f64, f64)> = points.iter().map(|&i| (b.x[i], b.lo[i])).collect();
        outline.extend(points.iter().rev().map(|&i| (b.x[i], b.hi[i])));
        chart.draw_series(std::iter::once(Polygon::new(
            outline,
            color.mix(0.2).filled(),
        )))?;
    }
    let label = format!("{} (n = {})", s.label, b.repetitions);
    chart
        .draw_series(LineSeries::new(
            points.iter().map(|&i| (b.x[i], b.mean[i])),
            color.stroke_width(2),
        ))?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3)));
    draw_drops(chart, b, color)?;
    if let Some(w) = b.warmup_end.filter(|w| w.is_finite()) {
        draw_warmup_end(chart, w, color, !labelled.contains(&w))?;
        if !labelled.contains(&w) {
            labelled.push(w);
        }
    }
    Ok(())
}

/// A circle and `n = k` where the number of repetitions of band `b` falls to k.
fn draw_drops(chart: &mut Chart<'_, '_>, b: &Band, color: RGBColor) -> Drawn {
    for (i, k) in b.drops() {
        if !(b.x[i].is_finite() && b.mean[i].is_finite()) {
            continue;
        }
        chart.draw_series(std::iter::once(Circle::new(
            (b.x[i], b.mean[i]),
            5,
            color.stroke_width(2),
        )))?;
        chart.draw_series(std::iter::once(Text::new(
            format!("n = {k}"),
            (b.x[i], b.mean[i]),
            ("sans-serif", 14).into_font().color(&color),
        )))?;
    }
    Ok(())
}

/// A dashed vertical line at `x = w`, the end of a warm-up, with ` warm-up ends` near the
/// bottom when `label`.
fn draw_warmup_end(chart: &mut Chart<'_, '_>, w: f64, color: RGBColor, label: bool) -> Drawn {
    let (y0, y1) = (chart.y_range().start, chart.y_range().end);
    // Dashes of a fortieth of the y range, as separate segments.
    let dash = (y1 - y0) / 40.0;
    let mut y = y0;
    while y < y1 {
        let top = (y + dash * 0.6).min(y1);
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(w, y), (w, top)],
            color.stroke_width(2),
        )))?;
        y += dash;
    }
    // Labelled near the bottom, clear of the legend in the upper left.
    if label {
        chart.draw_series(std::iter::once(Text::new(
            " warm-up ends".to_string(),
            (w, y0 + (y1 - y0) * 0.06),
            ("sans-serif", 13).into_font().color(&color),
        )))?;
    }
    Ok(())
}

/// The legend, in the upper left.
fn draw_legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>) -> Drawn {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 16))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .draw()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn count_axes_have_whole_ticks_at_most_one_per_unit() {
        assert_eq!(count_format(&50.0), "50");
        assert_eq!(count_format(&2.4999), "2");
        assert_eq!(count_ticks(333.0), 10);
        assert_eq!(count_ticks(3.0), 4);
        assert_eq!(count_ticks(0.5), 2);
    }

    #[test]
    fn tick_labels_have_the_decimals_the_range_needs() {
        assert_eq!(tick_format(1000.0)(&200.0), "200");
        assert_eq!(tick_format(9.0)(&2.5), "2.5");
        assert_eq!(tick_format(0.19)(&0.1), "0.10");
        assert_eq!(tick_format(0.0)(&3.0), "3");
    }

    #[test]
    fn subtitles_say_smoothing_band_and_repetitions() {
        let mut a = Band::new(crate::curves::BandKind::Ci95, 3);
        a.push(1.0, &[1.0, 2.0, 3.0]);
        let mut b = a.clone();
        b.repetitions = 5;
        fn s(band: &Band) -> Series<'_> {
            Series {
                label: "x".into(),
                band,
                color: agent_color(0),
            }
        }
        assert_eq!(
            subtitle(&[s(&a)], Some(10)),
            "mean over repetitions, moving average over 10 episodes; band: 95 % Student-t CI over 3 repetitions"
        );
        assert_eq!(
            subtitle(&[s(&a), s(&b)], None),
            "mean over repetitions, no smoothing; band: 95 % Student-t CI over 3–5 repetitions (n per curve in the legend)"
        );
        let mut c = a.clone();
        c.push(2.0, &[1.0, 2.0]);
        c.warmup_end = Some(1.5);
        assert_eq!(
            subtitle(&[s(&c)], None),
            "mean over repetitions, no smoothing; band: 95 % Student-t CI over 3 repetitions; ○ n = k: only k repetitions run on from there; dashed: warm-up ends"
        );
        assert_eq!(count_format(&50.0), "50");
        assert_eq!(count_format(&2.6), "3");
        let mut one = Band::new(crate::curves::BandKind::Sd, 1);
        one.push(0.0, &[1.0]);
        assert_eq!(
            subtitle(&[s(&one)], Some(1)),
            "mean over repetitions, no smoothing; no band (one repetition)"
        );
    }

    #[test]
    fn drops_and_warm_up_ends_are_drawn_in_the_agents_colour() {
        // Three repetitions, one of which stops after the second point; the warm-up ends at 4,
        // after the last point (the x axis widens to show it).
        let mut b = Band::new(crate::curves::BandKind::Ci95, 3);
        b.push(1.0, &[1.0, 2.0, 3.0]);
        b.push(2.0, &[2.0, 3.0, 4.0]);
        b.push(3.0, &[3.0, 4.0]);
        b.warmup_end = Some(4.0);
        assert_eq!(b.drops(), vec![(2, 2)]);
        let series = [Series {
            label: "a".into(),
            band: &b,
            color: agent_color(2),
        }];
        assert_eq!(bounds(&series).1, 4.0);
        let d = std::env::temp_dir().join(format!("rlrt-plot-drops-{}.png", std::process::id()));
        line_chart(
            &d,
            "t",
            &subtitle(&series, None),
            "episode",
            "y",
            &series,
            true,
        )
        .unwrap();
        assert!(std::fs::metadata(&d).unwrap().len() > 1000);
        std::fs::remove_file(&d).unwrap();
    }

    #[test]
    fn non_finite_points_are_not_drawn() {
        let mut b = Band::new(crate::curves::BandKind::Sd, 2);
        b.push(1.0, &[1.0, 3.0]);
        b.push(2.0, &[f64::INFINITY, 3.0]);
        assert_eq!(drawable(&b).collect::<Vec<_>>(), vec![0]);
        let d = std::env::temp_dir().join(format!("rlrt-plot-{}.png", std::process::id()));
        line_chart(
            &d,
            "t",
            "s",
            "x",
            "y",
            &[Series {
                label: "a".into(),
                band: &b,
                color: agent_color(3),
            }],
            true,
        )
        .unwrap();
        std::fs::remove_file(&d).unwrap();
    }
}
