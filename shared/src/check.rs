//! Checks of the samples a process receives, kept apart from their types (`msg`): a consumer
//! uses only a sample that passes, and counts the others by [`Fault`]. Repeated and
//! out-of-order sequence numbers are caught by the transport (`ipc::Inlet`), the rest here:
//!
//! * **non-finite**: a NaN or infinity in any number the consumer would use;
//! * **out of range**: a joint count other than the finger's, a preview longer than a sample
//!   holds, or an angle outside the joint's limits widened by [`LIMIT_MARGIN`] of their span
//!   (±[`NO_LIMIT`] rad for a joint without limits);
//! * **stale**: a period not after the last one the consumer used.

use crate::model::{Finger, MAX_JOINTS};
use crate::msg::{CommandSample, ReferenceSample, StateSample};
use crate::reference::{RefPoint, MAX_PREVIEW};

/// Fraction of a joint's span by which an angle may pass its limits (a reference or a
/// measurement slightly beyond them is still plausible).
pub const LIMIT_MARGIN: f64 = 0.1;

/// Largest plausible |angle| (rad) of a joint without limits: no finger turns 16 times.
pub const NO_LIMIT: f64 = 100.0;

/// Why a sample was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    NonFinite,
    OutOfRange,
    Stale,
}

impl Fault {
    pub fn describe(self) -> &'static str {
        match self {
            Fault::NonFinite => "a non-finite number",
            Fault::OutOfRange => "a value out of range",
            Fault::Stale => "a period not after the last one used",
        }
    }
}

/// The plausible angle range of every joint.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    joints: usize,
    lo: [f64; MAX_JOINTS],
    hi: [f64; MAX_JOINTS],
}

impl Limits {
    pub fn of(finger: &Finger) -> Self {
        let mut l = Limits {
            joints: finger.joints(),
            lo: [-NO_LIMIT; MAX_JOINTS],
            hi: [NO_LIMIT; MAX_JOINTS],
        };
        for (j, link) in finger.links().iter().enumerate().take(MAX_JOINTS) {
            if let (Some(min), Some(max)) = (link.min_angle, link.max_angle) {
                let m = LIMIT_MARGIN * (max - min);
                (l.lo[j], l.hi[j]) = (min - m, max + m);
            } else {
                l.lo[j] = link
                    .min_angle
                    .map_or(-NO_LIMIT, |v| v - LIMIT_MARGIN * v.abs());
                l.hi[j] = link
                    .max_angle
                    .map_or(NO_LIMIT, |v| v + LIMIT_MARGIN * v.abs());
            }
        }
        l
    }

    pub fn joints(&self) -> usize {
        self.joints
    }

    fn angles(&self, q: &[f64]) -> Result<(), Fault> {
        finite(q)?;
        let inside = q
            .iter()
            .zip(self.lo.iter().zip(&self.hi))
            .all(|(v, (lo, hi))| (*lo..=*hi).contains(v));
        if inside {
            Ok(())
        } else {
            Err(Fault::OutOfRange)
        }
    }

    /// Every point's angles within the limits and its rates and accelerations finite. One
    /// pass without branches over the window (the check is on the critical path of every
    /// step): a non-finite number anywhere is the verdict, otherwise an angle out of range.
    fn points<'a>(&self, points: impl Iterator<Item = &'a RefPoint>) -> Result<(), Fault> {
        let n = self.joints;
        // 0 x is 0 for a finite x and NaN otherwise; NaN survives the sum.
        let mut nan = 0.0;
        let mut inside = true;
        for p in points {
            for j in 0..n {
                let (q, lo, hi) = (p.q[j], self.lo[j], self.hi[j]);
                nan += q * 0.0 + p.qd[j] * 0.0 + p.qdd[j] * 0.0;
                inside &= (q >= lo) & (q <= hi);
            }
        }
        if !nan.is_finite() {
            Err(Fault::NonFinite)
        } else if !inside {
            Err(Fault::OutOfRange)
        } else {
            Ok(())
        }
    }
}

fn finite(v: &[f64]) -> Result<(), Fault> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(Fault::NonFinite)
    }
}

fn joints(got: u32, lim: &Limits) -> Result<(), Fault> {
    if got as usize == lim.joints {
        Ok(())
    } else {
        Err(Fault::OutOfRange)
    }
}

/// A reference sample: its times, every point of its preview window and z(tf).
pub fn reference(r: &ReferenceSample, lim: &Limits) -> Result<(), Fault> {
    reference_header(r, lim)?;
    lim.points(r.preview[..r.points as usize].iter().chain([&r.z_final]))
}

/// A reference sample's times and shape, not its window: what a controller answering from
/// gains computed ahead reads of it (it checks the window in full before the window is used).
pub fn reference_header(r: &ReferenceSample, lim: &Limits) -> Result<(), Fault> {
    finite(&[r.t, r.tf, r.spacing])?;
    joints(r.joints, lim)?;
    let points = r.points as usize;
    if points == 0 || points > MAX_PREVIEW || r.spacing < 0.0 || r.t < 0.0 {
        return Err(Fault::OutOfRange);
    }
    Ok(())
}

/// A state sample: time, angles and rates.
pub fn state(s: &StateSample, lim: &Limits) -> Result<(), Fault> {
    let n = lim.joints;
    finite(&[s.t])?;
    joints(s.joints, lim)?;
    angles(lim, &s.q[..n], &s.qd[..n])
}

/// Joint angles within the limits and finite rates.
pub fn angles(lim: &Limits, q: &[f64], qd: &[f64]) -> Result<(), Fault> {
    finite(qd)?;
    lim.angles(q)
}

/// A command sample: time and torques.
pub fn command(c: &CommandSample, lim: &Limits) -> Result<(), Fault> {
    finite(&[c.t])?;
    finite(&c.tau[..lim.joints])?;
    joints(c.joints, lim)
}

/// A period after `last` (none yet: any).
pub fn fresh(k: u64, last: Option<u64>) -> Result<(), Fault> {
    match last {
        Some(l) if k <= l => Err(Fault::Stale),
        _ => Ok(()),
    }
}

/// Rejected samples of one stream, by fault, with the first fault seen.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rejections {
    pub non_finite: u64,
    pub out_of_range: u64,
    pub stale: u64,
    pub first: Option<Fault>,
}

impl Rejections {
    /// Count `f`; true when it is the first rejection of the stream (worth a log line).
    pub fn add(&mut self, f: Fault) -> bool {
        match f {
            Fault::NonFinite => self.non_finite += 1,
            Fault::OutOfRange => self.out_of_range += 1,
            Fault::Stale => self.stale += 1,
        }
        let first = self.first.is_none();
        self.first.get_or_insert(f);
        first
    }

    pub fn total(&self) -> u64 {
        self.non_finite + self.out_of_range + self.stale
    }

    /// One line for a process's final report, with the transport's out-of-order count.
    pub fn describe(&self, out_of_order: u64) -> String {
        format!(
            "{} rejected ({} non-finite, {} out of range, {} stale, {} repeated or out of order)",
            self.total() + out_of_order,
            self.non_finite,
            self.out_of_range,
            self.stale,
            out_of_order
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Finger, Link};
    use crate::msg::blank;

    fn finger(limits: bool) -> Finger {
        let mut a = Link::new(0.05, 0.02, 1e-5);
        let b = Link::new(0.04, 0.01, 1e-5);
        if limits {
            (a.min_angle, a.max_angle) = (Some(0.0), Some(1.0));
        }
        Finger::new(vec![a, b]).unwrap()
    }

    fn good_state(lim: &Limits) -> StateSample {
        let mut s: StateSample = blank();
        s.joints = lim.joints() as u32;
        s.q[0] = 0.5;
        s
    }

    #[test]
    fn angles_pass_within_the_widened_limits_and_fail_beyond() {
        let lim = Limits::of(&finger(true));
        let mut s = good_state(&lim);
        assert_eq!(state(&s, &lim), Ok(()));
        s.q[0] = 1.09; // within 10 % of the span past the upper limit
        assert_eq!(state(&s, &lim), Ok(()));
        s.q[0] = 1.11;
        assert_eq!(state(&s, &lim), Err(Fault::OutOfRange));
        s.q[0] = -0.11;
        assert_eq!(state(&s, &lim), Err(Fault::OutOfRange));
        // The joint without limits: ±NO_LIMIT.
        s.q[0] = 0.5;
        s.q[1] = NO_LIMIT * 1.01;
        assert_eq!(state(&s, &lim), Err(Fault::OutOfRange));
        s.q[1] = -NO_LIMIT * 0.99;
        assert_eq!(state(&s, &lim), Ok(()));
        // A point of a reference's window beyond the limits, then another non-finite: a
        // non-finite number anywhere in the window is the verdict.
        let mut r: ReferenceSample = blank();
        (r.joints, r.points, r.spacing) = (2, 4, 0.01);
        r.preview[0].q[0] = 0.5;
        assert_eq!(reference(&r, &lim), Ok(()));
        r.preview[3].q[0] = 1.11;
        assert_eq!(reference(&r, &lim), Err(Fault::OutOfRange));
        r.preview[2].qd[1] = f64::NAN;
        assert_eq!(reference(&r, &lim), Err(Fault::NonFinite));
    }

    #[test]
    fn every_non_finite_number_of_a_sample_is_caught() {
        let lim = Limits::of(&finger(false));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut s = good_state(&lim);
            s.qd[1] = bad;
            assert_eq!(state(&s, &lim), Err(Fault::NonFinite));
            let mut c: CommandSample = blank();
            c.joints = 2;
            assert_eq!(command(&c, &lim), Ok(()));
            c.tau[1] = bad;
            assert_eq!(command(&c, &lim), Err(Fault::NonFinite));
            let mut r: ReferenceSample = blank();
            (r.joints, r.points, r.spacing) = (2, 3, 0.01);
            assert_eq!(reference(&r, &lim), Ok(()));
            r.preview[2].qdd[0] = bad;
            assert_eq!(reference(&r, &lim), Err(Fault::NonFinite));
            r.preview[2].qdd[0] = 0.0;
            r.preview[1].q[1] = bad;
            assert_eq!(reference(&r, &lim), Err(Fault::NonFinite));
            r.preview[1].q[1] = 0.0;
            r.preview[0].qd[0] = bad;
            assert_eq!(reference(&r, &lim), Err(Fault::NonFinite));
            r.preview[0].qd[0] = 0.0;
            r.preview[2].qdd[0] = bad;
            // A point past the window is not looked at.
            r.preview[2].qdd[0] = 0.0;
            r.preview[3].q[0] = bad;
            assert_eq!(reference(&r, &lim), Ok(()));
            r.z_final.q[1] = bad;
            assert_eq!(reference(&r, &lim), Err(Fault::NonFinite));
        }
    }

    #[test]
    fn shapes_and_periods_are_checked() {
        let lim = Limits::of(&finger(false));
        let mut r: ReferenceSample = blank();
        (r.joints, r.points, r.spacing) = (3, 1, 0.0);
        assert_eq!(reference(&r, &lim), Err(Fault::OutOfRange));
        r.joints = 2;
        assert_eq!(reference(&r, &lim), Ok(()));
        r.points = MAX_PREVIEW as u32 + 1;
        assert_eq!(reference(&r, &lim), Err(Fault::OutOfRange));
        assert_eq!(fresh(3, None), Ok(()));
        assert_eq!(fresh(3, Some(2)), Ok(()));
        assert_eq!(fresh(2, Some(2)), Err(Fault::Stale));
        let mut rej = Rejections::default();
        assert!(rej.add(Fault::Stale));
        assert!(!rej.add(Fault::NonFinite));
        assert_eq!((rej.total(), rej.first), (2, Some(Fault::Stale)));
        assert!(rej.describe(3).starts_with("5 rejected"));
    }
}
