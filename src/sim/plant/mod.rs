//! The true plant: MuJoCo running a (perturbed) model. This module and the renderer are the
//! only places that touch MuJoCo.

mod health;
mod load;
mod mujoco_plant;
mod options;
mod perturb;
mod reference;
mod step;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use mujoco_rs::mujoco_c::mjtWarning;
use mujoco_rs::prelude::*;
use nalgebra::Matrix3;
use rand_chacha::ChaCha8Rng;

use crate::closed_loop::disturbance::Disturbance;
use crate::closed_loop::sampling::Sampling;
use crate::config::plant::PlantConfig;
use crate::io::urdf_files::LoadOptions;
use crate::sim::arm::JointTable;
use crate::util::error::Result;

pub(crate) use load::{body_inertia_matrix, load_model, name_of};
pub use reference::{
    integrator_name, mujoco_dynamics, mujoco_version, MujocoDynamics, MujocoReference,
};

/// Number of MuJoCo warning kinds (the length of mjData.warning).
const WARNINGS: usize = mjtWarning::mjNWARNING as usize;

/// Smallest mass and principal inertia of a moving body (MuJoCo's mjMINVAL).
const MIN_MASS: f64 = 1e-15;

/// Parameters of a compiled model: the file's before any perturbation (for the inventory),
/// or the perturbed model's (for read-back checks). Indexed by MuJoCo body and dof.
#[derive(Debug, Clone)]
pub struct FileValues {
    pub body_mass: Vec<f64>,
    pub body_ipos: Vec<[f64; 3]>,
    pub body_inertia: Vec<Matrix3<f64>>,
    pub dof_damping: Vec<f64>,
    pub dof_frictionloss: Vec<f64>,
    pub dof_armature: Vec<f64>,
    pub timestep: f64,
    pub integrator: i32,
}

/// What [`MujocoPlant::time_replay`] measured.
#[derive(Debug, Clone)]
pub struct Replay {
    /// Wall time of the replay's MuJoCo steps.
    pub elapsed: std::time::Duration,
    /// Joint positions at the end of the replay.
    pub q_end: Vec<f64>,
}

/// MuJoCo plant with declared perturbations, sensor noise, torque limits and zero-order hold.
pub struct MujocoPlant {
    data: MjData<Arc<MjModel>>,
    model: Arc<MjModel>,
    path: PathBuf,
    config: PlantConfig,
    /// Every joint of the model; the arm's are `joints`.
    all_joints: JointTable,
    /// Where `reset` puts every joint before the arm's (the model's `qpos0`, or a keyframe's
    /// qpos), and the `ctrl` the actuators that stay on hold (0, or a keyframe's).
    hold_qpos: Vec<f64>,
    hold_ctrl: Vec<f64>,
    arm_ids: Vec<usize>,
    joints: Vec<String>,
    qpos_adr: Vec<usize>,
    dof_adr: Vec<usize>,
    substeps: usize,
    disturbance: Disturbance,
    torque_limit: Vec<f64>,
    q_std: Vec<f64>,
    qd_std: Vec<f64>,
    noise: ChaCha8Rng,
    /// `[plant.sampling]`: quantiser, velocity filter and delay line.
    sampling: Sampling,
    /// Physics steps since the reset (the delay line's clock).
    physics_step: u64,
    notices: Vec<String>,
    file: FileValues,
    xi: Vec<f64>,
    warnings_seen: [i32; WARNINGS],
    /// Torque limits the model file declares (before any `torque_limit` perturbation).
    limits_in_file: Vec<f64>,
    /// Joint ranges of the model file.
    ranges: Vec<Option<(f64, f64)>>,
    /// Non-fatal MuJoCo warnings since the last reset: (time, what).
    noted: Vec<(f64, String)>,
}

impl PlantConfig {
    /// Builds the plant; `base` is the folder the model path is relative to. The controlled
    /// joints are all moving joints, which must form one chain.
    pub fn build(&self, base: &Path) -> Result<MujocoPlant> {
        MujocoPlant::new(self.clone(), base, &[], &LoadOptions::default())
    }

    /// Builds the plant controlling the joints `joints` (named as in the model file; empty:
    /// all moving joints, which must then form one chain), its model file loaded with `load`.
    pub(crate) fn build_arm_with(
        &self,
        base: &Path,
        joints: &[String],
        load: &LoadOptions,
    ) -> Result<MujocoPlant> {
        MujocoPlant::new(self.clone(), base, joints, load)
    }
}

impl FileValues {
    fn read(m: &MjModel) -> Self {
        FileValues {
            body_mass: m.body_mass().to_vec(),
            body_ipos: m.body_ipos().to_vec(),
            body_inertia: (0..m.nbody() as usize)
                .map(|b| body_inertia_matrix(m, b))
                .collect(),
            dof_damping: m.dof_damping().to_vec(),
            dof_frictionloss: m.dof_frictionloss().to_vec(),
            dof_armature: m.dof_armature().to_vec(),
            timestep: m.opt().timestep,
            integrator: m.opt().integrator,
        }
    }
}
