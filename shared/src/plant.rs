//! The simulated finger: RK4 integration of the nonlinear dynamics with τ held over a period.

use nalgebra::SVector;
use thiserror::Error;

use crate::model::{Dynamics, Finger, MAX_JOINTS};

/// The plant could not be advanced.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
#[error(
    "plant integration failed at t = {t} s: the state or torque is not finite or M(q) is singular"
)]
pub struct PlantError {
    pub t: f64,
}

#[derive(Debug, Clone, Copy)]
enum Dyn {
    J1(Dynamics<1>),
    J2(Dynamics<2>),
    J3(Dynamics<3>),
    J4(Dynamics<4>),
}

/// A finger of any supported joint count with its state.
#[derive(Debug, Clone, Copy)]
pub struct Plant {
    dynamics: Dyn,
    joints: usize,
    substeps: u32,
    pub t: f64,
    pub q: [f64; MAX_JOINTS],
    pub qd: [f64; MAX_JOINTS],
}

/// Advance (`q`, `qd`) by `dt` under `tau` held, in `substeps` RK4 steps; false when a step
/// fails (not finite, or M(q) singular).
pub(crate) fn advance<const J: usize>(
    d: &Dynamics<J>,
    q: &mut [f64; MAX_JOINTS],
    qd: &mut [f64; MAX_JOINTS],
    tau: &[f64; MAX_JOINTS],
    dt: f64,
    substeps: u32,
) -> bool {
    let mut x = SVector::<f64, J>::from_fn(|i, _| q[i]);
    let mut v = SVector::<f64, J>::from_fn(|i, _| qd[i]);
    let t = SVector::<f64, J>::from_fn(|i, _| tau[i]);
    let h = dt / substeps as f64;
    for _ in 0..substeps {
        match d.rk4(&x, &v, &t, h) {
            Some((xn, vn)) => {
                x = xn;
                v = vn;
            }
            None => return false,
        }
    }
    for i in 0..J {
        q[i] = x[i];
        qd[i] = v[i];
    }
    true
}

impl Plant {
    pub fn new(finger: &Finger, q0: &[f64], qd0: &[f64], substeps: u32) -> Self {
        let dynamics = match finger.joints() {
            1 => Dyn::J1(finger.dynamics()),
            2 => Dyn::J2(finger.dynamics()),
            3 => Dyn::J3(finger.dynamics()),
            _ => Dyn::J4(finger.dynamics()),
        };
        let mut q = [0.0; MAX_JOINTS];
        let mut qd = [0.0; MAX_JOINTS];
        let n = finger.joints();
        q[..n].copy_from_slice(&q0[..n]);
        qd[..n].copy_from_slice(&qd0[..n]);
        Plant {
            dynamics,
            joints: n,
            substeps: substeps.max(1),
            t: 0.0,
            q,
            qd,
        }
    }

    pub fn joints(&self) -> usize {
        self.joints
    }

    /// Coulomb friction per joint (N m; see [`crate::model::COULOMB_SMOOTHING`]) on top of the
    /// links' own.
    pub fn add_coulomb(&mut self, c: &[f64]) {
        fn set<const J: usize>(d: &mut Dynamics<J>, c: &[f64]) {
            for (k, v) in c.iter().take(J).enumerate() {
                d.coulomb[k] += *v;
            }
        }
        match &mut self.dynamics {
            Dyn::J1(d) => set(d, c),
            Dyn::J2(d) => set(d, c),
            Dyn::J3(d) => set(d, c),
            Dyn::J4(d) => set(d, c),
        }
    }

    /// Advance by `dt` under torques `tau` (N m) held constant.
    pub fn step(&mut self, tau: &[f64; MAX_JOINTS], dt: f64) -> Result<(), PlantError> {
        let ok = match &self.dynamics {
            Dyn::J1(d) => advance(d, &mut self.q, &mut self.qd, tau, dt, self.substeps),
            Dyn::J2(d) => advance(d, &mut self.q, &mut self.qd, tau, dt, self.substeps),
            Dyn::J3(d) => advance(d, &mut self.q, &mut self.qd, tau, dt, self.substeps),
            Dyn::J4(d) => advance(d, &mut self.q, &mut self.qd, tau, dt, self.substeps),
        };
        if ok {
            self.t += dt;
            Ok(())
        } else {
            Err(PlantError { t: self.t })
        }
    }
}
