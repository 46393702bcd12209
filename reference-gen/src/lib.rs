//! reference-gen: owns the clock and the desired trajectory z(t) (docs/architecture.md §1, §3). [`RefGen`]
//! fills the reference sample of period k with its preview window; [`run`] publishes one per
//! period, in lockstep with the plant's state or on absolute deadlines.

use shared::clock::time_of;
use shared::config::Config;
use shared::msg::ReferenceSample;
use shared::reference::RefPoint;

mod run;

pub use run::run;

/// The reference of one configuration, period by period.
pub struct RefGen<'c> {
    cfg: &'c Config,
    z_final: RefPoint,
    last_k: u64,
}

impl<'c> RefGen<'c> {
    pub fn new(cfg: &'c Config) -> Self {
        RefGen {
            cfg,
            z_final: cfg.reference.at(cfg.duration, cfg.joints()),
            last_k: cfg.steps() as u64,
        }
    }

    /// Index of the last period of the run.
    pub fn last_k(&self) -> u64 {
        self.last_k
    }

    /// Fill `r` with the reference of period `k`: z(t_k) and its preview window, z(tf), and
    /// what the loop knows of its schedule (allocation-free).
    pub fn fill(&self, k: u64, scheduled_ns: u64, misses: u64, r: &mut ReferenceSample) {
        let cfg = self.cfg;
        let n = cfg.joints();
        let points = cfg.preview_points;
        let t = time_of(k as usize, cfg.period);
        r.k = k;
        r.t = t;
        r.joints = n as u32;
        r.points = points as u32;
        r.spacing = cfg.preview_spacing;
        r.tf = cfg.duration;
        r.z_final = self.z_final;
        cfg.reference
            .sample(t, cfg.preview_spacing, n, &mut r.preview[..points]);
        r.scheduled_ns = scheduled_ns;
        r.deadline_misses = misses;
        r.last_k = self.last_k;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sample_of_period_k_is_the_reference_and_its_window() {
        let cfg = shared::config::builtin_default();
        let g = RefGen::new(&cfg);
        let mut r: ReferenceSample = shared::msg::blank();
        g.fill(1500, 7, 2, &mut r);
        assert_eq!(
            (r.k, r.t, r.scheduled_ns, r.deadline_misses),
            (1500, 1.5, 7, 2)
        );
        assert_eq!(r.last_k, 10_000);
        assert_eq!(r.points as usize, cfg.preview_points);
        // The thesis' sine on every joint, its rate the cosine.
        let s = cfg.preview_spacing;
        for (i, p) in r.preview[..cfg.preview_points].iter().enumerate() {
            let t = 1.5 + i as f64 * s;
            assert!((p.q[0] - t.sin()).abs() < 1e-12 && (p.qd[1] - t.cos()).abs() < 1e-12);
        }
        assert!((r.z_final.q[0] - 10f64.sin()).abs() < 1e-12);
    }
}
