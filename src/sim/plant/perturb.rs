//! The declared perturbations applied to the compiled model (bodies, joints, payload), and
//! the checks of the disturbances and sensor noise against it.

use std::path::Path;

use mujoco_rs::mujoco_c::{mjtBias, mjtTrn};
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::MjtObjBase;
use nalgebra::{Isometry3, Matrix3, Quaternion, Translation3, UnitQuaternion, Vector3};

use crate::config::plant::{
    BodyPerturbation, DisturbanceConfig, JointPerturbation, Names, PayloadConfig,
    PerturbationConfig, SensorNoiseConfig,
};
use crate::dynamics::urdf::check_inertia;
use crate::io::urdf_files::LoadOptions;
use crate::sim::arm::JointTable;
use crate::util::core_error::{CoreError, Layer};
use crate::util::error::{Error, Result};
use crate::util::validate::{at_least as check_num, config as cfg_err, Kind, Sign};

use super::{
    load::{body_inertia_matrix, find, name_of, set_body_inertia, ArmJoints},
    MIN_MASS,
};

/// The body that carries body `b` when it moves: `b` itself when it has a joint, else the
/// first ancestor with one (a body welded, through jointless bodies, to a moving one: a
/// hand on the last link), with the pose of `b` in that body's frame. `None` when `b` is the
/// world or welded to it.
fn moving_body(m: &MjModel, b: usize) -> Option<(usize, Isometry3<f64>)> {
    let mut a = b;
    let mut pose = Isometry3::identity();
    while a != 0 {
        if m.body_jntnum()[a] > 0 {
            return Some((a, pose));
        }
        let [x, y, z] = m.body_pos()[a];
        let [w, i, j, k] = m.body_quat()[a];
        let local = Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_quaternion(Quaternion::new(w, i, j, k)),
        );
        pose = local * pose;
        a = m.body_parentid()[a] as usize;
    }
    None
}

/// The perturbation with `"*"` and lists expanded: `body = "*"` is every body carrying a
/// controlled joint, `joint = "*"` every controlled joint.
pub(super) fn expand_perturbation(
    m: &MjModel,
    table: &JointTable,
    arm: &ArmJoints,
    p: &PerturbationConfig,
) -> Result<PerturbationConfig> {
    let mut moving: Vec<String> = Vec::new();
    for &j in &arm.ids {
        let b = name_of(m, MjtObjBase::mjOBJ_BODY, m.jnt_bodyid()[j] as usize);
        if !moving.contains(&b) {
            moving.push(b);
        }
    }
    let all: Vec<String> = (1..m.nbody() as usize)
        .map(|b| name_of(m, MjtObjBase::mjOBJ_BODY, b))
        .collect();
    let body_known = |n: &str| all.iter().any(|b| b == n);
    let joint_known = |n: &str| table.names.iter().any(|j| j == n);
    p.expanded(
        &Names {
            every: &moving,
            known: &body_known,
            offer: &moving,
        },
        &Names {
            every: &arm.names,
            known: &joint_known,
            offer: &arm.names,
        },
    )
}

/// `[[plant.perturbation.bodies]]`: mass and inertia scales, COM shifts.
pub(super) fn perturb_bodies(m: &mut MjModel, bodies: &[BodyPerturbation]) -> Result<()> {
    let nbody = m.nbody() as usize;
    for (i, bp) in bodies.iter().enumerate() {
        let key = format!("plant.perturbation.bodies[{i}]");
        if bodies[..i].iter().any(|o| o.body == bp.body) {
            return Err(cfg_err(format!(
                "{key}.body = '{}' is declared twice",
                bp.body
            )));
        }
        let b = find(
            m,
            MjtObjBase::mjOBJ_BODY,
            &format!("{key}.body"),
            &bp.body,
            nbody,
        )?;
        // A body welded to a moving one moves with it and is perturbed in place (MuJoCo
        // carries its mass on the moving body); one welded to the world is refused.
        if moving_body(m, b).is_none() {
            return Err(cfg_err(format!(
                "{key}.body = '{}' is fixed to the world (no joint on it or on a body above it): perturbing a body that does not move changes nothing",
                bp.body
            )));
        }
        check_num(&format!("{key}.mass_scale"), bp.mass_scale, 0.0, true)?;
        check_num(&format!("{key}.inertia_scale"), bp.inertia_scale, 0.0, true)?;
        for (a, v) in bp.com_shift.iter().enumerate() {
            check_num(
                &format!("{key}.com_shift[{a}]"),
                *v,
                f64::NEG_INFINITY,
                false,
            )?;
        }
        m.body_mass_mut()[b] *= bp.mass_scale;
        let inert = m.body_inertia()[b];
        m.body_inertia_mut()[b] = inert.map(|x| x * bp.inertia_scale);
        let ipos = m.body_ipos()[b];
        m.body_ipos_mut()[b] = [0, 1, 2].map(|a| ipos[a] + bp.com_shift[a]);
    }
    Ok(())
}

/// `[[plant.perturbation.joints]]`: damping, friction, armature; returns the torque limits.
/// The torque limit the model file gives each arm joint (infinite where none): the joint's
/// actuator force range (`actuatorfrcrange`), else the largest force its actuators can
/// transmit, from their `forcerange` or, for motors, `ctrlrange` times the gain, times the
/// gear. These actuators are switched off; their limits stay.
pub(super) fn model_limits(m: &MjModel, ids: &[usize]) -> Vec<f64> {
    let mut lim = vec![f64::INFINITY; ids.len()];
    let sym = |r: [f64; 2]| r[0].abs().min(r[1].abs());
    for a in 0..m.nactuator() as usize {
        if m.actuator_trntype()[a] != mjtTrn::mjTRN_JOINT {
            continue;
        }
        let id = m.actuator_trnid()[a][0];
        let Some(j) = ids.iter().position(|&i| i as i32 == id) else {
            continue;
        };
        let gear = m.actuator_gear()[a][0].abs();
        let force = if m.actuator_forcelimited()[a] {
            sym(m.actuator_forcerange()[a])
        } else if m.actuator_ctrllimited()[a] && m.actuator_biastype()[a] == mjtBias::mjBIAS_NONE {
            sym(m.actuator_ctrlrange()[a]) * m.actuator_gainprm()[a][0].abs()
        } else {
            f64::INFINITY
        };
        let l = force * gear;
        if l.is_finite() {
            lim[j] = if lim[j].is_finite() { lim[j] + l } else { l };
        }
    }
    for (l, &j) in lim.iter_mut().zip(ids) {
        if m.jnt_actfrclimited()[j] {
            *l = l.min(sym(m.jnt_actfrcrange()[j]));
        }
    }
    lim
}

/// A URDF plant's `<limit effort>` per joint (MuJoCo's URDF import keeps no actuators):
/// the smaller of it and any limit already found.
pub(super) fn urdf_efforts(path: &Path, joints: &[String], lim: &mut [f64]) {
    if path.extension().is_none_or(|e| e != "urdf") {
        return;
    }
    let Ok(robot) = urdf_rs::read_file(path) else {
        return;
    };
    for j in &robot.joints {
        let effort = j.limit.effort;
        if let Some(i) = joints.iter().position(|n| n == &j.name) {
            if effort.is_finite() && effort > 0.0 {
                lim[i] = lim[i].min(effort);
            }
        }
    }
}

/// The joint ranges of the model file (`None` for an unlimited joint).
pub(super) fn joint_ranges(m: &MjModel, ids: &[usize]) -> Vec<Option<(f64, f64)>> {
    ids.iter()
        .map(|&j| {
            m.jnt_limited()[j].then(|| {
                let r = m.jnt_range()[j];
                (r[0], r[1])
            })
        })
        .collect()
}

pub(super) fn perturb_joints(
    m: &mut MjModel,
    joints: &[JointPerturbation],
    dof_adr: &[usize],
    ids: &[usize],
    mut torque_limit: Vec<f64>,
) -> Result<Vec<f64>> {
    let njnt = m.njnt() as usize;
    for (i, jp) in joints.iter().enumerate() {
        let key = format!("plant.perturbation.joints[{i}]");
        if joints[..i].iter().any(|o| o.joint == jp.joint) {
            return Err(cfg_err(format!(
                "{key}.joint = '{}' is declared twice",
                jp.joint
            )));
        }
        let j = find(
            m,
            MjtObjBase::mjOBJ_JOINT,
            &format!("{key}.joint"),
            &jp.joint,
            njnt,
        )?;
        let d = dof_adr[j];
        if jp.damping.is_some() && jp.damping_scale.is_some() {
            return Err(cfg_err(format!(
                "{key}: give damping or damping_scale, not both"
            )));
        }
        if let Some(v) = jp.damping {
            check_num(&format!("{key}.damping"), v, 0.0, false)?;
            m.dof_damping_mut()[d] = v;
        }
        if let Some(v) = jp.damping_scale {
            check_num(&format!("{key}.damping_scale"), v, 0.0, false)?;
            m.dof_damping_mut()[d] *= v;
        }
        if let Some(v) = jp.frictionloss {
            check_num(&format!("{key}.frictionloss"), v, 0.0, false)?;
            m.dof_frictionloss_mut()[d] = v;
        }
        if let Some(v) = jp.armature {
            check_num(&format!("{key}.armature"), v, 0.0, false)?;
            m.dof_armature_mut()[d] = v;
        }
        if let Some(v) = jp.torque_limit {
            check_num(&format!("{key}.torque_limit"), v, 0.0, true)?;
            let Some(k) = ids.iter().position(|&i| i == j) else {
                return Err(cfg_err(format!(
                    "{key}.torque_limit: joint '{}' is not controlled (not in [arm] joints)",
                    jp.joint
                )));
            };
            torque_limit[k] = v;
        }
    }
    Ok(torque_limit)
}

/// `[plant.perturbation.payload]`: a point-like mass (with its own inertia) rigidly added to a
/// body; the body's COM and inertia follow by the parallel-axis theorem.
///
/// On a body without a joint welded to a moving one (a hand on the last link), the payload
/// is given in that body's frame and added to the moving body, its centre and inertia carried
/// through the welded body's pose; a notice names the moving body.
pub(super) fn add_payload(
    m: &mut MjModel,
    pl: &PayloadConfig,
    last_joint: usize,
    notices: &mut Vec<String>,
    load: &LoadOptions,
) -> Result<()> {
    let key = "plant.perturbation.payload";
    let named = match &pl.body {
        Some(name) => find(
            m,
            MjtObjBase::mjOBJ_BODY,
            &format!("{key}.body"),
            name,
            m.nbody() as usize,
        )?,
        None => m.jnt_bodyid()[last_joint] as usize,
    };
    let Some((b, pose)) = moving_body(m, named) else {
        return Err(cfg_err(format!(
            "{key}.body = '{}' is fixed to the world (no joint on it or on a body above it): the payload must sit on a body that moves",
            name_of(m, MjtObjBase::mjOBJ_BODY, named)
        )));
    };
    check_num(&format!("{key}.mass"), pl.mass, 0.0, false)?;
    for a in 0..3 {
        check_num(
            &format!("{key}.offset[{a}]"),
            pl.offset[a],
            f64::NEG_INFINITY,
            false,
        )?;
        check_num(&format!("{key}.inertia[{a}]"), pl.inertia[a], 0.0, false)?;
    }
    let pi = Matrix3::from_diagonal(&Vector3::from(pl.inertia));
    check_inertia(&pi)
        .map_err(|r| CoreError::bad_inertia(Layer::Config, format!("{key}.inertia"), r))?;
    // The payload's centre and inertia in the moving body's frame.
    let rot = pose.rotation.to_rotation_matrix();
    let pi = rot.matrix() * pi * rot.matrix().transpose();
    let c1 = pose * nalgebra::Point3::from(Vector3::from(pl.offset));
    let c1 = c1.coords;
    if b != named {
        let show = |v: &Vector3<f64>| format!("[{:.6}, {:.6}, {:.6}]", v.x, v.y, v.z);
        let text = format!(
            "{key}: body '{}' has no joint; the payload is added to '{}', the moving body it is welded to, at {} in that body's frame",
            name_of(m, MjtObjBase::mjOBJ_BODY, named),
            name_of(m, MjtObjBase::mjOBJ_BODY, b),
            show(&c1)
        );
        load.notice(&text);
        notices.push(text);
    }
    let m0 = m.body_mass()[b];
    let c0 = Vector3::from(m.body_ipos()[b]);
    let i0 = body_inertia_matrix(m, b);
    let mt = m0 + pl.mass;
    let c = (c0 * m0 + c1 * pl.mass) / mt;
    let shift =
        |mass: f64, d: Vector3<f64>| mass * (Matrix3::identity() * d.dot(&d) - d * d.transpose());
    let it = i0 + shift(m0, c0 - c) + pi + shift(pl.mass, c1 - c);
    m.body_mass_mut()[b] = mt;
    m.body_ipos_mut()[b] = [c.x, c.y, c.z];
    set_body_inertia(m, b, &it);
    Ok(())
}

/// Every moving body must keep a positive mass and a physical inertia.
pub(super) fn check_moving_bodies(m: &MjModel) -> Result<()> {
    for j in 0..m.njnt() as usize {
        let b = m.jnt_bodyid()[j] as usize;
        let name = name_of(m, MjtObjBase::mjOBJ_BODY, b);
        // MuJoCo's own floor for moving bodies (mjMINVAL).
        if m.body_mass()[b] < MIN_MASS {
            return Err(Error::Model(format!(
                "body '{name}' has mass {:e} kg; a moving body needs at least {MIN_MASS:e} kg",
                m.body_mass()[b]
            )));
        }
        if let Some(i) = m.body_inertia()[b].iter().position(|v| *v < MIN_MASS) {
            return Err(Error::Model(format!(
                "body '{name}' has principal inertia {:e} kg m^2 on axis {}; a moving body needs at least {MIN_MASS:e}",
                m.body_inertia()[b][i],
                i + 1
            )));
        }
        check_inertia(&body_inertia_matrix(m, b))
            .map_err(|r| CoreError::bad_inertia(Layer::Model, format!("body '{name}'"), r))?;
    }
    Ok(())
}

/// The disturbance terms: joints that exist, finite values, and noise whose band fits the
/// control rate (a cutoff above the Nyquist rate 1 / (2 control period) is refused: the
/// controller could not see such noise, only its aliases).
pub(super) fn check_disturbances(
    list: &[DisturbanceConfig],
    joints: &[String],
    control_period: f64,
) -> Result<()> {
    for (i, d) in list.iter().enumerate() {
        let key = format!("plant.perturbation.disturbance[{i}]");
        if !joints.iter().any(|j| j == d.joint()) {
            return Err(cfg_err(format!(
                "{key}.joint = '{}': no such joint (the model has: {})",
                d.joint(),
                joints.join(", ")
            )));
        }
        let any = f64::NEG_INFINITY;
        match *d {
            DisturbanceConfig::Constant { value, .. } => {
                check_num(&format!("{key}.value"), value, any, false)?
            }
            DisturbanceConfig::Sine {
                amplitude,
                frequency,
                phase,
                ..
            } => {
                check_num(&format!("{key}.amplitude"), amplitude, any, false)?;
                check_num(&format!("{key}.frequency"), frequency, 0.0, false)?;
                check_num(&format!("{key}.phase"), phase, any, false)?;
            }
            DisturbanceConfig::Noise {
                std,
                cutoff_hz,
                components,
                ..
            } => {
                check_num(&format!("{key}.std"), std, 0.0, false)?;
                check_num(&format!("{key}.cutoff_hz"), cutoff_hz, 0.0, true)?;
                let nyquist = 0.5 / control_period;
                if cutoff_hz > nyquist * (1.0 + 1e-9) {
                    return Err(cfg_err(format!(
                        "{key}.cutoff_hz = {}: above the Nyquist rate {} Hz of the control period {} s (1 / (2 plant.control_period)); at most {} Hz",
                        crate::util::validate::show(cutoff_hz),
                        crate::util::validate::show(nyquist),
                        crate::util::validate::show(control_period),
                        crate::util::validate::show(nyquist)
                    )));
                }
                if components == 0 || components > 10_000 {
                    return Err(cfg_err(format!(
                        "{key}.components = {components}: must be in 1..=10000"
                    )));
                }
            }
        }
    }
    Ok(())
}

/// `[plant.perturbation.sensor_noise]`: standard deviations of q and qd per joint.
pub(super) fn sensor_noise(
    s: Option<&SensorNoiseConfig>,
    n: usize,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let Some(s) = s else {
        return Ok((vec![0.0; n], vec![0.0; n]));
    };
    let one = |key: &str, v: &[f64]| -> Result<Vec<f64>> {
        if v.is_empty() {
            return Ok(vec![0.0; n]);
        }
        let full = format!("plant.perturbation.sensor_noise.{key}");
        crate::util::validate::vector(&full, v, Some(n), Sign::NonNegative, Kind::Config)?;
        Ok(v.to_vec())
    };
    Ok((one("q_std", &s.q_std)?, one("qd_std", &s.qd_std)?))
}
