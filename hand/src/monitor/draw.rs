//! The front panel: status line, per joint desired vs actual angle and tracking error, and the
//! chain's timing (controller step, end-to-end latency, jitter).

use ratatui::layout::{Constraint, Direction, Layout};
use ratatui::style::{Color, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis, Block, Borders, Chart, Dataset, GraphType, Paragraph};
use ratatui::Frame;

use super::state::{MonitorState, WINDOW_S};

/// Which processes are alive (have their publisher connected).
#[derive(Debug, Clone, Default)]
pub struct Liveness {
    pub reference_gen: bool,
    pub controller: bool,
    pub plant: bool,
}

fn bounds(series: &[&[(f64, f64)]]) -> ([f64; 2], [f64; 2]) {
    let mut x = [f64::INFINITY, f64::NEG_INFINITY];
    let mut y = [f64::INFINITY, f64::NEG_INFINITY];
    for s in series {
        for (a, b) in s.iter() {
            x = [x[0].min(*a), x[1].max(*a)];
            y = [y[0].min(*b), y[1].max(*b)];
        }
    }
    if !x[0].is_finite() {
        return ([0.0, WINDOW_S], [0.0, 1.0]);
    }
    let x = [x[1] - WINDOW_S, x[1].max(x[0] + 1e-3)];
    let pad = ((y[1] - y[0]) * 0.1).max(1e-3);
    // Data that is never negative (latencies) gets no negative axis.
    let low = if y[0] >= 0.0 {
        (y[0] - pad).max(0.0)
    } else {
        y[0] - pad
    };
    (x, [low, y[1] + pad])
}

/// A named series with its colour.
type Trace<'a> = (&'a str, &'a [(f64, f64)], Color);

fn chart<'a>(title: String, unit: &'a str, data: Vec<Trace<'a>>) -> Chart<'a> {
    let slices: Vec<&[(f64, f64)]> = data.iter().map(|d| d.1).collect();
    let (xb, yb) = bounds(&slices);
    let sets: Vec<Dataset> = data
        .into_iter()
        .map(|(name, pts, c)| {
            Dataset::default()
                .name(name)
                .marker(Marker::Braille)
                .graph_type(GraphType::Line)
                .style(Style::default().fg(c))
                .data(pts)
        })
        .collect();
    Chart::new(sets)
        .block(Block::default().borders(Borders::ALL).title(title))
        .x_axis(Axis::default().title("t [s]").bounds(xb).labels(vec![
            Span::raw(format!("{:.1}", xb[0])),
            Span::raw(format!("{:.1}", xb[1])),
        ]))
        .y_axis(Axis::default().title(unit).bounds(yb).labels(vec![
            Span::raw(format!("{:.2}", yb[0])),
            Span::raw(format!("{:.2}", yb[1])),
        ]))
}

fn last(v: &std::collections::VecDeque<(f64, f64)>) -> String {
    v.back().map_or("—".into(), |p| format!("{:.1}", p.1))
}

/// Draw the panel; the state must have been compacted.
pub fn draw(f: &mut Frame, st: &MonitorState, live: &Liveness, header: &str) {
    let area = f.area();
    let joints = st.joints.clamp(1, 4);
    let rows = Layout::default()
        .direction(Direction::Vertical)
        .constraints([
            Constraint::Length(if st.servo.is_some() { 5 } else { 4 }),
            Constraint::Min(6),
            Constraint::Length(10),
        ])
        .split(area);
    let lines = status_lines(st, live, header);
    let status =
        Paragraph::new(lines).block(Block::default().borders(Borders::ALL).title("hand monitor"));
    f.render_widget(status, rows[0]);
    draw_joints(f, st, joints, rows[1]);
    let timing = Layout::default()
        .direction(Direction::Horizontal)
        .constraints([Constraint::Ratio(1, 3); 3])
        .split(rows[2]);
    let panels = [
        ("controller step", &st.step_us, Color::Green),
        ("end to end", &st.e2e_us, Color::Magenta),
        ("reference-gen jitter", &st.jitter_us, Color::Blue),
    ];
    for (rect, (name, data, c)) in timing.iter().zip(panels) {
        let title = format!("{name} {} µs", last(data));
        f.render_widget(chart(title, "µs", vec![("", data.as_slices().0, c)]), *rect);
    }
}

/// The status block: who is alive, time, misses and losses, and the bridge's outputs.
fn status_lines<'a>(st: &MonitorState, live: &Liveness, header: &str) -> Vec<Line<'a>> {
    let dot = |b: bool, name: &str| {
        Span::styled(
            format!(" {} {name} ", if b { "●" } else { "○" }),
            Style::default().fg(if b { Color::Green } else { Color::Red }),
        )
    };
    // The state's source tells which process stands in the plant's place.
    let plant = match st.state_source {
        Some(shared::msg::Source::SIMULATED) => "plant-sim",
        Some(_) => "servo-bridge",
        None => "plant",
    };
    // Two lines, so that neither is cut on an 80- or 120-column terminal.
    let mut lines = vec![
        Line::from(vec![
            Span::raw(format!("{header}  ")),
            dot(live.reference_gen, "reference-gen"),
            dot(live.controller, "controller"),
            dot(live.plant, plant),
        ]),
        Line::from(vec![Span::raw(format!(
            "t = {:.2} s  misses: ref {} ctl {}  lost: chain {} monitor {}  (q quits)",
            st.last_t,
            st.reference_misses,
            st.controller_misses,
            st.lost_by_chain,
            st.lost_by_monitor
        ))]),
    ];
    if let Some(sv) = &st.servo {
        let (what, colour) = match sv.output {
            shared::msg::OutputState::TRACK => ("track", Color::Green),
            shared::msg::OutputState::HOLD => ("hold", Color::Yellow),
            _ => ("safe", Color::Red),
        };
        let mut spans = vec![
            Span::raw("servo "),
            Span::styled(what, Style::default().fg(colour)),
        ];
        // A clipping channel in red with its excess (▲ at its max, ▼ at its min).
        for (i, (c, p)) in sv.pulses.iter().enumerate() {
            let e = sv.excess.get(i).copied().unwrap_or(0.0);
            if e == 0.0 {
                spans.push(Span::raw(format!("  ch{c} {p:.1} µs")));
            } else {
                let mark = if e > 0.0 { '▲' } else { '▼' };
                spans.push(Span::styled(
                    format!("  ch{c} {p:.1} µs {mark}clipped {e:+.0} µs"),
                    Style::default().fg(Color::Red),
                ));
            }
        }
        spans.push(Span::raw(format!(
            "  frames {} (clipped {})  serial write {}  serial failures {}",
            sv.frames,
            sv.clipped_frames,
            sv.write_us.map_or("—".into(), |w| format!("{w:.1} µs")),
            sv.serial_failures
        )));
        lines.push(Line::from(spans));
    }
    lines
}

/// One row per joint: desired and actual angle, and the tracking error.
fn draw_joints(f: &mut Frame, st: &MonitorState, joints: usize, area: ratatui::layout::Rect) {
    let joint_rows = Layout::default()
        .direction(Direction::Vertical)
        .constraints(vec![Constraint::Ratio(1, joints as u32); joints])
        .split(area);
    for j in 0..joints {
        let cols = Layout::default()
            .direction(Direction::Horizontal)
            .constraints([Constraint::Percentage(60), Constraint::Percentage(40)])
            .split(joint_rows[j]);
        let (d, a, e) = (
            st.desired[j].as_slices().0,
            st.actual[j].as_slices().0,
            st.error[j].as_slices().0,
        );
        f.render_widget(
            chart(
                format!("joint {} angle", j + 1),
                "deg",
                vec![("desired", d, Color::Cyan), ("actual", a, Color::Yellow)],
            ),
            cols[0],
        );
        f.render_widget(
            chart(
                format!("joint {} error z − q", j + 1),
                "deg",
                vec![("error", e, Color::Red)],
            ),
            cols[1],
        );
    }
}

#[cfg(test)]
mod tests {
    use super::bounds;

    #[test]
    fn latencies_get_no_negative_axis() {
        let flat = [(0.0, 5.0), (1.0, 5.0)];
        let (_, y) = bounds(&[&flat]);
        assert!(y[0] >= 0.0 && y[1] > 5.0, "{y:?}");
        let signed = [(0.0, -2.0), (1.0, 3.0)];
        let (_, y) = bounds(&[&signed]);
        assert!(y[0] < -2.0 && y[1] > 3.0, "{y:?}");
    }
}
