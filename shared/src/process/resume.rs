//! Where a restarted servo bridge starts its twin: the last state the set published for a
//! finger, handed over on the command line (`--resume FINGER=q1,q2,…/qd1,qd2,…`, radians and
//! rad/s), so the state it publishes and the pulses it writes go on from there instead of
//! jumping back to the configuration's initial state.

use std::fmt;
use std::str::FromStr;

/// A finger's state to start from.
#[derive(Debug, Clone, PartialEq)]
pub struct Resume {
    pub finger: String,
    /// Joint angles (rad).
    pub q: Vec<f64>,
    /// Joint rates (rad/s).
    pub qd: Vec<f64>,
}

impl fmt::Display for Resume {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        // `{:?}` of an f64 is its shortest exact form: the values round-trip bit for bit.
        let list = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:?}"))
                .collect::<Vec<_>>()
                .join(",")
        };
        write!(f, "{}={}/{}", self.finger, list(&self.q), list(&self.qd))
    }
}

impl FromStr for Resume {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let bad = |why: &str| format!("--resume `{s}`: {why} (expected FINGER=q1,q2,…/qd1,qd2,…)");
        let (finger, state) = s.split_once('=').ok_or_else(|| bad("no `=`"))?;
        let (q, qd) = state.split_once('/').ok_or_else(|| bad("no `/`"))?;
        let list = |v: &str| -> Result<Vec<f64>, String> {
            v.split(',')
                .map(|x| match x.trim().parse::<f64>() {
                    Ok(x) if x.is_finite() => Ok(x),
                    _ => Err(bad(&format!("`{x}` is not a finite number"))),
                })
                .collect()
        };
        let (q, qd) = (list(q)?, list(qd)?);
        if finger.is_empty() {
            return Err(bad("no finger"));
        }
        if q.len() != qd.len() {
            return Err(bad("as many rates as angles are needed"));
        }
        Ok(Resume {
            finger: finger.to_string(),
            q,
            qd,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resume_round_trips_bit_for_bit_and_bad_ones_are_refused() {
        let r = Resume {
            finger: "thumb".into(),
            q: vec![0.1 + 0.2, -1e-300],
            qd: vec![3.0, f64::MIN_POSITIVE],
        };
        assert_eq!(r.to_string().parse::<Resume>(), Ok(r));
        for bad in [
            "thumb",
            "thumb=1,2",
            "=1/2",
            "thumb=1,2/3",
            "thumb=NaN/0",
            "t=1/inf",
        ] {
            assert!(bad.parse::<Resume>().is_err(), "{bad}");
        }
    }
}
