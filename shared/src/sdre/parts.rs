//! Where a controller step spends its time: the step marks the end of each part on a
//! [`Laps`]; production passes [`NoLaps`] (every mark compiles away), a profile a
//! [`PartClock`].

use std::time::Instant;

/// The parts of a step, in the order they run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// `predicted`, ahead: the state one period on by the model and the preview window moved
    /// on by a period.
    Predict,
    /// The checks of the reference sample and the state (`shared::check`).
    Check,
    /// The disturbance observer's update (`controller.disturbance = "observer"`).
    Observer,
    /// M, C, G at the state, M⁻¹, and the SDC pair A, B, E.
    Model,
    /// The steady-state Riccati solution Pss (Newton–Kleinman, warm), with its stability check.
    Riccati,
    /// D from Acl D + D Aclᵀ = E.
    Lyapunov,
    /// Balancing Acl, Φ = e^{Acl τ}, S⁻¹, P(t) and L.
    Horizon,
    /// The tracking vector g (the preview integrals for `preview`: segment moments, the held
    /// tail, the two recursions).
    Tracking,
    /// The torque u = −R⁻¹ Bᵀ (P x − g) + G and its checks.
    Law,
}

impl Part {
    pub const ALL: [Part; 9] = [
        Part::Predict,
        Part::Check,
        Part::Observer,
        Part::Model,
        Part::Riccati,
        Part::Lyapunov,
        Part::Horizon,
        Part::Tracking,
        Part::Law,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Part::Predict => "predict",
            Part::Check => "check",
            Part::Observer => "observer",
            Part::Model => "model",
            Part::Riccati => "riccati",
            Part::Lyapunov => "lyapunov",
            Part::Horizon => "horizon",
            Part::Tracking => "tracking",
            Part::Law => "law",
        }
    }
}

/// Receives the end of each part of a step.
pub trait Laps {
    /// `part` has just ended.
    fn lap(&mut self, part: Part);
}

/// No profiling (the production path).
pub struct NoLaps;

impl Laps for NoLaps {
    #[inline(always)]
    fn lap(&mut self, _: Part) {}
}

/// Nanoseconds per part of the steps since [`PartClock::start`].
#[derive(Debug, Clone, Copy)]
pub struct PartClock {
    last: Instant,
    pub ns: [u64; Part::ALL.len()],
}

impl PartClock {
    /// A clock whose first part begins now.
    pub fn start() -> Self {
        PartClock {
            last: Instant::now(),
            ns: [0; Part::ALL.len()],
        }
    }
}

impl Laps for PartClock {
    fn lap(&mut self, part: Part) {
        let now = Instant::now();
        self.ns[part as usize] += (now - self.last).as_nanos() as u64;
        self.last = now;
    }
}
