//! The fingertip figure of a hand's run: one panel per finger with the desired and the actual
//! fingertip path in the finger's plane (desired dashed above actual, a ring at each start) (forward kinematics of z and of q), in millimetres,
//! the finger's base at the origin, both axes to the same scale.

use std::path::{Path, PathBuf};

use anyhow::Result;
use plotters::prelude::*;
use shared::config::Config;

use super::panels::{draw_line, Line};
use super::{range, register_font, Table, COLORS, ROW_HEIGHT, WIDTH};

/// A finger's fingertip path (mm) from the trajectory columns `prefix1…prefixJ`.
fn tip_path(cfg: &Config, traj: &Table, prefix: &str) -> Result<Vec<(f64, f64)>> {
    let cols = (1..=cfg.joints())
        .map(|k| traj.col(&format!("{prefix}{k}")))
        .collect::<Result<Vec<&[f64]>>>()?;
    let mut q = vec![0.0; cols.len()];
    // About a thousand points a path: a stroke of many tiny segments draws as dots.
    let step = (traj.rows / 1000).max(1);
    Ok((0..traj.rows)
        .step_by(step)
        .map(|r| {
            for (v, c) in q.iter_mut().zip(&cols) {
                *v = c[r];
            }
            let (x, y) = cfg.finger.fingertip(&q);
            (x * 1e3, y * 1e3)
        })
        .collect())
}

/// `fingertips.png` in `out`: every finger of `fingers`, whose runs are in `dirs`.
pub fn fingertips(out: &Path, name: &str, fingers: &[Config], dirs: &[PathBuf]) -> Result<PathBuf> {
    register_font()?;
    let path = out.join("fingertips.png");
    draw(&path, name, fingers, dirs)?;
    Ok(path)
}

fn draw(path: &Path, name: &str, fingers: &[Config], dirs: &[PathBuf]) -> Result<()> {
    let side = (WIDTH / fingers.len().max(1) as u32).max(ROW_HEIGHT);
    let size = (side * fingers.len() as u32, side + 60);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(&format!("{name}: fingertip paths"), ("sans-serif", 26))?;
    let areas = root.split_evenly((1, fingers.len()));
    for ((area, cfg), dir) in areas.iter().zip(fingers).zip(dirs) {
        let traj = Table::read(&dir.join("trajectory.csv"))?;
        let desired = tip_path(cfg, &traj, "z")?;
        let actual = tip_path(cfg, &traj, "q")?;
        let all = || {
            desired
                .iter()
                .chain(&actual)
                .chain(std::iter::once(&(0.0, 0.0)))
        };
        let (x0, x1) = range(all().map(|p| p.0));
        let (y0, y1) = range(all().map(|p| p.1));
        // The same scale on both axes: the larger span, centred.
        let span = (x1 - x0).max(y1 - y0) / 2.0;
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let mut chart = ChartBuilder::on(area)
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .caption(&cfg.finger_name, ("sans-serif", 18))
            .build_cartesian_2d(cx - span..cx + span, cy - span..cy + span)?;
        chart
            .configure_mesh()
            .x_labels(5)
            .y_labels(5)
            .x_desc("x [mm]")
            .y_desc("y [mm]")
            .label_style(("sans-serif", 12))
            .draw()?;
        // Actual solid, desired dashed above it; a ring where each path starts (t = 0).
        for line in [
            Line::solid("actual", actual.clone(), COLORS[1]),
            Line::dashed("desired", desired.clone(), COLORS[0]),
        ] {
            draw_line(&mut chart, &line, line.points.clone())?;
        }
        let starts = [actual.first(), desired.first()];
        let ring = ShapeStyle::from(&BLACK).stroke_width(2);
        chart
            .draw_series(
                starts
                    .into_iter()
                    .flatten()
                    .map(|p| Circle::new(*p, 6, ring)),
            )?
            .label("start (t = 0)")
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, ring));
        chart.draw_series(std::iter::once(Circle::new((0.0, 0.0), 4, BLACK.filled())))?;
        super::panels::legend(&mut chart, SeriesLabelPosition::LowerLeft, 12)?;
    }
    root.present()?;
    Ok(())
}
