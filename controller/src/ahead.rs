//! The `predicted` schedule's half of the controller: after it has answered period k, it
//! predicts the state of period k + 1 with the model under the torques it just sent, moves the
//! reference's preview window on by one period, and solves the SDRE there; the step of k + 1
//! then only applies the control law, if its reference is k + 1 and its state is within the
//! tolerances of the prediction (otherwise it solves again and counts it).

use shared::check::{self, Fault};
use shared::config::Prediction;
use shared::model::MAX_JOINTS;
use shared::msg::ReferenceSample;
use shared::reference::shift_window;
use shared::sdre::{Laps, NoLaps, StepInput};

use crate::Controller;

/// What gains computed ahead were computed for.
#[derive(Debug, Clone, Copy)]
pub struct Predicted {
    /// The reference period they answer.
    pub k: u64,
    pub q: [f64; MAX_JOINTS],
    pub qd: [f64; MAX_JOINTS],
}

impl Predicted {
    /// Whether they answer reference `k` at the measured state (`q`, `qd`).
    pub fn answers(&self, k: u64, q: &[f64], qd: &[f64], tol: &Prediction) -> bool {
        let near = |a: &[f64], b: &[f64], t: f64| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= t);
        k == self.k
            && near(q, &self.q, tol.angle_tolerance)
            && near(qd, &self.qd, tol.rate_tolerance)
    }
}

/// The next period's problem, set up by [`Controller::plan`] for [`Controller::solve_ahead`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct Plan {
    at: Predicted,
    t: f64,
    points: usize,
    spacing: f64,
    z_final: shared::reference::RefPoint,
}

impl Controller {
    /// After answering `r` at (`q`, `qd`) with `tau`: compute the gains of the next period
    /// ([`Controller::plan`] then [`Controller::solve_ahead`]).
    pub fn ahead(
        &mut self,
        r: &ReferenceSample,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
    ) -> Option<Fault> {
        let fault = self.plan(r, q, qd, tau);
        self.solve_ahead_with(&mut NoLaps);
        fault
    }

    /// Set up the next period's problem from `r`, answered at (`q`, `qd`) with `tau`: the
    /// state the model predicts one period on and the preview window moved on by one period
    /// (nothing unless [`Controller::computes_ahead`], or after the last period). A few
    /// microseconds; the sample is not needed afterwards. No allocation.
    ///
    /// The reference's window is checked here before it is used; a fault is returned when the
    /// step that answered `r` did not read the window (it answered from gains computed ahead,
    /// so the rejection is the caller's to count) and nothing is planned: the next step then
    /// solves in full from its own reference.
    pub fn plan(
        &mut self,
        r: &ReferenceSample,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
    ) -> Option<Fault> {
        self.predicted = None;
        self.plan = None;
        self.tracker.discard_gains();
        // Only a step answered from gains computed ahead leaves the window unchecked.
        let unchecked = std::mem::take(&mut self.window_unchecked);
        if !self.computes_ahead() {
            return None;
        }
        if let Err(fault) = check::reference(r, &self.limits) {
            return unchecked.then_some(fault);
        }
        if r.k >= r.last_k {
            return None;
        }
        let n = self.joints;
        // The plant sees the torques sent plus the disturbance: predict with its estimate.
        let mut seen = [0.0; MAX_JOINTS];
        for (s, (t, d)) in seen.iter_mut().zip(tau.iter().zip(&self.estimate)).take(n) {
            *s = t + d;
        }
        // No prediction (the model failed there): nothing planned, and nothing rejected.
        let (pq, pqd) = self
            .tracker
            .predict(&q[..n], &qd[..n], &seen[..n], self.period)?;
        let points = (r.points as usize).min(r.preview.len());
        shift_window(
            &r.preview[..points],
            r.spacing,
            self.period,
            n,
            &mut self.window[..points],
        );
        self.plan = Some(Plan {
            at: Predicted {
                k: r.k + 1,
                q: pq,
                qd: pqd,
            },
            t: r.t + self.period,
            points,
            spacing: r.spacing,
            z_final: r.z_final,
        });
        None
    }

    /// Whether a problem is planned ([`Controller::plan`]) and not solved yet.
    pub fn planned(&self) -> bool {
        self.plan.is_some()
    }

    /// Solve the SDRE of the planned problem and keep its gains for the next step (a failed
    /// solve keeps none: the next step then solves in full). No allocation.
    pub fn solve_ahead(&mut self) {
        self.solve_ahead_with(&mut NoLaps)
    }

    /// [`Controller::solve_ahead`], marking the end of each part on `laps`.
    pub fn solve_ahead_with(&mut self, laps: &mut impl Laps) {
        let Some(plan) = self.plan.take() else {
            return;
        };
        let n = self.joints;
        let window = &self.window[..plan.points];
        let input = StepInput {
            t: plan.t,
            q: &plan.at.q[..n],
            qd: &plan.at.qd[..n],
            z: &window[0],
            z_final: &plan.z_final,
            preview: window,
            spacing: plan.spacing,
        };
        if self.tracker.prepare_with(&input, laps).is_ok() {
            self.predicted = Some(plan.at);
        }
    }
}
