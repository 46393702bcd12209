//! One x–y chart with markers on every point (the benchmarks' figures).

use std::path::Path;

use anyhow::Result;
use plotters::prelude::*;

use super::panels::{draw_line, title_size, Line};
use super::{clamped, range, register_font, WIDTH};

/// What an x–y chart marks besides its lines.
#[derive(Default)]
pub(crate) struct XyMarks {
    /// The x axis counts (joints, fingers): integer ticks only.
    pub integer_x: bool,
    /// A point that failed (the first rate not clean): a red cross, in the legend.
    pub failed: Option<((f64, f64), &'static str)>,
}

/// An integer tick's label, none between integers.
fn integer_label(x: &f64) -> String {
    if (x - x.round()).abs() < 1e-9 {
        format!("{}", x.round() as i64)
    } else {
        String::new()
    }
}

/// Lines through the points of each series, a marker on every point, a legend.
pub(crate) fn xy(
    path: &Path,
    title: &str,
    (x_desc, y_desc): (&str, &str),
    series: &[Line],
    marks: &XyMarks,
) -> Result<()> {
    register_font()?;
    let root = BitMapBackend::new(path, (WIDTH, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", title_size(title, WIDTH).min(24)))?;
    let (mut x0, mut x1) = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
    if x1 - x0 < 1e-6 * x1.abs().max(1.0) {
        // One point: a span around it, not one of rounding.
        let c = (x0 + x1) / 2.0;
        (x0, x1) = (c - 0.1 * c.abs().max(1.0), c + 0.1 * c.abs().max(1.0));
    }
    if marks.integer_x {
        (x0, x1) = ((x0 - 0.25).floor().max(0.0), (x1 + 0.25).ceil());
    }
    // Room above the highest point for its marker.
    let (_, top) = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
    let y1 = top * 1.1;
    let mut chart = ChartBuilder::on(&root)
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, 0.0..y1)?;
    let ticks = if marks.integer_x {
        (x1 - x0) as usize + 1
    } else {
        10
    };
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels(ticks)
        .x_label_formatter(&|x| match marks.integer_x {
            true => integer_label(x),
            false if x.abs() >= 100.0 => format!("{x:.0}"),
            false => format!("{x:.2}"),
        })
        .label_style(("sans-serif", 14))
        .draw()?;
    for line in series {
        let (points, _) = clamped(&line.points, (0.0, y1));
        draw_line(&mut chart, line, points.clone())?;
        let c = line.color;
        chart.draw_series(points.iter().map(|p| Circle::new(*p, 4, c.filled())))?;
    }
    if let Some((p, label)) = marks.failed {
        let red = RGBColor(214, 39, 40).stroke_width(3);
        chart
            .draw_series(std::iter::once(Cross::new(p, 10, red)))?
            .label(label)
            .legend(move |(x, y)| Cross::new((x + 10, y), 6, red));
    }
    super::panels::legend(&mut chart, SeriesLabelPosition::UpperLeft, 14)?;
    root.present()?;
    Ok(())
}
