//! The in-process chain: the process crates' step APIs (reference-gen's [`RefGen`], the
//! [`Controller`], [`PlantSim`]) composed on one thread, one row per period. It is the same
//! chain as the process set with another transport: a lockstep run through the processes
//! gives the same rows bit for bit, and a failed step holds the last torques in both.

use controller::Controller;
use plant_sim::PlantSim;
use reference_gen::RefGen;
use shared::config::Config;
use shared::model::MAX_JOINTS;
use shared::msg::{CommandFlags, CommandSample, ReferenceSample};
use shared::plant::PlantError;
use shared::sdre::Diagnostics;

/// One period k: time t_k, the state x(t_k), the reference z(t_k) and the torque computed from
/// them (held over [t_k, t_k+1]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Row {
    /// The period index k.
    pub k: u64,
    pub t: f64,
    pub q: [f64; MAX_JOINTS],
    pub qd: [f64; MAX_JOINTS],
    pub z: [f64; MAX_JOINTS],
    pub zd: [f64; MAX_JOINTS],
    pub tau: [f64; MAX_JOINTS],
    pub diagnostics: Diagnostics,
    /// `STEP_FAILED` when the controller held its last torques.
    pub flags: CommandFlags,
}

/// The closed loop of one configuration, stepped one period at a time.
pub struct Chain<'c> {
    refgen: RefGen<'c>,
    controller: Controller,
    plant: PlantSim,
    reference: Box<ReferenceSample>,
    command: Box<CommandSample>,
    k: u64,
}

impl<'c> Chain<'c> {
    pub fn new(cfg: &'c Config) -> Self {
        Chain {
            refgen: RefGen::new(cfg),
            controller: Controller::new(cfg),
            plant: PlantSim::new(cfg),
            reference: Box::new(shared::msg::blank()),
            command: Box::new(shared::msg::blank()),
            k: 0,
        }
    }

    /// Rows still to come.
    pub fn remaining(&self) -> usize {
        (self.refgen.last_k() + 1).saturating_sub(self.k) as usize
    }

    /// The controller's disturbance estimate at the last row (N m; zero without an observer).
    pub fn estimate(&self) -> &[f64; MAX_JOINTS] {
        self.controller.estimate()
    }

    /// Steps of the controller that failed so far.
    pub fn failures(&self) -> u64 {
        self.controller.failures
    }

    /// Compute the row of the current period and advance the plant to the next one (not past
    /// tf). No allocation.
    pub fn step(&mut self) -> Result<Row, PlantError> {
        self.refgen.fill(self.k, 0, 0, &mut self.reference);
        let r = &self.reference;
        let p = self.plant.plant();
        let out = self.controller.step(r, &p.q, &p.qd);
        let z = &r.preview[0];
        let row = Row {
            k: self.k,
            t: r.t,
            q: p.q,
            qd: p.qd,
            z: z.q,
            zd: z.qd,
            tau: out.tau,
            diagnostics: out.diagnostics,
            flags: out.flags,
        };
        // A window rejected after its command (answered from gains computed ahead) leaves
        // nothing planned; the next step solves in full and checks its own reference.
        let _rejected = self.controller.ahead(r, &p.q, &p.qd, &out.tau);
        self.command.k = self.k;
        self.command.tau = out.tau;
        self.plant.step(&self.command)?;
        self.k += 1;
        Ok(row)
    }
}

/// Run a whole configuration; `progress(done, total)` is called every 1000 periods and at the
/// end.
pub fn run_in_process(
    cfg: &Config,
    mut progress: impl FnMut(usize, usize),
) -> Result<Vec<Row>, PlantError> {
    let mut chain = Chain::new(cfg);
    let total = chain.remaining();
    let mut rows = Vec::with_capacity(total);
    while chain.remaining() > 0 {
        rows.push(chain.step()?);
        if rows.len() % 1000 == 0 || rows.len() == total {
            progress(rows.len(), total);
        }
    }
    Ok(rows)
}
