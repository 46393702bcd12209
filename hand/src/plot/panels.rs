//! Figures of stacked panels against time: the lines they draw (solid, or dashed for what is
//! asked so that it shows above what was done), titles that fit, and the error figures' split
//! into the start-up transient and the window the summary reports.

use std::path::Path;

use anyhow::Result;
use plotters::coord::CoordTranslate;
use plotters::prelude::*;

use super::{clamped, range, ABSURD, ROW_HEIGHT, WIDTH};

/// One line of a chart.
pub(crate) struct Line<'a> {
    pub name: &'a str,
    pub points: Vec<(f64, f64)>,
    pub color: RGBColor,
    /// Dashed: a desired trajectory, drawn after (above) the actual one.
    pub dashed: bool,
    /// Stroke width (px): 2, or 1 for spiky data (a wide stroke's joins overshoot a spike).
    pub width: u32,
}

impl<'a> Line<'a> {
    pub fn solid(name: &'a str, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Line {
            name,
            points,
            color,
            dashed: false,
            width: 2,
        }
    }

    /// A one-pixel line: exact on data with spikes.
    pub fn thin(name: &'a str, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Line {
            width: 1,
            ..Line::solid(name, points, color)
        }
    }

    pub fn dashed(name: &'a str, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Line {
            dashed: true,
            ..Line::solid(name, points, color)
        }
    }
}

/// How a figure of panels is laid out.
#[derive(Default)]
pub(crate) struct Layout {
    /// Each panel's caption (default: `joint <j>`).
    pub captions: Option<Vec<String>>,
    /// Split every row at this time: a narrow panel of the start-up before it, each with its
    /// own scale, so the wide one is scaled to the window the summary reports.
    pub split_at: Option<f64>,
}

/// A title's font size: 26 px, smaller for a long title so that it fits the width.
pub(crate) fn title_size(title: &str, width: u32) -> u32 {
    // DejaVu Sans averages about 0.55 em a glyph.
    let fit = (width as f64 - 30.0) / (0.55 * title.chars().count().max(1) as f64);
    fit.clamp(12.0, 26.0) as u32
}

/// Draw `line` (its points already clamped to the chart) with its legend entry.
pub(crate) fn draw_line<'a, CT>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, CT>,
    line: &Line,
    points: Vec<(f64, f64)>,
) -> Result<()>
where
    CT: CoordTranslate<From = (f64, f64)>,
{
    let style = line.color.stroke_width(line.width);
    let anno = if line.dashed {
        chart.draw_series(DashedLineSeries::new(points, 10, 6, style))?
    } else {
        chart.draw_series(LineSeries::new(points, style))?
    };
    let dashed = line.dashed;
    anno.label(line.name).legend(move |(x, y)| {
        let gap = if dashed { 6 } else { 0 };
        EmptyElement::at((x, y))
            + PathElement::new(vec![(0, 0), (8, 0)], style)
            + PathElement::new(vec![(8 + gap, 0), (20, 0)], style)
    });
    Ok(())
}

/// The legend of `chart` at `at`, the same in every figure.
pub(crate) fn legend<'a, CT>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, CT>,
    at: SeriesLabelPosition,
    font: u32,
) -> Result<()>
where
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .position(at)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", font))
        .draw()?;
    Ok(())
}

/// A figure's white area of `rows` panels under its title.
fn rows_root<'a>(
    path: &'a Path,
    title: &str,
    rows: usize,
) -> Result<Vec<DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>>> {
    let height = ROW_HEIGHT * rows as u32 + 60;
    let root = BitMapBackend::new(path, (WIDTH, height)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", title_size(title, WIDTH)))?;
    Ok(root.split_evenly((rows, 1)))
}

/// One chart of `lines` in `area` over their own ranges (or `x` given), with a legend.
fn panel(
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    caption: &str,
    y_label: &str,
    lines: &[Line],
    x: Option<(f64, f64)>,
) -> Result<usize> {
    let (x0, x1) =
        x.unwrap_or_else(|| range(lines.iter().flat_map(|s| s.points.iter().map(|p| p.0))));
    let (y0, y1) = range(lines.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
    let drawn: Vec<_> = lines.iter().map(|s| clamped(&s.points, (y0, y1))).collect();
    let off: usize = drawn.iter().map(|d| d.1).sum();
    let caption = match off {
        0 => caption.to_string(),
        n => format!("{caption} ({n} values beyond ±{ABSURD:e} or not finite, at the edge)"),
    };
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .caption(caption, ("sans-serif", 18))
        .build_cartesian_2d(x0..x1, y0..y1)?;
    // A narrow panel (its time range given) has room for a few ticks only.
    chart
        .configure_mesh()
        .x_labels(if x.is_some() { 3 } else { 10 })
        .x_desc("time [s]")
        .y_desc(y_label)
        .label_style(("sans-serif", 14))
        .draw()?;
    // Solid lines first: a dashed (desired) one shows above them.
    let mut order: Vec<usize> = (0..lines.len()).collect();
    order.sort_by_key(|&i| lines[i].dashed);
    for i in order {
        draw_line(&mut chart, &lines[i], drawn[i].0.clone())?;
    }
    legend(&mut chart, SeriesLabelPosition::MiddleRight, 14)?;
    Ok(off)
}

/// The lines' points with `keep(t)`.
fn part<'a>(lines: &[Line<'a>], keep: impl Fn(f64) -> bool) -> Vec<Line<'a>> {
    lines
        .iter()
        .map(|l| Line {
            name: l.name,
            points: l.points.iter().copied().filter(|p| keep(p.0)).collect(),
            color: l.color,
            dashed: l.dashed,
            width: l.width,
        })
        .collect()
}

/// One row of panels per entry of `rows` (a joint), laid out as `layout` says.
pub(crate) fn panels(
    path: &Path,
    title: &str,
    y_label: &str,
    rows: &[Vec<Line>],
    layout: &Layout,
) -> Result<()> {
    let areas = rows_root(path, title, rows.len())?;
    for (j, (area, lines)) in areas.iter().zip(rows).enumerate() {
        let caption = match &layout.captions {
            Some(c) => c.get(j).cloned().unwrap_or_default(),
            None => format!("joint {}", j + 1),
        };
        let end = lines.iter().flat_map(|l| l.points.last()).map(|p| p.0);
        let split = layout
            .split_at
            .filter(|s| end.fold(f64::NEG_INFINITY, f64::max) > *s);
        let off = match split {
            None => panel(area, &caption, y_label, lines, None)?,
            Some(s) => {
                let (left, right) = area.split_horizontally(WIDTH / 4);
                let a = panel(
                    &left,
                    &format!("{caption}: start-up, t < {s} s"),
                    y_label,
                    &part(lines, |t| t <= s),
                    Some((0.0, s)),
                )?;
                let b = panel(
                    &right,
                    &format!("{caption}: t ≥ {s} s (the summary's window), its own scale"),
                    y_label,
                    &part(lines, |t| t >= s),
                    None,
                )?;
                a + b
            }
        };
        if off > 0 {
            tracing::warn!(
                "{}: {caption}: {off} value(s) beyond ±{ABSURD:e} or not finite, drawn at the edge",
                path.display()
            );
        }
    }
    if let Some(a) = areas.first() {
        a.present()?;
    }
    Ok(())
}

/// One row per joint of |value| on a log axis from `floor` up (a value below it drawn on the
/// bottom edge): a variant that diverges stays in view beside ones that track to 1e-3.
pub(crate) fn log_panels(
    path: &Path,
    title: &str,
    y_label: &str,
    rows: &[Vec<Line>],
    floor: f64,
) -> Result<()> {
    super::register_font()?;
    let areas = rows_root(path, title, rows.len())?;
    for (j, (area, lines)) in areas.iter().zip(rows).enumerate() {
        let abs: Vec<Vec<(f64, f64)>> = lines
            .iter()
            .map(|l| {
                l.points
                    .iter()
                    .filter(|p| p.0.is_finite() && !p.1.is_nan())
                    .map(|&(t, v)| (t, v.abs().clamp(floor, ABSURD)))
                    .collect()
            })
            .collect();
        let (x0, x1) = range(abs.iter().flatten().map(|p| p.0));
        let top = abs
            .iter()
            .flatten()
            .map(|p| p.1)
            .fold(floor * 10.0, f64::max)
            * 2.0;
        let caption = format!(
            "joint {}: log scale (below {floor:e} on the bottom edge, beyond {ABSURD:e} on the top)",
            j + 1
        );
        let mut chart = ChartBuilder::on(area)
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .caption(caption, ("sans-serif", 16))
            .build_cartesian_2d(x0..x1, (floor..top).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc(y_label)
            .y_label_formatter(&|v| format!("{v:e}"))
            .label_style(("sans-serif", 14))
            .draw()?;
        for (line, points) in lines.iter().zip(abs) {
            draw_line(&mut chart, line, points)?;
        }
        legend(&mut chart, SeriesLabelPosition::LowerRight, 14)?;
    }
    if let Some(a) = areas.first() {
        a.present()?;
    }
    Ok(())
}
