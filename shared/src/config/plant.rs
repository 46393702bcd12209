//! `[plant]`: how the simulated finger differs from the controller's model (a real finger is
//! never the model). Every key's default leaves the plant the model, so a configuration without
//! the section (or with its defaults) runs bit for bit as before. Applied by plant-sim and the
//! in-process chain alike; the controller and the servo bridge's twin keep the nominal model.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::problems::{num, Problems};
use crate::model::{Finger, Link, ModelError};

/// One factor for every link, or one per link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(untagged)]
pub enum PerLink {
    All(f64),
    Each(Vec<f64>),
}

impl PerLink {
    /// The `n` values, or a problem for a list of another length.
    fn values(&self, key: &str, n: usize, p: &mut Problems) -> Option<Vec<f64>> {
        match self {
            PerLink::All(v) => Some(vec![*v; n]),
            PerLink::Each(v) if v.len() == n => Some(v.clone()),
            PerLink::Each(v) => {
                p.add(
                    key,
                    format!("expected one value or {n} (one per link), got {}", v.len()),
                );
                None
            }
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct PlantToml {
    /// Factor on each link's mass, 0.1 to 10 (one for all links, or one per link).
    pub mass_scale: PerLink,
    /// Factor on each link's length, 0.1 to 10 (the centre of mass moves with it).
    pub length_scale: PerLink,
    /// Factor on each link's centre-of-mass distance, 0.1 to 10 (at most the link's length).
    pub com_scale: PerLink,
    /// Factor on each link's inertia about its centre of mass, 0.1 to 10.
    pub inertia_scale: PerLink,
    /// Viscous friction per joint (N m s/rad), 0 to 1: τ_f = −b q̇.
    pub viscous_friction: PerLink,
    /// Coulomb friction per joint (N m), 0 to 1: τ_f = −c tanh(q̇ / 1e-3 rad/s).
    pub coulomb_friction: PerLink,
    /// Actuator torque limit (N m), 0 to 100; 0: none. A command beyond it saturates there.
    pub torque_limit: f64,
    /// Whole periods between a command and the plant applying it, 0 to 50 (zero torque before
    /// the first delayed command).
    pub delay_periods: u32,
    /// Standard deviation of the noise on each measured angle (rad), 0 to 0.1.
    pub angle_noise: f64,
    /// Standard deviation of the noise on each measured rate (rad/s), 0 to 10.
    pub rate_noise: f64,
    /// Seed of the measurement noise (the same seed, the same noise).
    pub seed: u64,
}

impl Default for PlantToml {
    fn default() -> Self {
        PlantToml {
            mass_scale: PerLink::All(1.0),
            length_scale: PerLink::All(1.0),
            com_scale: PerLink::All(1.0),
            inertia_scale: PerLink::All(1.0),
            viscous_friction: PerLink::All(0.0),
            coulomb_friction: PerLink::All(0.0),
            torque_limit: 0.0,
            delay_periods: 0,
            angle_noise: 0.0,
            rate_noise: 0.0,
            seed: 1,
        }
    }
}

/// The validated perturbation of one finger of `n` joints.
#[derive(Debug, Clone, PartialEq)]
pub struct Perturbation {
    pub mass: Vec<f64>,
    pub length: Vec<f64>,
    pub com: Vec<f64>,
    pub inertia: Vec<f64>,
    pub viscous: Vec<f64>,
    pub coulomb: Vec<f64>,
    /// `None`: no limit.
    pub torque_limit: Option<f64>,
    pub delay_periods: u32,
    pub angle_noise: f64,
    pub rate_noise: f64,
    pub seed: u64,
}

impl Perturbation {
    /// The simulated finger: `nominal`'s links scaled, with the extra viscous friction (the
    /// Coulomb friction is added to the plant's, [`crate::plant::Plant::add_coulomb`]).
    pub fn finger(&self, nominal: &Finger) -> Result<Finger, ModelError> {
        if self.is_nominal() {
            return Ok(nominal.clone());
        }
        let links = nominal
            .links()
            .iter()
            .enumerate()
            .map(|(i, l)| Link {
                length: l.length * self.length[i],
                mass: l.mass * self.mass[i],
                inertia: l.inertia * self.inertia[i],
                com: Some(l.com_distance() * self.length[i] * self.com[i]),
                friction: l.friction + self.viscous[i],
                ..*l
            })
            .collect();
        Finger::new(links)
    }

    /// True when the plant is the model (every key at its default but the seed).
    pub fn is_nominal(&self) -> bool {
        let ones = |v: &[f64]| v.iter().all(|x| *x == 1.0);
        let zeros = |v: &[f64]| v.iter().all(|x| *x == 0.0);
        ones(&self.mass)
            && ones(&self.length)
            && ones(&self.com)
            && ones(&self.inertia)
            && zeros(&self.viscous)
            && zeros(&self.coulomb)
            && self.torque_limit.is_none()
            && self.delay_periods == 0
            && self.angle_noise == 0.0
            && self.rate_noise == 0.0
    }
}

impl PlantToml {
    /// The perturbation of a finger of `n` joints; every problem reported.
    pub fn validate(&self, n: usize, p: &mut Problems) -> Option<Perturbation> {
        let mut each = |key: &str, v: &PerLink, lo: f64, hi: f64, unit: &str| {
            let vals = v.values(key, n, p)?;
            let bad = vals
                .iter()
                .find(|x| !(x.is_finite() && (lo..=hi).contains(*x)));
            if let Some(b) = bad {
                p.add(
                    key,
                    format!("must be {} to {}{unit}, got {}", num(lo), num(hi), num(*b)),
                );
                return None;
            }
            Some(vals)
        };
        let mass = each("plant.mass_scale", &self.mass_scale, 0.1, 10.0, "");
        let length = each("plant.length_scale", &self.length_scale, 0.1, 10.0, "");
        let com = each("plant.com_scale", &self.com_scale, 0.1, 10.0, "");
        let inertia = each("plant.inertia_scale", &self.inertia_scale, 0.1, 10.0, "");
        let viscous = each(
            "plant.viscous_friction",
            &self.viscous_friction,
            0.0,
            1.0,
            " N m s/rad",
        );
        let coulomb = each(
            "plant.coulomb_friction",
            &self.coulomb_friction,
            0.0,
            1.0,
            " N m",
        );
        let limit = p.range("plant.torque_limit", self.torque_limit, 0.0, 100.0, " N m");
        let delay = if self.delay_periods <= 50 {
            Some(self.delay_periods)
        } else {
            p.add(
                "plant.delay_periods",
                format!("must be 0 to 50, got {}", self.delay_periods),
            );
            None
        };
        let angle_noise = p.range("plant.angle_noise", self.angle_noise, 0.0, 0.1, " rad");
        let rate_noise = p.range("plant.rate_noise", self.rate_noise, 0.0, 10.0, " rad/s");
        Some(Perturbation {
            mass: mass?,
            length: length?,
            com: com?,
            inertia: inertia?,
            viscous: viscous?,
            coulomb: coulomb?,
            torque_limit: limit.filter(|l| *l > 0.0),
            delay_periods: delay?,
            angle_noise: angle_noise?,
            rate_noise: rate_noise?,
            seed: self.seed,
        })
    }
}
