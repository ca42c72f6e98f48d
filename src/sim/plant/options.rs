//! The compiled model's options from the plant config: integrator, timestep and substeps,
//! and the stages of MuJoCo's step that can do nothing.

use mujoco_rs::mujoco_c::{mjtDisableBit, mjtIntegrator};
use mujoco_rs::prelude::*;

use crate::config::plant::{Integrator, PlantConfig};
use crate::util::error::Result;
use crate::util::validate::{at_least as check_num, config as cfg_err, show};

/// MuJoCo's integrator code of a scenario's integrator.
fn integrator_code(i: Integrator) -> i32 {
    (match i {
        Integrator::Euler => mjtIntegrator::mjINT_EULER,
        Integrator::Rk4 => mjtIntegrator::mjINT_RK4,
        Integrator::Implicit => mjtIntegrator::mjINT_IMPLICIT,
        Integrator::Implicitfast => mjtIntegrator::mjINT_IMPLICITFAST,
    }) as i32
}

/// The scenario's integrator for MuJoCo's code, if it has one.
pub(crate) fn integrator_of_code(code: i32) -> Option<Integrator> {
    [
        Integrator::Euler,
        Integrator::Rk4,
        Integrator::Implicit,
        Integrator::Implicitfast,
    ]
    .into_iter()
    .find(|i| integrator_code(*i) == code)
}

/// Switches off the stages of MuJoCo's step that can contribute nothing on this compiled
/// model, so the physics is the same bit for bit and only the work that finds nothing goes:
///
/// - collision detection (`mjDSBL_CONTACT`) when no contact can ever be made: no explicit
///   `<pair>`, no flex, and no two geoms whose bit masks match (`contype` of one AND
///   `conaffinity` of the other is zero for every pair, since it is zero for the OR over all
///   geoms);
/// - the constraint stage (`mjDSBL_CONSTRAINT`) when, besides, no constraint can ever be
///   active: no equality, no joint or tendon limit, no friction loss. MuJoCo would build an
///   empty constraint set and copy the unconstrained acceleration; with the flag it takes
///   that acceleration directly.
///
/// The bundled arms' geoms are all visual: their plants step 10 to 20 % faster.
pub(super) fn skip_stages_that_do_nothing(m: &mut MjModel) {
    let any_type = m.geom_contype().iter().fold(0, |a, &c| a | c);
    let any_affinity = m.geom_conaffinity().iter().fold(0, |a, &c| a | c);
    let no_contact = m.ffi().npair == 0 && m.ffi().nflex == 0 && any_type & any_affinity == 0;
    if !no_contact {
        return;
    }
    m.opt_mut().disableflags |= mjtDisableBit::mjDSBL_CONTACT as i32;
    let no_constraint = m.ffi().neq == 0
        && !m.jnt_limited().iter().any(|&l| l)
        && !m.tendon_limited().iter().any(|&l| l)
        && m.dof_frictionloss().iter().all(|&f| f == 0.0)
        && m.tendon_frictionloss().iter().all(|&f| f == 0.0);
    if no_constraint {
        m.opt_mut().disableflags |= mjtDisableBit::mjDSBL_CONSTRAINT as i32;
    }
}

/// Timestep and integrator; returns the physics steps per control period.
pub(super) fn set_timing(m: &mut MjModel, config: &PlantConfig) -> Result<usize> {
    if let Some(dt) = config.timestep {
        check_num("plant.timestep", dt, 0.0, true)?;
        m.opt_mut().timestep = dt;
    }
    if let Some(i) = config.integrator {
        m.opt_mut().integrator = integrator_code(i);
    }
    // A diverging run must keep its state and time: MuJoCo would otherwise reset mjData
    // (time 0) on bad accelerations, and the divergence would be dated at the reset.
    m.opt_mut().disableflags |= mjtDisableBit::mjDSBL_AUTORESET as i32;
    let dt = m.opt().timestep;
    let cp = config.control_period.unwrap_or(dt);
    check_num("plant.control_period", cp, 0.0, true)?;
    let k = (cp / dt).round();
    if k < 1.0 || (k * dt - cp).abs() > 1e-9 * cp {
        return Err(cfg_err(format!(
            "plant.control_period = {}: must be a whole multiple of the timestep {} s",
            show(cp),
            show(dt)
        )));
    }
    if k > 1e6 {
        return Err(cfg_err(format!(
            "plant.control_period = {}: more than 1e6 physics steps of {} s per control period",
            show(cp),
            show(dt)
        )));
    }
    Ok(k as usize)
}
