//! A preview window moved on in time: the window of a later period from the one at hand, on
//! the cubic Hermite splines the `preview` variant integrates exactly (each state component
//! through its values and rates: the angles through (q, q̇), the rates through (q̇, q̈)). The
//! `predicted` schedule uses it for the next period's reference before that sample arrives.

use super::RefPoint;

/// Cubic Hermite value and derivative (per unit of u) on [0, 1] at u, from the end values
/// and the end slopes already scaled by the segment length.
#[inline]
fn hermite(u: f64, y0: f64, m0: f64, y1: f64, m1: f64) -> (f64, f64) {
    let (u2, u3) = (u * u, u * u * u);
    let value = (2.0 * u3 - 3.0 * u2 + 1.0) * y0
        + (u3 - 2.0 * u2 + u) * m0
        + (-2.0 * u3 + 3.0 * u2) * y1
        + (u3 - u2) * m1;
    let slope = (6.0 * u2 - 6.0 * u) * y0
        + (3.0 * u2 - 4.0 * u + 1.0) * m0
        + (-6.0 * u2 + 6.0 * u) * y1
        + (3.0 * u2 - 2.0 * u) * m1;
    (value, slope)
}

/// Fill `out` with the window of `points` (first at t, spacing `h`) moved on by `offset`
/// seconds: out[j] at t + offset + j h, for the first `joints` joints. Beyond the last point
/// the last segment's cubics are continued (by at most `offset`). A window of one point (or
/// a spacing that is not positive) is continued by its Taylor polynomial. No allocation.
pub fn shift_window(points: &[RefPoint], h: f64, offset: f64, joints: usize, out: &mut [RefPoint]) {
    let last = points.len().saturating_sub(1);
    if last == 0 || h <= 0.0 {
        if let (Some(p), Some(o)) = (points.first(), out.first_mut()) {
            for k in 0..joints {
                o.q[k] = p.q[k] + offset * p.qd[k] + 0.5 * offset * offset * p.qdd[k];
                o.qd[k] = p.qd[k] + offset * p.qdd[k];
                o.qdd[k] = p.qdd[k];
            }
        }
        return;
    }
    for (j, o) in out.iter_mut().enumerate() {
        let s = (offset + j as f64 * h) / h;
        let i = (s.floor().max(0.0) as usize).min(last - 1);
        let u = s - i as f64;
        let (a, b) = (&points[i], &points[i + 1]);
        for k in 0..joints {
            let (q, _) = hermite(u, a.q[k], h * a.qd[k], b.q[k], h * b.qd[k]);
            let (qd, dqd) = hermite(u, a.qd[k], h * a.qdd[k], b.qd[k], h * b.qdd[k]);
            o.q[k] = q;
            o.qd[k] = qd;
            o.qdd[k] = dqd / h;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// q(t) a cubic: both splines are exact, inside the window and on the continued last
    /// segment.
    #[test]
    fn a_cubic_reference_moves_exactly() {
        let c = [0.3, -1.2, 0.7, 2.1];
        let at = |t: f64| RefPoint {
            q: [
                c[0] + c[1] * t + c[2] * t * t + c[3] * t * t * t,
                0.0,
                0.0,
                0.0,
            ],
            qd: [c[1] + 2.0 * c[2] * t + 3.0 * c[3] * t * t, 0.0, 0.0, 0.0],
            qdd: [2.0 * c[2] + 6.0 * c[3] * t, 0.0, 0.0, 0.0],
        };
        let (t0, h) = (0.4, 0.02);
        let points: Vec<RefPoint> = (0..64).map(|j| at(t0 + j as f64 * h)).collect();
        for offset in [0.0, 0.001, 0.013, 0.02, 0.05] {
            let mut out = vec![RefPoint::default(); 64];
            shift_window(&points, h, offset, 1, &mut out);
            for (j, o) in out.iter().enumerate() {
                let want = at(t0 + offset + j as f64 * h);
                for (got, want) in [
                    (o.q[0], want.q[0]),
                    (o.qd[0], want.qd[0]),
                    (o.qdd[0], want.qdd[0]),
                ] {
                    assert!(
                        (got - want).abs() < 1e-11,
                        "offset {offset}, point {j}: {got} vs {want}"
                    );
                }
            }
        }
    }

    /// A sine: the shifted window is the sine at the later times to the splines' accuracy
    /// (h⁴ |z⁽⁴⁾| / 384 for the angles).
    #[test]
    fn a_sine_moves_to_spline_accuracy() {
        let at = |t: f64| RefPoint {
            q: [t.sin(), 0.0, 0.0, 0.0],
            qd: [t.cos(), 0.0, 0.0, 0.0],
            qdd: [-t.sin(), 0.0, 0.0, 0.0],
        };
        let h = 0.02;
        let points: Vec<RefPoint> = (0..64).map(|j| at(1.0 + j as f64 * h)).collect();
        let mut out = vec![RefPoint::default(); 64];
        shift_window(&points, h, 0.001, 1, &mut out);
        let worst = out
            .iter()
            .enumerate()
            .map(|(j, o)| (o.q[0] - at(1.001 + j as f64 * h).q[0]).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-9 && worst > 0.0, "worst angle error {worst}");
    }
}
