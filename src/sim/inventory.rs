//! Inventory of every difference between the controller's nominal model and the plant.
//!
//! It compares the nominal chain (from the URDF the controller knows) with the compiled,
//! perturbed MuJoCo model, and says for each difference whether it comes from the model file
//! itself (armature, friction loss or damping that users otherwise trip over) or from the
//! declared perturbation.

use std::fmt;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;

use super::plant::{FileValues, MujocoPlant};
use super::Plant;
use crate::dynamics::reduce::add_inertia;
use crate::dynamics::{UrdfModel, GRAVITY};
use mujoco_rs::prelude::MjModel;

/// One difference.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Entry {
    /// What differs, e.g. `link2.mass [kg]`.
    pub item: String,
    pub nominal: String,
    pub plant: String,
    /// `model file` or `perturbation`.
    pub source: String,
}

/// All differences, plus the simulation settings for the record.
#[derive(Debug, Clone, Serialize)]
pub struct Inventory {
    pub model_file: String,
    pub timestep: f64,
    pub integrator: String,
    pub control_period: f64,
    pub notices: Vec<String>,
    pub differences: Vec<Entry>,
}

const REL: f64 = 1e-9;

fn differs(a: f64, b: f64) -> bool {
    (a - b).abs() > REL * a.abs().max(b.abs()).max(1e-12)
}

fn fmt_v(v: &[f64]) -> String {
    let parts: Vec<String> = v
        .iter()
        .map(|x| crate::util::validate::show_fixed(*x, 6))
        .collect();
    format!("[{}]", parts.join(", "))
}

fn fmt_m(m: &Matrix3<f64>) -> String {
    let rows: Vec<String> = (0..3)
        .map(|r| fmt_v(&[m[(r, 0)], m[(r, 1)], m[(r, 2)]]))
        .collect();
    format!("[{}]", rows.join(", "))
}

/// Collects the differences, each marked as coming from the model file or from a declared
/// perturbation.
struct Collector(Vec<Entry>);

impl Collector {
    fn push(&mut self, item: String, nominal: String, plant: String, from_file: bool) {
        self.0.push(Entry {
            item,
            nominal,
            plant,
            source: if from_file {
                "model file"
            } else {
                "perturbation"
            }
            .into(),
        })
    }
}

/// Builds the inventory of `plant` against the nominal `chain`.
pub fn inventory(chain: &UrdfModel, plant: &MujocoPlant) -> Inventory {
    let m = plant.model();
    let file = plant.file_values();
    let mut c = Collector(Vec::new());
    gravity(&mut c, m);
    bodies(&mut c, chain, plant);
    kinematics(&mut c, chain, plant);
    joints(&mut c, chain, plant, file);
    let integ = super::integrator_name(m.opt().integrator);
    Inventory {
        model_file: plant.path().display().to_string(),
        timestep: plant.timestep(),
        integrator: integ.into(),
        control_period: plant.control_period(),
        notices: plant.notices().to_vec(),
        differences: c.0,
    }
}

/// Gravity of the model against the nominal's.
fn gravity(c: &mut Collector, m: &MjModel) {
    let g = m.opt().gravity;
    let g_nom = [0.0, 0.0, -GRAVITY];
    if (0..3).any(|a| differs(g[a], g_nom[a])) {
        c.push("gravity [m/s^2]".into(), fmt_v(&g_nom), fmt_v(&g), true);
    }
}

/// A body's mass, centre of mass and inertia about it, in a joint frame: origin at the joint
/// anchor, world axes, at the reference pose (controlled joints at 0, the others where they
/// are held).
#[derive(Clone, Copy)]
struct Lump {
    mass: f64,
    com: Vector3<f64>,
    inertia: Matrix3<f64>,
}

/// Per controlled joint `k`, the lump of every plant body it moves without another controlled
/// joint in between (its own body, fixed children, uncontrolled fingers), with inertials
/// from `vals`: as the nominal model merges them.
fn plant_lumps(plant: &MujocoPlant, vals: &FileValues) -> Vec<Lump> {
    let m = plant.model();
    let ids = plant.joint_ids();
    let mut d = mujoco_rs::prelude::MjData::new(m);
    d.qpos_mut().copy_from_slice(plant.held_qpos());
    for &a in plant.qpos_addresses() {
        d.qpos_mut()[a] = 0.0;
    }
    d.forward();
    let nbody = m.nbody() as usize;
    let owner_of = |mut b: usize| -> Option<usize> {
        while b != 0 {
            if let Some(k) = ids.iter().rposition(|&j| m.jnt_bodyid()[j] as usize == b) {
                return Some(k);
            }
            b = m.body_parentid()[b] as usize;
        }
        None
    };
    let mut lumps: Vec<(f64, Vector3<f64>, Matrix3<f64>)> =
        vec![(0.0, Vector3::zeros(), Matrix3::zeros()); ids.len()];
    for b in 1..nbody {
        let Some(k) = owner_of(b) else { continue };
        let x = d.xmat()[b];
        let rot = Matrix3::from_row_slice(&x);
        let p = d.xpos()[b];
        let frame = Isometry3::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rot)),
        );
        let (mm, c, i) = &mut lumps[k];
        add_inertia(
            (mm, c, i),
            vals.body_mass[b],
            &Vector3::from(vals.body_ipos[b]),
            &vals.body_inertia[b],
            &frame,
        );
    }
    lumps
        .into_iter()
        .zip(&ids)
        .map(|((mass, com, inertia), &j)| Lump {
            mass,
            com: com - Vector3::from(d.xanchor()[j]),
            inertia,
        })
        .collect()
}

/// The nominal bodies' lumps in their joint frames at q = 0.
fn nominal_lumps(chain: &UrdfModel) -> Vec<Lump> {
    let mut poses: Vec<Isometry3<f64>> = Vec::new();
    chain
        .bodies
        .iter()
        .map(|b| {
            let parent = b
                .parent
                .map(|p| poses[p])
                .unwrap_or_else(Isometry3::identity);
            let frame = parent * b.origin;
            poses.push(frame);
            let r = frame.rotation.to_rotation_matrix().into_inner();
            Lump {
                mass: b.mass,
                com: r * b.com,
                inertia: r * b.inertia * r.transpose(),
            }
        })
        .collect()
}

/// Per body: mass, centre of mass and inertia, matched through the joints (the body the k-th
/// controlled joint moves on either side) and compared in joint frames, bodies merged on one
/// side merged on the other too.
fn bodies(c: &mut Collector, chain: &UrdfModel, plant: &MujocoPlant) {
    let nominal = nominal_lumps(chain);
    let now = plant_lumps(plant, &plant.compiled_values());
    let file = plant_lumps(plant, plant.file_values());
    for (k, b) in chain.bodies.iter().enumerate() {
        let (Some(nom), Some(got), Some(orig)) = (nominal.get(k), now.get(k), file.get(k)) else {
            c.push(b.name.clone(), "body".into(), "missing".into(), true);
            continue;
        };
        if differs(nom.mass, got.mass) {
            c.push(
                format!("{}.mass [kg]", b.name),
                crate::util::validate::show_fixed(nom.mass, 6),
                crate::util::validate::show_fixed(got.mass, 6),
                !differs(got.mass, orig.mass),
            );
        }
        if (got.com - nom.com).abs().max() > 1e-9 {
            c.push(
                format!("{}.com [m]", b.name),
                fmt_v(nom.com.as_slice()),
                fmt_v(got.com.as_slice()),
                (got.com - orig.com).abs().max() <= 1e-12,
            );
        }
        if (got.inertia - nom.inertia).abs().max() > 1e-9 * nom.inertia.abs().max().max(1e-12) {
            c.push(
                format!("{}.inertia about COM [kg m^2]", b.name),
                fmt_m(&nom.inertia),
                fmt_m(&got.inertia),
                (got.inertia - orig.inertia).abs().max() <= 1e-12,
            );
        }
    }
}

/// Kinematics at q = 0: joint axes in the world and joint anchors relative to the first
/// joint's (where the arm stands in the world does not change its dynamics).
fn kinematics(c: &mut Collector, chain: &UrdfModel, plant: &MujocoPlant) {
    let m = plant.model();
    {
        let mut d = mujoco_rs::prelude::MjData::new(m);
        d.qpos_mut().copy_from_slice(plant.held_qpos());
        for &a in plant.qpos_addresses() {
            d.qpos_mut()[a] = 0.0;
        }
        d.forward();
        let mut poses: Vec<nalgebra::Isometry3<f64>> = Vec::new();
        let mut base: Option<(nalgebra::Vector3<f64>, [f64; 3])> = None;
        let ids = plant.joint_ids();
        for (k, b) in chain.bodies.iter().enumerate() {
            let parent = b
                .parent
                .map(|p| poses[p])
                .unwrap_or_else(nalgebra::Isometry3::identity);
            let frame = parent * b.origin;
            poses.push(frame);
            let Some(&j) = ids.get(k) else {
                continue;
            };
            let axis = frame.rotation * b.axis;
            let x = d.xaxis()[j];
            if (0..3).any(|a| (x[a] - axis[a]).abs() > 1e-9) {
                c.push(
                    format!("{}.axis at q = 0 (world)", b.joint),
                    fmt_v(axis.as_slice()),
                    fmt_v(&x),
                    true,
                );
            }
            let anchor = frame.translation.vector;
            let xa = d.xanchor()[j];
            match base {
                None => base = Some((anchor, xa)),
                Some((a0, x0)) => {
                    let nom = anchor - a0;
                    let got = [xa[0] - x0[0], xa[1] - x0[1], xa[2] - x0[2]];
                    if (0..3).any(|a| (got[a] - nom[a]).abs() > 1e-9) {
                        c.push(
                            format!("{}.anchor from the first joint at q = 0 [m]", b.joint),
                            fmt_v(nom.as_slice()),
                            fmt_v(&got),
                            true,
                        );
                    }
                }
            }
        }
    }
}

/// Per joint: damping, friction, armature, torque limit, disturbance and sensor noise.
fn joints(c: &mut Collector, chain: &UrdfModel, plant: &MujocoPlant, file: &FileValues) {
    let m = plant.model();
    let limits = plant.torque_limits();
    let xi = plant.disturbance().bound(plant.dof());
    let (q_std, qd_std) = plant.sensor_noise();
    for (j, b) in chain.bodies.iter().enumerate() {
        if j >= plant.dof() {
            c.push(b.joint.clone(), "joint".into(), "missing".into(), true);
            continue;
        }
        let d = plant.dof_addresses()[j];
        let rows = [
            (
                "damping [N m s/rad]",
                b.damping,
                m.dof_damping()[d],
                file.dof_damping[d],
            ),
            (
                "frictionloss [N m]",
                b.friction,
                m.dof_frictionloss()[d],
                file.dof_frictionloss[d],
            ),
            (
                "armature [kg m^2]",
                b.armature,
                m.dof_armature()[d],
                file.dof_armature[d],
            ),
        ];
        for (what, nom, val, in_file) in rows {
            if differs(nom, val) {
                c.push(
                    format!("{}.{what}", b.joint),
                    crate::util::validate::show_fixed(nom, 6),
                    crate::util::validate::show_fixed(val, 6),
                    !differs(val, in_file),
                );
            }
        }
        if limits[j].is_finite() {
            c.push(
                format!("{}.torque_limit [N m]", b.joint),
                "none".into(),
                crate::util::validate::show_fixed(limits[j], 6),
                limits[j] == plant.model_torque_limits()[j],
            );
        }
        if xi[j] > 0.0 {
            c.push(
                format!("{}.disturbance bound |Xi| [N m]", b.joint),
                "0".into(),
                crate::util::validate::show_fixed(xi[j], 6),
                false,
            );
        }
        if q_std[j] > 0.0 || qd_std[j] > 0.0 {
            c.push(
                format!("{}.sensor noise std (q [rad], qd [rad/s])", b.joint),
                "0, 0".into(),
                format!(
                    "{}, {}",
                    crate::util::validate::show(q_std[j]),
                    crate::util::validate::show(qd_std[j])
                ),
                false,
            );
        }
    }
    for j in plant.joint_names().iter().skip(chain.bodies.len()) {
        c.push(j.clone(), "missing".into(), "joint".into(), true);
    }
}

impl fmt::Display for Inventory {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "plant {} (timestep {} s, {}, control period {} s)",
            self.model_file, self.timestep, self.integrator, self.control_period
        )?;
        for n in &self.notices {
            writeln!(f, "note: {n}")?;
        }
        if self.differences.is_empty() {
            return writeln!(f, "no differences between the nominal model and the plant");
        }
        writeln!(
            f,
            "{} differences between the nominal model and the plant:",
            self.differences.len()
        )?;
        for e in &self.differences {
            writeln!(
                f,
                "  {:<44} nominal {:<24} plant {:<24} ({})",
                e.item, e.nominal, e.plant, e.source
            )?;
        }
        Ok(())
    }
}
