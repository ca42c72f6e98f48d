//! The plants of a study drawn from the declared box, inside it or out of range.

use rand::Rng;

use crate::config::plant::{DisturbanceConfig, JointPerturbation, PlantConfig};
use crate::config::uncertainty::UncertaintyConfig;
use crate::scenario::Scenario;
use crate::sim::Plant;
use crate::util::error::{Error, Result};

use super::{Dim, ADDED_DISTURBANCE_FREQUENCY, MIN_SCALE, OUT_OF_RANGE_FACTOR};

/// The box of an `[uncertainty]` table, one entry per declared range (joints by plant name).
pub(super) fn dims(u: &UncertaintyConfig, sc: &Scenario) -> Vec<Dim> {
    let plant_joint = |name: &str| -> String {
        let names = sc.plant.joint_names();
        if names.iter().any(|n| n == name) {
            return name.to_string();
        }
        sc.chain
            .bodies
            .iter()
            .position(|b| b.joint == name)
            .map_or(name.to_string(), |k| names[k].clone())
    };
    let mut out = Vec::new();
    let mut push = |key: String, r: Option<[f64; 2]>, floor: f64| {
        if let Some([lo, hi]) = r {
            out.push(Dim { key, lo, hi, floor });
        }
    };
    for b in &u.bodies {
        push(
            format!("body.{}.mass_scale", b.body),
            b.mass_scale,
            MIN_SCALE,
        );
        push(
            format!("body.{}.inertia_scale", b.body),
            b.inertia_scale,
            MIN_SCALE,
        );
    }
    for j in &u.joints {
        let name = plant_joint(&j.joint);
        push(format!("joint.{name}.damping"), j.damping, 0.0);
        push(format!("joint.{name}.armature"), j.armature, 0.0);
        push(format!("joint.{name}.frictionloss"), j.frictionloss, 0.0);
        push(format!("joint.{name}.disturbance"), j.disturbance, 0.0);
    }
    out
}

/// The values of plant `k` of a set: uniform in the box (`inside`), or uniform in the widened
/// box until some value lies outside the declared one. A range of zero width stays a point.
pub(super) fn draw(box_: &[Dim], inside: bool, k: usize) -> Result<Vec<f64>> {
    let set = if inside { 0 } else { 1 };
    let mut r = crate::util::seeds::rng(
        crate::util::seeds::sample_seed(set, k),
        crate::util::seeds::STREAM_UNCERTAINTY_STUDY,
    );
    let varied = box_.iter().any(|d| d.hi > d.lo);
    if !inside && !varied {
        return Err(Error::Config(
            "the declared uncertainty has no range of non-zero width, so there is no plant \
             outside it to draw"
                .into(),
        ));
    }
    for _ in 0..10_000 {
        let v: Vec<f64> = box_
            .iter()
            .map(|d| {
                let (c, h) = (0.5 * (d.lo + d.hi), 0.5 * (d.hi - d.lo));
                let h = if inside { h } else { OUT_OF_RANGE_FACTOR * h };
                let (lo, hi) = ((c - h).max(d.floor), c + h);
                lo + (hi - lo) * r.gen::<f64>()
            })
            .collect();
        let outside = box_.iter().zip(&v).any(|(d, x)| *x < d.lo || *x > d.hi);
        if inside || outside {
            return Ok(v);
        }
    }
    Err(Error::Config(
        "no out-of-range plant found in 10000 draws (the widened box is the declared one)".into(),
    ))
}

/// The sum of the magnitude bounds of a joint's disturbance terms, and the terms scaled so
/// that it becomes `m` (a sine of [`ADDED_DISTURBANCE_FREQUENCY`] added when it has none).
fn set_disturbance(plant: &mut PlantConfig, joint: &str, m: f64) {
    let terms = &mut plant.perturbation.disturbance;
    let size = |d: &DisturbanceConfig| match d {
        DisturbanceConfig::Constant { value, .. } => value.abs(),
        DisturbanceConfig::Sine { amplitude, .. } => amplitude.abs(),
        DisturbanceConfig::Noise {
            std, components, ..
        } => std.abs() * (2.0 * *components as f64).sqrt(),
    };
    let total: f64 = terms.iter().filter(|d| d.joint() == joint).map(size).sum();
    if total == 0.0 {
        if m > 0.0 {
            terms.push(DisturbanceConfig::Sine {
                joint: joint.to_string(),
                amplitude: m,
                frequency: ADDED_DISTURBANCE_FREQUENCY,
                phase: 0.0,
            });
        }
        return;
    }
    let f = m / total;
    for d in terms.iter_mut().filter(|d| d.joint() == joint) {
        match d {
            DisturbanceConfig::Constant { value, .. } => *value *= f,
            DisturbanceConfig::Sine { amplitude, .. } => *amplitude *= f,
            DisturbanceConfig::Noise { std, .. } => *std *= f,
        }
    }
}

/// The plant with the drawn values set (scales on the model file's values, which the study
/// checks to be the nominal model's).
pub(super) fn drawn_plant(base: &PlantConfig, box_: &[Dim], values: &[f64]) -> PlantConfig {
    let mut p = base.clone();
    for (d, &v) in box_.iter().zip(values) {
        let parts: Vec<&str> = d.key.splitn(3, '.').collect();
        let (kind, name, field) = (parts[0], parts[1], parts[2]);
        if kind == "body" {
            let bodies = &mut p.perturbation.bodies;
            let i = bodies
                .iter()
                .position(|b| b.body == name)
                .unwrap_or_else(|| {
                    bodies.push(crate::config::plant::BodyPerturbation {
                        body: name.to_string(),
                        bodies: Vec::new(),
                        mass_scale: 1.0,
                        inertia_scale: 1.0,
                        com_shift: [0.0; 3],
                    });
                    bodies.len() - 1
                });
            match field {
                "mass_scale" => bodies[i].mass_scale = v,
                _ => bodies[i].inertia_scale = v,
            }
            continue;
        }
        if field == "disturbance" {
            set_disturbance(&mut p, name, v);
            continue;
        }
        let joints = &mut p.perturbation.joints;
        let j = JointPerturbation::entry(joints, name);
        match field {
            "damping" => {
                j.damping = Some(v);
                j.damping_scale = None;
            }
            "armature" => j.armature = Some(v),
            _ => j.frictionloss = Some(v),
        }
    }
    p
}
