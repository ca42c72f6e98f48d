//! The true plant: MuJoCo running a (perturbed) model. This module and the renderer are the
//! only places that touch MuJoCo.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Once};

use mujoco_rs::mujoco_c::{mjtBias, mjtDisableBit, mjtIntegrator, mjtJoint, mjtTrn, mjtWarning};
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::MjtObjBase;
use nalgebra::{Isometry3, Matrix3, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;

use super::arm::{check_couplings, switch_off_actuators, JointTable};
use super::{Plant, State};
use crate::closed_loop::disturbance::{normal, rng, Disturbance};
use crate::closed_loop::sampling::Sampling;
use crate::config::plant::{
    BodyPerturbation, DisturbanceConfig, Integrator, JointPerturbation, Names, PayloadConfig,
    PerturbationConfig, PlantConfig, SensorNoiseConfig,
};
use crate::dynamics::urdf::check_inertia;
use crate::io::urdf_files::LoadOptions;
use crate::util::error::{Error, Result};
use crate::util::seeds::STREAM_SENSOR;
use crate::util::validate::{at_least as check_num, config as cfg_err, show, Kind, Sign};

static QUIET: Once = Once::new();

/// Number of MuJoCo warning kinds (the length of mjData.warning).
const WARNINGS: usize = mjtWarning::mjNWARNING as usize;

/// Smallest mass and principal inertia of a moving body (MuJoCo's mjMINVAL).
const MIN_MASS: f64 = 1e-15;

/// MuJoCo prints warnings to the console and to MUJOCO_LOG.TXT in the working directory;
/// the plant reads the warning counters itself and reports them, so both are switched off.
fn quiet_mujoco_log() {
    QUIET.call_once(|| {
        let cfg = mujoco_rs::wrappers::mj_logging::log_config()
            .with_logto_console(false)
            .with_logto_file(false);
        // SAFETY: called once, before any simulation of this process runs.
        unsafe { mujoco_rs::wrappers::mj_logging::set_log_config(cfg) };
    });
}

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

/// Name of a rewritten URDF in the virtual file system it is loaded from.
const URDF_IN_VFS: &str = "cobot-track-prepared.urdf";

/// Bytes of the buffer MuJoCo writes a load error into (mujoco-rs keeps only 100, which
/// cuts the line number off most messages).
const LOAD_ERROR_BYTES: usize = 4096;

/// MuJoCo's error for a model file that failed to load, in full: the file is loaded once
/// more with a large error buffer (from `vfs` when given). `short` is what mujoco-rs kept.
fn full_load_error(path: &Path, vfs: Option<&mujoco_rs::wrappers::MjVfs>, short: String) -> String {
    let Some(c_path) = path.to_str().and_then(|p| std::ffi::CString::new(p).ok()) else {
        return short;
    };
    let mut buf = vec![0 as std::os::raw::c_char; LOAD_ERROR_BYTES];
    // SAFETY: the path is a NUL-terminated string and the buffer is writable for its whole
    // length, which MuJoCo is told; a model that loads after all is deleted at once.
    let text = unsafe {
        let m = mujoco_rs::mujoco_c::mj_loadXML(
            c_path.as_ptr(),
            vfs.map_or(std::ptr::null(), |v| v.ffi()),
            buf.as_mut_ptr(),
            LOAD_ERROR_BYTES as std::os::raw::c_int,
        );
        if !m.is_null() {
            mujoco_rs::mujoco_c::mj_deleteModel(m);
            return short;
        }
        std::ffi::CStr::from_ptr(buf.as_ptr())
            .to_string_lossy()
            .into_owned()
    };
    if text.trim().is_empty() {
        short
    } else {
        text
    }
}

/// Loads a MuJoCo model (MJCF or URDF) from a file, with errors that name the file: a
/// regular file of at most [`crate::util::fsguard::MAX_MODEL_BYTES`], and every file it makes
/// MuJoCo open a regular file too, all within the size and count caps (checked before
/// MuJoCo opens any, so a FIFO or a device never blocks it:
/// [`crate::io::mjcf_files::scan_mjcf`], [`crate::io::urdf_files::prepare_urdf`]); MuJoCo's message
/// in full on one line. The compiled model's bodies, joints and geoms are checked against
/// the caps once more.
pub(crate) fn load_model(path: &Path, load: &LoadOptions) -> Result<MjModel> {
    let m = load_unchecked(path, load)?;
    crate::io::mjcf_files::Counts {
        // The world body is not counted.
        bodies: (m.nbody() as u64).saturating_sub(1),
        joints: m.njnt() as u64,
        geoms: m.ngeom() as u64,
    }
    .check(path, "as compiled")?;
    Ok(m)
}

fn load_unchecked(path: &Path, load: &LoadOptions) -> Result<MjModel> {
    quiet_mujoco_log();
    crate::util::fsguard::check_input(path, "model", crate::util::fsguard::MAX_MODEL_BYTES)?;
    if path.as_os_str().as_encoded_bytes().contains(&0) {
        return Err(Error::Config(format!(
            "model path {path:?} contains a NUL character"
        )));
    }
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("xacro"))
    {
        return Err(Error::Config(format!(
            "{} is a xacro macro file: expand it to a URDF first (`xacro FILE > arm.urdf`, from ROS) and give that",
            path.display()
        )));
    }
    let is_urdf = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("urdf"));
    let loaded = if is_urdf {
        let text = crate::util::fsguard::read_input_text(
            path,
            "model",
            crate::util::fsguard::MAX_MODEL_BYTES,
        )?;
        if let Some(why) = crate::dynamics::urdf::xacro_refusal(&text) {
            return Err(Error::Config(format!("{}: {why}", path.display())));
        }
        let prepared = crate::io::urdf_files::prepare_urdf(path, &text, load)?;
        for n in &prepared.notices {
            load.notice(n);
        }
        // The rewritten text, under a fixed name, in a virtual file system; its meshes have
        // absolute paths, which MuJoCo reads from disk.
        let mut vfs = mujoco_rs::wrappers::MjVfs::new();
        vfs.add_from_buffer(URDF_IN_VFS, prepared.text.as_bytes())
            .map_err(|e| Error::Model(format!("{}: {e}", path.display())))?;
        MjModel::from_xml_vfs(URDF_IN_VFS, &vfs).map_err(|e| match e {
            mujoco_rs::error::MjModelError::LoadFailed(m) => {
                mujoco_rs::error::MjModelError::LoadFailed(full_load_error(
                    Path::new(URDF_IN_VFS),
                    Some(&vfs),
                    m,
                ))
            }
            other => other,
        })
    } else {
        crate::io::mjcf_files::scan_mjcf(path)?;
        MjModel::from_xml(path)
    };
    loaded.map_err(|e| Error::MujocoLoad {
        path: path.to_path_buf(),
        // MuJoCo's messages span lines; keep the error on one.
        message: match e {
            // A URDF's error was taken in full from its rewritten text already.
            mujoco_rs::error::MjModelError::LoadFailed(m) if is_urdf => m
                .lines()
                .map(str::trim)
                .filter(|l| !l.is_empty())
                .collect::<Vec<_>>()
                .join("; "),
            mujoco_rs::error::MjModelError::LoadFailed(m) => full_load_error(path, None, m)
                .lines()
                .map(str::trim)
                .filter(|l| !l.is_empty())
                .collect::<Vec<_>>()
                .join("; "),
            other => other.to_string(),
        },
    })
}

/// [`load_model`], or for an MJCF whose mesh files are missing, the model without those
/// meshes' geoms when no body takes its inertia from them; the notices say what was left out
/// (and go to the notice sink once).
fn dynamics_model(path: &Path, load: &LoadOptions) -> Result<(MjModel, Vec<String>)> {
    let (m, notices) = super::mjcf_nominal::load_for_nominal(path, load)?;
    for n in &notices {
        load.notice(n);
    }
    Ok((m, notices))
}

/// Full rotational inertia of body `b` about its COM in body axes.
pub(crate) fn body_inertia_matrix(m: &MjModel, b: usize) -> Matrix3<f64> {
    let q = m.body_iquat()[b];
    let r = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
    let rm = r.to_rotation_matrix();
    let d = m.body_inertia()[b];
    rm.matrix() * Matrix3::from_diagonal(&Vector3::new(d[0], d[1], d[2])) * rm.matrix().transpose()
}

/// Writes a full inertia matrix into body `b` as principal moments and orientation.
fn set_body_inertia(m: &mut MjModel, b: usize, i: &Matrix3<f64>) {
    let eig = i.symmetric_eigen();
    let mut axes = eig.eigenvectors;
    if axes.determinant() < 0.0 {
        let c = -axes.column(2);
        axes.set_column(2, &c);
    }
    let rot = Rotation3::from_matrix_unchecked(axes);
    let q = UnitQuaternion::from_rotation_matrix(&rot);
    m.body_inertia_mut()[b] = [eig.eigenvalues[0], eig.eigenvalues[1], eig.eigenvalues[2]];
    m.body_iquat_mut()[b] = [q.w, q.i, q.j, q.k];
}

pub(crate) fn name_of(m: &MjModel, ty: MjtObjBase, id: usize) -> String {
    m.id_to_name(ty, id).unwrap_or("").to_string()
}

fn find(m: &MjModel, ty: MjtObjBase, key: &str, name: &str, count: usize) -> Result<usize> {
    // name_to_id panics on a NUL byte, which a TOML string can carry.
    let id = if name.contains('\0') {
        None
    } else {
        m.name_to_id(ty, name)
    };
    id.ok_or_else(|| {
        let names: Vec<String> = (0..count)
            .map(|i| name_of(m, ty, i))
            .filter(|s| !s.is_empty())
            .collect();
        cfg_err(format!(
            "{key} = '{name}': no such name in the model (it has: {})",
            names.join(", ")
        ))
    })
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

/// Warnings that do not stop a run but are reported with the time they were raised.
const NOTED: [(mjtWarning, &str); 3] = [
    (mjtWarning::mjWARN_CONTACTFULL, "contact buffer full"),
    (mjtWarning::mjWARN_CNSTRFULL, "constraint buffer full"),
    (mjtWarning::mjWARN_BADCTRL, "invalid control"),
];

const WATCHED: [(mjtWarning, &str); 4] = [
    (
        mjtWarning::mjWARN_BADQACC,
        "unstable accelerations (NaN, Inf or huge value in qacc)",
    ),
    (
        mjtWarning::mjWARN_BADQVEL,
        "unstable velocities (NaN, Inf or huge value in qvel)",
    ),
    (
        mjtWarning::mjWARN_BADQPOS,
        "unstable positions (NaN, Inf or huge value in qpos)",
    ),
    (
        mjtWarning::mjWARN_INERTIA,
        "a body's inertia is not positive definite",
    ),
];

impl PlantConfig {
    /// Builds the plant; `base` is the folder the model path is relative to. The controlled
    /// joints are all moving joints, which must form one chain.
    pub fn build(&self, base: &Path) -> Result<MujocoPlant> {
        MujocoPlant::new(self.clone(), base, &[], &LoadOptions::default())
    }

    /// Builds the plant controlling the joints `joints` (named as in the model file; empty:
    /// all moving joints, which must then form one chain).
    pub fn build_arm(&self, base: &Path, joints: &[String]) -> Result<MujocoPlant> {
        MujocoPlant::new(self.clone(), base, joints, &LoadOptions::default())
    }

    /// [`PlantConfig::build_arm`], its model file loaded with `load`.
    pub fn build_arm_with(
        &self,
        base: &Path,
        joints: &[String],
        load: &LoadOptions,
    ) -> Result<MujocoPlant> {
        MujocoPlant::new(self.clone(), base, joints, load)
    }
}

/// The arm's (controlled) joints of a compiled model: names, qpos and dof addresses, and
/// their MuJoCo joint ids. Only 1-dof hinges and slides can be controlled.
struct ArmJoints {
    names: Vec<String>,
    qpos_adr: Vec<usize>,
    dof_adr: Vec<usize>,
    ids: Vec<usize>,
}

/// Every joint of `m` and the controlled ones among them (`wanted`, or the default).
fn arm_joints(m: &MjModel, path: &Path, wanted: &[String]) -> Result<(JointTable, ArmJoints)> {
    let table = JointTable::read(m);
    let ids = table.select(wanted, path)?;
    let arm = ArmJoints {
        names: ids.iter().map(|&j| table.names[j].clone()).collect(),
        qpos_adr: ids.iter().map(|&j| table.qpos_adr[j]).collect(),
        dof_adr: ids.iter().map(|&j| table.dof_adr[j]).collect(),
        ids,
    };
    Ok((table, arm))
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
fn skip_stages_that_do_nothing(m: &mut MjModel) {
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
fn set_timing(m: &mut MjModel, config: &PlantConfig) -> Result<usize> {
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
fn expand_perturbation(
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
fn perturb_bodies(m: &mut MjModel, bodies: &[BodyPerturbation]) -> Result<()> {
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
fn model_limits(m: &MjModel, ids: &[usize]) -> Vec<f64> {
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
fn urdf_efforts(path: &Path, joints: &[String], lim: &mut [f64]) {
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
fn joint_ranges(m: &MjModel, ids: &[usize]) -> Vec<Option<(f64, f64)>> {
    ids.iter()
        .map(|&j| {
            m.jnt_limited()[j].then(|| {
                let r = m.jnt_range()[j];
                (r[0], r[1])
            })
        })
        .collect()
}

fn perturb_joints(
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
fn add_payload(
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
    check_inertia(&format!("{key}.inertia"), &pi).map_err(cfg_err)?;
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
fn check_moving_bodies(m: &MjModel) -> Result<()> {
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
        check_inertia(&format!("body '{name}'"), &body_inertia_matrix(m, b))
            .map_err(Error::Model)?;
    }
    Ok(())
}

/// The disturbance terms: joints that exist, finite values, and noise whose band fits the
/// control rate (a cutoff above the Nyquist rate 1 / (2 control period) is refused: the
/// controller could not see such noise, only its aliases).
fn check_disturbances(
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
fn sensor_noise(s: Option<&SensorNoiseConfig>, n: usize) -> Result<(Vec<f64>, Vec<f64>)> {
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

impl MujocoPlant {
    fn new(
        mut config: PlantConfig,
        base: &Path,
        wanted: &[String],
        load: &LoadOptions,
    ) -> Result<Self> {
        let path = config.model_path(base);
        // Mesh files that are missing leave their geoms out (with a notice) when no body
        // needs them for its inertia: the dynamics are the file's own.
        let (mut m, mut notices) = dynamics_model(&path, load)?;
        let (table, arm) = arm_joints(&m, &path, wanted)?;
        check_couplings(&m, &table, &arm.ids)?;
        switch_off_actuators(&mut m, &arm.ids, &mut notices);
        let file = FileValues::read(&m);
        let substeps = set_timing(&mut m, &config)?;
        config.perturbation = expand_perturbation(&m, &table, &arm, &config.perturbation)?;
        let p = &config.perturbation;
        perturb_bodies(&mut m, &p.bodies)?;
        let mut from_model = model_limits(&m, &arm.ids);
        urdf_efforts(&path, &arm.names, &mut from_model);
        let ranges = joint_ranges(&m, &arm.ids);
        let torque_limit = perturb_joints(
            &mut m,
            &p.joints,
            &table.dof_adr,
            &arm.ids,
            from_model.clone(),
        )?;
        if let Some(pl) = &p.payload {
            add_payload(
                &mut m,
                pl,
                *arm.ids.last().unwrap_or(&0),
                &mut notices,
                load,
            )?;
        }
        check_moving_bodies(&m)?;
        skip_stages_that_do_nothing(&mut m);
        check_disturbances(
            &p.disturbance,
            &arm.names,
            m.opt().timestep * substeps as f64,
        )?;
        let n = arm.names.len();
        let index = |name: &str| arm.names.iter().position(|j| j == name).unwrap_or(0);
        let disturbance = Disturbance::new(&p.disturbance, index, config.seed);
        let (q_std, qd_std) = sensor_noise(p.sensor_noise.as_ref(), n)?;
        let slide: Vec<bool> = arm
            .ids
            .iter()
            .map(|&j| m.jnt_type()[j] == mjtJoint::mjJNT_SLIDE)
            .collect();
        let sampling = Sampling::build(
            &config.sampling,
            m.opt().timestep,
            substeps,
            &slide,
            qd_std.iter().any(|&s| s > 0.0),
        )?;

        // Derived constants (subtree masses, invweights, ...) after the changes.
        {
            let mut tmp = MjData::new(&mut m);
            tmp.set_const();
        }
        let hold_qpos = m.qpos0().to_vec();
        let hold_ctrl = vec![0.0; m.nu() as usize];
        let model = Arc::new(m);
        let data = MjData::new(model.clone());
        let seed = config.seed;
        let mut plant = MujocoPlant {
            data,
            model,
            path,
            config,
            all_joints: table,
            hold_qpos,
            hold_ctrl,
            arm_ids: arm.ids,
            joints: arm.names,
            qpos_adr: arm.qpos_adr,
            dof_adr: arm.dof_adr,
            substeps,
            disturbance,
            torque_limit,
            limits_in_file: from_model,
            ranges,
            q_std,
            qd_std,
            noise: rng(seed, STREAM_SENSOR),
            sampling,
            physics_step: 0,
            notices,
            file,
            xi: vec![0.0; n],
            warnings_seen: [0; WARNINGS],
            noted: Vec::new(),
        };
        let q0: Vec<f64> = plant
            .qpos_adr
            .iter()
            .map(|&a| plant.model.qpos0()[a])
            .collect();
        plant.reset(&q0, &vec![0.0; n])?;
        Ok(plant)
    }

    /// The compiled (perturbed) MuJoCo model, for the inventory and the renderer.
    pub(crate) fn model(&self) -> &MjModel {
        &self.model
    }

    /// A shared handle on the compiled model, for the renderer.
    pub(crate) fn model_handle(&self) -> Arc<MjModel> {
        self.model.clone()
    }

    /// qpos address of each arm joint.
    pub fn qpos_addresses(&self) -> &[usize] {
        &self.qpos_adr
    }

    /// The model file the plant was loaded from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn config(&self) -> &PlantConfig {
        &self.config
    }

    /// The compiled model's values after the perturbations (what the simulation uses).
    pub fn compiled_values(&self) -> FileValues {
        FileValues::read(&self.model)
    }

    /// Index of a body of the compiled model, by name.
    pub fn body_index(&self, name: &str) -> Option<usize> {
        if name.contains('\0') {
            return None;
        }
        self.model.name_to_id(MjtObjBase::mjOBJ_BODY, name)
    }

    /// The model file's values before perturbation.
    pub fn file_values(&self) -> &FileValues {
        &self.file
    }

    /// Notices raised while loading (e.g. servos switched off).
    pub fn notices(&self) -> &[String] {
        &self.notices
    }

    /// Torque limits the model file declares per joint (infinite where none), from its
    /// switched-off actuators and joint actuator force ranges.
    pub fn model_torque_limits(&self) -> &[f64] {
        &self.limits_in_file
    }

    /// The arm joints' values in the model file's keyframe `name` (an MJCF `<key>`); the
    /// message lists the keyframes there are.
    pub fn keyframe(&self, key: &str, name: &str) -> Result<Vec<f64>> {
        let m = &self.model;
        let nkey = m.nkey() as usize;
        let names: Vec<String> = (0..nkey)
            .map(|k| name_of(m, MjtObjBase::mjOBJ_KEY, k))
            .collect();
        let Some(k) = names.iter().position(|n| n == name) else {
            let have = if names.is_empty() {
                "none".to_string()
            } else {
                names.join(", ")
            };
            return Err(cfg_err(format!(
                "{key} = \"{name}\": {} has no keyframe of that name (keyframes: {have})",
                self.path.display()
            )));
        };
        let nq = m.nq() as usize;
        let row = &m.key_qpos()[k * nq..(k + 1) * nq];
        Ok(self.qpos_adr.iter().map(|&a| row[a]).collect())
    }

    /// Holds the uncontrolled joints at keyframe `name` from now on: every reset puts them at
    /// its `qpos` and the actuators that stay on at its `ctrl`.
    pub fn hold_keyframe(&mut self, key: &str, name: &str) -> Result<()> {
        self.keyframe(key, name)?;
        let m = &self.model;
        let k = (0..m.nkey() as usize)
            .position(|k| name_of(m, MjtObjBase::mjOBJ_KEY, k) == name)
            .unwrap_or(0);
        let (nq, nu) = (m.nq() as usize, m.nu() as usize);
        self.hold_qpos = m.key_qpos()[k * nq..(k + 1) * nq].to_vec();
        // The joints held at the keyframe (not the arm's: the scenario checks those, numbered
        // as the arm's) must start inside their ranges too.
        for j in 0..m.njnt() as usize {
            let hinge_or_slide = matches!(
                m.jnt_type()[j],
                mjtJoint::mjJNT_HINGE | mjtJoint::mjJNT_SLIDE
            );
            if self.arm_ids.contains(&j) || !hinge_or_slide || !m.jnt_limited()[j] {
                continue;
            }
            let v = self.hold_qpos[m.jnt_qposadr()[j] as usize];
            let [lo, hi] = m.jnt_range()[j];
            let tol = crate::util::validate::START_RANGE_TOLERANCE;
            if v < lo - tol || v > hi + tol {
                return Err(cfg_err(format!(
                    "{key} = \"{name}\": held joint '{}' starts at {v}, outside its range [{lo}, {hi}] in {}",
                    name_of(m, MjtObjBase::mjOBJ_JOINT, j),
                    self.path.display()
                )));
            }
        }
        self.hold_ctrl = m.key_ctrl()[k * nu..(k + 1) * nu].to_vec();
        let q = self.true_state().q;
        self.reset(&q, &vec![0.0; q.len()])
    }

    /// MuJoCo joint id of each controlled joint.
    pub(crate) fn joint_ids(&self) -> Vec<usize> {
        self.arm_ids.clone()
    }

    /// The qpos every reset starts from before the arm's joints are set.
    pub(crate) fn held_qpos(&self) -> &[f64] {
        &self.hold_qpos
    }

    /// Every joint of the model, in MuJoCo's order, with the joint above each (`None`: the
    /// world) and the position it is held at (the first qpos entry of the joint).
    pub fn all_joints(&self) -> Vec<(String, Option<usize>, f64)> {
        let t = &self.all_joints;
        (0..t.names.len())
            .map(|j| {
                (
                    t.names[j].clone(),
                    t.parent[j],
                    self.hold_qpos[t.qpos_adr[j]],
                )
            })
            .collect()
    }

    /// The current position of every joint of the model (the first qpos entry of each).
    pub fn all_positions(&self) -> Vec<f64> {
        let q = self.data.qpos();
        self.all_joints.qpos_adr.iter().map(|&a| q[a]).collect()
    }

    /// The model file's range of each joint (`None`: unlimited).
    pub fn joint_ranges(&self) -> &[Option<(f64, f64)>] {
        &self.ranges
    }

    /// Torque limit per joint (infinite where none is declared), applied to every command:
    /// the model file's, or a `torque_limit` perturbation's.
    pub fn torque_limits(&self) -> &[f64] {
        &self.torque_limit
    }

    /// The integrator of the compiled model.
    pub fn integrator(&self) -> Option<Integrator> {
        integrator_of_code(self.model.opt().integrator)
    }

    /// Physics timestep [s].
    pub fn timestep(&self) -> f64 {
        self.model.opt().timestep
    }

    /// Physics steps per control period.
    /// Computation delay of `[plant.sampling]` [s] (0 without one).
    pub fn delay(&self) -> f64 {
        self.sampling.delay_s(self.timestep())
    }

    pub fn substeps(&self) -> usize {
        self.substeps
    }

    pub fn disturbance(&self) -> &Disturbance {
        &self.disturbance
    }

    pub fn sensor_noise(&self) -> (&[f64], &[f64]) {
        (&self.q_std, &self.qd_std)
    }

    /// Restarts the plant's random streams from another seed (e.g. per Monte-Carlo sample).
    pub fn reseed(&mut self, seed: u64) {
        self.config.seed = seed;
        self.disturbance = Disturbance::new(
            &self.config.perturbation.disturbance,
            |name| self.joints.iter().position(|j| j == name).unwrap_or(0),
            seed,
        );
        self.noise = rng(seed, STREAM_SENSOR);
        // A plant without disturbance terms never writes Xi again (apply skips it).
        self.xi.iter_mut().for_each(|x| *x = 0.0);
    }

    /// Wall time of bare `mj_step` calls that replay a run open loop: from `(q0, qd0)`, each
    /// control period's applied torques `taus` (row-major, one row per control step) held
    /// for the substeps, minus the plant's disturbance at each physics step, exactly the
    /// generalized force the closed loop wrote. MuJoCo is deterministic, so the replay
    /// follows the closed loop's trajectory bit for bit (joint limits, contacts and all) and
    /// the two timings compare like with like. The forces are computed before the clock
    /// starts: the timed loop is the MuJoCo step and the write of its input. The plant is
    /// reset afterwards; the joint positions the replay ended at are returned with the time.
    pub fn time_replay(&mut self, q0: &[f64], qd0: &[f64], taus: &[f64]) -> Result<Replay> {
        let n = self.dof();
        self.reset(q0, qd0)?;
        let dt = self.timestep();
        let mut forces = Vec::with_capacity(taus.len() * self.substeps);
        let mut xi = vec![0.0; n];
        // MjData's clock: a running sum of timesteps, as the closed loop read it.
        let mut t = self.data.time();
        for row in taus.chunks_exact(n) {
            for _ in 0..self.substeps {
                self.disturbance.eval(t, &mut xi);
                t += dt;
                forces.extend(row.iter().zip(&xi).map(|(a, x)| a - x));
            }
        }
        let t0 = std::time::Instant::now();
        self.bare_replay_steps(&forces);
        let elapsed = t0.elapsed();
        let q_end = self.true_state().q;
        self.reset(q0, qd0)?;
        Ok(Replay { elapsed, q_end })
    }

    /// Bare `mj_step`s under the given generalized forces (one row of `dof()` entries per
    /// physics step). Never inlined, so an instruction counter can attribute its cost (the
    /// instruction benchmark reads this function's inclusive count).
    #[inline(never)]
    fn bare_replay_steps(&mut self, forces: &[f64]) {
        for row in forces.chunks_exact(self.dof()) {
            let qfrc = self.data.qfrc_applied_mut();
            for (i, &a) in self.dof_adr.iter().enumerate() {
                qfrc[a] = row[i];
            }
            self.data.step();
        }
    }

    /// Index of the MuJoCo dof of each arm joint.
    pub fn dof_addresses(&self) -> &[usize] {
        &self.dof_adr
    }

    /// MuJoCo's joint-space inertia and bias (qfrc_bias = C qd + G) at a state, on the
    /// plant's compiled model. Uses a scratch MjData; the plant's state is untouched.
    pub fn mass_and_bias(&self, q: &[f64], qd: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
        crate::util::validate::vector("q", q, Some(self.dof()), Sign::Any, Kind::State)?;
        crate::util::validate::vector("qd", qd, Some(self.dof()), Sign::Any, Kind::State)?;
        mass_and_bias(&self.model, &self.qpos_adr, &self.dof_adr, q, qd)
    }

    /// One control period with a computation delay: `applied` (the clipped command) enters
    /// the delay line, every physics step applies the command in effect then, and `applied`
    /// becomes the torque in effect at the period's start.
    fn apply_delayed(&mut self, applied: &mut [f64]) -> Result<()> {
        let Some(line) = self.sampling.delay.as_mut() else {
            return Ok(());
        };
        line.issue(self.physics_step, applied);
        applied.copy_from_slice(line.at(self.physics_step));
        for _ in 0..self.substeps {
            let t = self.data.time();
            self.disturbance.eval(t, &mut self.xi);
            let Some(line) = self.sampling.delay.as_mut() else {
                return Ok(());
            };
            let tau = line.at(self.physics_step);
            for (i, &a) in self.dof_adr.iter().enumerate() {
                self.data.qfrc_applied_mut()[a] = tau[i] - self.xi[i];
            }
            self.data.step();
            self.physics_step += 1;
            self.check_health()?;
        }
        Ok(())
    }

    fn check_health(&mut self) -> Result<()> {
        let t = self.data.time();
        let w = self.data.warning();
        for (kind, what) in NOTED {
            let k = kind as usize;
            if w[k].number > self.warnings_seen[k] {
                self.warnings_seen[k] = w[k].number;
                self.noted.push((t, format!("MuJoCo warning: {what}")));
            }
        }
        for (kind, what) in WATCHED {
            let k = kind as usize;
            if w[k].number > self.warnings_seen[k] {
                self.warnings_seen[k] = w[k].number;
                return Err(Error::Diverged {
                    time: t,
                    reason: format!("MuJoCo warning: {what}"),
                });
            }
        }
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        if qpos.iter().chain(qvel.iter()).any(|v| !v.is_finite()) {
            return Err(Error::Diverged {
                time: t,
                reason: "non-finite state".into(),
            });
        }
        Ok(())
    }
}

/// M (row-major, n x n over the arm joints) and qfrc_bias of `model` at a state.
fn mass_and_bias(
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
    pub fn load_with(path: &Path, load: &LoadOptions) -> Result<Self> {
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
    /// stay at the model's `qpos0`.
    pub fn load_arm(path: &Path, joints: &[String]) -> Result<Self> {
        Self::load_arm_with(path, joints, &LoadOptions::default())
    }

    /// [`MujocoReference::load_arm`] with `load`'s package folders and notice sink.
    pub fn load_arm_with(path: &Path, joints: &[String], load: &LoadOptions) -> Result<Self> {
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

impl Plant for MujocoPlant {
    fn dof(&self) -> usize {
        self.joints.len()
    }

    fn joint_names(&self) -> &[String] {
        &self.joints
    }

    fn control_period(&self) -> f64 {
        self.timestep() * self.substeps as f64
    }

    fn time(&self) -> f64 {
        self.data.time()
    }

    fn reset(&mut self, q0: &[f64], qd0: &[f64]) -> Result<()> {
        crate::util::validate::vector("q0", q0, Some(self.dof()), Sign::Any, Kind::State)?;
        crate::util::validate::vector("qd0", qd0, Some(self.dof()), Sign::Any, Kind::State)?;
        self.data.reset();
        self.data.qpos_mut().copy_from_slice(&self.hold_qpos);
        self.data.ctrl_mut().copy_from_slice(&self.hold_ctrl);
        for (i, &a) in self.qpos_adr.iter().enumerate() {
            self.data.qpos_mut()[a] = q0[i];
        }
        for (i, &a) in self.dof_adr.iter().enumerate() {
            self.data.qvel_mut()[a] = qd0[i];
        }
        self.data.forward();
        self.warnings_seen = [0; WARNINGS];
        self.noted.clear();
        self.noise = rng(self.config.seed, STREAM_SENSOR);
        self.sampling.reset();
        self.physics_step = 0;
        Ok(())
    }

    fn true_state(&self) -> State {
        State {
            q: self.qpos_adr.iter().map(|&a| self.data.qpos()[a]).collect(),
            qd: self.dof_adr.iter().map(|&a| self.data.qvel()[a]).collect(),
        }
    }

    fn sense(&mut self, truth: &mut State, measured: &mut State) {
        let (qpos, qvel) = (self.data.qpos(), self.data.qvel());
        let n = self.qpos_adr.len();
        let (tq, tqd) = (&mut truth.q[..n], &mut truth.qd[..n]);
        let (mq, mqd) = (&mut measured.q[..n], &mut measured.qd[..n]);
        for i in 0..n {
            tq[i] = qpos[self.qpos_adr[i]];
            tqd[i] = qvel[self.dof_adr[i]];
            mq[i] = tq[i];
            mqd[i] = tqd[i];
        }
        for i in 0..n {
            if self.q_std[i] > 0.0 {
                mq[i] += self.q_std[i] * normal(&mut self.noise);
            }
            if self.qd_std[i] > 0.0 {
                mqd[i] += self.qd_std[i] * normal(&mut self.noise);
            }
        }
        self.sampling.sense(mq, mqd);
    }

    fn apply(&mut self, tau: &[f64], applied: &mut [f64]) -> Result<()> {
        if let Some(i) = tau.iter().position(|v| !v.is_finite()) {
            return Err(Error::Diverged {
                time: self.data.time(),
                reason: format!(
                    "the controller commanded a non-finite torque on joint {}",
                    i + 1
                ),
            });
        }
        for i in 0..tau.len() {
            let lim = self.torque_limit[i];
            applied[i] = tau[i].clamp(-lim, lim);
        }
        if self.sampling.delay.is_some() {
            return self.apply_delayed(applied);
        }
        for _ in 0..self.substeps {
            if !self.disturbance.is_empty() {
                self.disturbance.eval(self.data.time(), &mut self.xi);
            }
            let qfrc = self.data.qfrc_applied_mut();
            for ((&a, &tau), &xi) in self.dof_adr.iter().zip(&*applied).zip(&self.xi) {
                qfrc[a] = tau - xi;
            }
            self.data.step();
            self.check_health()?;
        }
        Ok(())
    }

    fn take_warnings(&mut self) -> Vec<(f64, String)> {
        std::mem::take(&mut self.noted)
    }
}
