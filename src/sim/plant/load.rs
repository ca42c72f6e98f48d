//! Finding and loading a model file (MJCF or URDF) with its checks, and reading the compiled
//! model: body inertia, names, the arm's joints.

use std::path::Path;
use std::sync::Once;

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::MjtObjBase;
use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

use crate::io::urdf_files::LoadOptions;
use crate::sim::arm::JointTable;
use crate::util::error::{Error, Result};
use crate::util::validate::config as cfg_err;

static QUIET: Once = Once::new();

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
pub(super) fn dynamics_model(path: &Path, load: &LoadOptions) -> Result<(MjModel, Vec<String>)> {
    let (m, notices) = crate::sim::mjcf_nominal::load_for_nominal(path, load)?;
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
pub(super) fn set_body_inertia(m: &mut MjModel, b: usize, i: &Matrix3<f64>) {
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

pub(super) fn find(
    m: &MjModel,
    ty: MjtObjBase,
    key: &str,
    name: &str,
    count: usize,
) -> Result<usize> {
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

/// The arm's (controlled) joints of a compiled model: names, qpos and dof addresses, and
/// their MuJoCo joint ids. Only 1-dof hinges and slides can be controlled.
pub(super) struct ArmJoints {
    pub(super) names: Vec<String>,
    pub(super) qpos_adr: Vec<usize>,
    pub(super) dof_adr: Vec<usize>,
    pub(super) ids: Vec<usize>,
}

/// Every joint of `m` and the controlled ones among them (`wanted`, or the default).
pub(super) fn arm_joints(
    m: &MjModel,
    path: &Path,
    wanted: &[String],
) -> Result<(JointTable, ArmJoints)> {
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
