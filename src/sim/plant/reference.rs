//! The unperturbed MuJoCo model of a file, as a reference for the nominal dynamics.

use std::path::{Path, PathBuf};

use mujoco_rs::prelude::*;

use crate::io::urdf_files::LoadOptions;
use crate::sim::arm::JointTable;
use crate::util::error::{Error, Result};
use crate::util::validate::{Kind, Sign};

use super::{
    load::{arm_joints, dynamics_model, ArmJoints},
    options::integrator_of_code,
};

/// M (row-major, n x n over the arm joints) and qfrc_bias of `model` at a state.
pub(super) fn mass_and_bias(
    model: &MjModel,
    qpos_adr: &[usize],
    dof_adr: &[usize],
    q: &[f64],
    qd: &[f64],
) -> Result<(Vec<f64>, Vec<f64>)> {
    crate::util::validate::vector("q", q, None, Sign::Any, Kind::State)?;
    crate::util::validate::vector("qd", qd, None, Sign::Any, Kind::State)?;
    let mut d = MjData::new(model);
    for (i, &a) in qpos_adr.iter().enumerate() {
        d.qpos_mut()[a] = q[i];
    }
    for (i, &a) in dof_adr.iter().enumerate() {
        d.qvel_mut()[a] = qd[i];
    }
    d.forward();
    let nv = model.nv() as usize;
    let mut full = vec![0.0; nv * nv];
    d.full_m(&mut full)
        .map_err(|e| Error::Model(e.to_string()))?;
    let n = dof_adr.len();
    let mut m = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            m[i * n + j] = full[dof_adr[i] * nv + dof_adr[j]];
        }
    }
    let bias = dof_adr.iter().map(|&a| d.qfrc_bias()[a]).collect();
    Ok((m, bias))
}

/// MuJoCo's joint-space inertia and bias of a model file at a state, unperturbed: what
/// `cobot-track model --mujoco` compares the nominal dynamics with.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MujocoDynamics {
    /// Joint names of the file, in MuJoCo's order.
    pub joints: Vec<String>,
    /// Joint-space inertia M (armature included), row-major n x n.
    pub mass: Vec<f64>,
    /// `qfrc_bias = C(q, qd) qd + G(q)`.
    pub bias: Vec<f64>,
}

/// A model file compiled by MuJoCo, unperturbed, as a reference for the nominal dynamics
/// (the MuJoCo model itself stays inside).
pub struct MujocoReference {
    path: PathBuf,
    model: MjModel,
    arm: ArmJoints,
    table: JointTable,
}

impl MujocoReference {
    /// Compiles `path` (MJCF or URDF); all its joints (hinges and slides, any tree) form the
    /// arm.
    pub fn load(path: &Path) -> Result<Self> {
        Self::load_with(path, &LoadOptions::default())
    }

    /// [`MujocoReference::load`] with `load`'s package folders and notice sink.
    pub(crate) fn load_with(path: &Path, load: &LoadOptions) -> Result<Self> {
        let (model, _) = dynamics_model(path, load)?;
        let table = JointTable::read(&model);
        let ids = table.select_all(path)?;
        let arm = ArmJoints {
            names: ids.iter().map(|&j| table.names[j].clone()).collect(),
            qpos_adr: ids.iter().map(|&j| table.qpos_adr[j]).collect(),
            dof_adr: ids.iter().map(|&j| table.dof_adr[j]).collect(),
            ids,
        };
        Ok(MujocoReference {
            path: path.to_path_buf(),
            model,
            arm,
            table,
        })
    }

    /// Compiles `path` with the arm joints `joints` (empty: all, as one chain); the others
    /// stay at the model's `qpos0`. Model files are loaded with `load`'s package folders and
    /// notice sink.
    pub(crate) fn load_arm_with(
        path: &Path,
        joints: &[String],
        load: &LoadOptions,
    ) -> Result<Self> {
        let (model, _) = dynamics_model(path, load)?;
        let (table, arm) = arm_joints(&model, path, joints)?;
        Ok(MujocoReference {
            path: path.to_path_buf(),
            model,
            arm,
            table,
        })
    }

    /// Every joint of the file in MuJoCo's order, with the joint above each and its `qpos0`.
    pub fn all_joints(&self) -> Vec<(String, Option<usize>, f64)> {
        let t = &self.table;
        (0..t.names.len())
            .map(|j| {
                (
                    t.names[j].clone(),
                    t.parent[j],
                    self.model.qpos0()[t.qpos_adr[j]],
                )
            })
            .collect()
    }

    /// Joint names, in the file's order.
    pub fn joints(&self) -> &[String] {
        &self.arm.names
    }

    /// M and the bias at `(q, qd)`, given in the file's joint order.
    pub fn dynamics(&self, q: &[f64], qd: &[f64]) -> Result<MujocoDynamics> {
        let n = self.arm.names.len();
        if q.len() != n || qd.len() != n {
            return Err(Error::Config(format!(
                "{} has {n} joints but the nominal model has {} (the state's length)",
                self.path.display(),
                q.len().max(qd.len())
            )));
        }
        let (mass, bias) =
            mass_and_bias(&self.model, &self.arm.qpos_adr, &self.arm.dof_adr, q, qd)?;
        if let Some(v) = mass.iter().chain(&bias).find(|v| !v.is_finite()) {
            return Err(Error::State(format!(
                "MuJoCo's dynamics of {} at this state are not finite ({v}); the state is out of range",
                self.path.display()
            )));
        }
        Ok(MujocoDynamics {
            joints: self.arm.names.clone(),
            mass,
            bias,
        })
    }
}

/// Compiles `path` with MuJoCo and evaluates M and the bias at `(q, qd)`.
pub fn mujoco_dynamics(path: &Path, q: &[f64], qd: &[f64]) -> Result<MujocoDynamics> {
    MujocoReference::load(path)?.dynamics(q, qd)
}

/// MuJoCo's version string.
pub fn mujoco_version() -> String {
    // SAFETY: mj_versionString returns a static NUL-terminated string.
    unsafe { std::ffi::CStr::from_ptr(mujoco_rs::mujoco_c::mj_versionString()) }
        .to_string_lossy()
        .into_owned()
}

/// The scenario's name of MuJoCo's integrator code (`unknown` for none).
pub fn integrator_name(code: i32) -> &'static str {
    integrator_of_code(code).map_or("unknown", |i| i.name())
}
