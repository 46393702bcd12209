//! The in-process simulation: reference, controller and plant in one loop, one row per period.

use thiserror::Error;

use crate::config::Config;
use crate::model::MAX_JOINTS;
use crate::plant::{Plant, PlantError};
use crate::reference::{RefPoint, MAX_PREVIEW};
use crate::sdre::{AnyTracker, Diagnostics, SdreError, StepInput};

/// One period k: time t_k, the state x(t_k), the reference z(t_k) and the torque computed from
/// them (held over [t_k, t_k+1]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Row {
    pub t: f64,
    pub q: [f64; MAX_JOINTS],
    pub qd: [f64; MAX_JOINTS],
    pub z: [f64; MAX_JOINTS],
    pub zd: [f64; MAX_JOINTS],
    pub tau: [f64; MAX_JOINTS],
    pub diagnostics: Diagnostics,
}

/// Why a simulation stopped early.
#[derive(Debug, Error)]
pub enum SimError {
    #[error("controller step failed at t = {t} s: {source}")]
    Controller { t: f64, source: SdreError },
    #[error(transparent)]
    Plant(#[from] PlantError),
}

/// Time of period k (computed, never accumulated, so every process agrees bit for bit).
#[inline]
pub fn time_of(k: usize, period: f64) -> f64 {
    k as f64 * period
}

/// The preview window and z(tf) at period k.
pub struct ReferenceWindow {
    pub points: [RefPoint; MAX_PREVIEW],
    pub len: usize,
    pub spacing: f64,
    pub z_final: RefPoint,
}

impl ReferenceWindow {
    pub fn new(cfg: &Config) -> Self {
        ReferenceWindow {
            points: [RefPoint::default(); MAX_PREVIEW],
            len: cfg.preview_points,
            spacing: cfg.preview_spacing,
            z_final: cfg.reference.at(cfg.duration, cfg.joints()),
        }
    }
    /// Sample the window at t (allocation-free).
    pub fn fill(&mut self, cfg: &Config, t: f64) {
        cfg.reference
            .sample(t, self.spacing, cfg.joints(), &mut self.points[..self.len]);
    }
    pub fn input<'a>(&'a self, t: f64, q: &'a [f64], qd: &'a [f64]) -> StepInput<'a> {
        StepInput {
            t,
            q,
            qd,
            z: &self.points[0],
            z_final: &self.z_final,
            preview: &self.points[..self.len],
            spacing: self.spacing,
        }
    }
}

/// The closed loop of one configuration, stepped one period at a time.
pub struct Simulation<'c> {
    cfg: &'c Config,
    tracker: AnyTracker,
    plant: Plant,
    window: Box<ReferenceWindow>,
    k: usize,
}

impl<'c> Simulation<'c> {
    pub fn new(cfg: &'c Config) -> Self {
        Simulation {
            cfg,
            tracker: AnyTracker::new(&cfg.finger, &cfg.weights, cfg.variant, cfg.duration),
            plant: Plant::new(
                &cfg.finger,
                &cfg.initial_angles,
                &cfg.initial_rates,
                cfg.plant_substeps,
            ),
            window: Box::new(ReferenceWindow::new(cfg)),
            k: 0,
        }
    }

    /// Rows still to come.
    pub fn remaining(&self) -> usize {
        (self.cfg.steps() + 1).saturating_sub(self.k)
    }

    /// Compute the row of the current period and advance the plant to the next one
    /// (the plant is not advanced past tf). No allocation.
    pub fn step(&mut self) -> Result<Row, SimError> {
        let cfg = self.cfg;
        let n = cfg.joints();
        let t = time_of(self.k, cfg.period);
        self.window.fill(cfg, t);
        let out = self
            .tracker
            .step(
                &self
                    .window
                    .input(t, &self.plant.q[..n], &self.plant.qd[..n]),
            )
            .map_err(|source| SimError::Controller { t, source })?;
        let z = &self.window.points[0];
        let row = Row {
            t,
            q: self.plant.q,
            qd: self.plant.qd,
            z: z.q,
            zd: z.qd,
            tau: out.tau,
            diagnostics: out.diagnostics,
        };
        if self.k < cfg.steps() {
            self.plant.step(&out.tau, cfg.period)?;
        }
        self.k += 1;
        Ok(row)
    }
}

/// Run a whole configuration; `progress(done, total)` is called every 1000 periods and at the end.
pub fn run_in_process(
    cfg: &Config,
    mut progress: impl FnMut(usize, usize),
) -> Result<Vec<Row>, SimError> {
    let total = cfg.steps() + 1;
    let mut rows = Vec::with_capacity(total);
    let mut sim = Simulation::new(cfg);
    while sim.remaining() > 0 {
        rows.push(sim.step()?);
        if rows.len() % 1000 == 0 || rows.len() == total {
            progress(rows.len(), total);
        }
    }
    Ok(rows)
}
