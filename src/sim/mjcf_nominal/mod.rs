//! An MJCF file as the nominal model: MuJoCo's compiler parses the file (so defaults,
//! `inertiafromgeom`, `<include>` and the rest are honoured exactly as MuJoCo compiles them),
//! and the compiled, unperturbed parameters are turned into the body-local tree of
//! [`crate::dynamics::tree`]; our dynamics do all the computing.
//!
//! The tree:
//!
//! - every hinge or slide joint is one tree body, in MuJoCo's joint order; a body with
//!   several joints, or a ball or free joint, is refused with the body named;
//! - a body without joints is welded to its parent: its mass, centre of mass and inertia are
//!   combined into the nearest moving ancestor (or dropped, when that is the world), and its
//!   children's origins are composed through it;
//! - a tree body's frame is MuJoCo's body frame moved to the joint (`jnt_pos`), turned back
//!   by the joint's reference angle (`ref`, MuJoCo's `qpos0`) so that `q` is measured as
//!   MuJoCo measures it; the MuJoCo body frame sits at `-jnt_pos` in it, so centres of mass
//!   and the children's origins move by `-jnt_pos` (inertia axes do not turn);
//! - damping, armature and friction loss are the dofs' compiled values, gravity is
//!   `opt.gravity` (zero when the model disables gravity).
//!
//! A model whose mesh files are missing still loads when no body takes its inertia from a
//! missing mesh: the file is parsed into a model specification (mjSpec), the geoms of the
//! missing meshes and the meshes are removed, and the rest is compiled. When a body's inertia
//! would come from a missing mesh, the error names the body, the mesh and the file.

use std::path::Path;

use mujoco_rs::mujoco_c::mjtDisableBit;
use mujoco_rs::mujoco_c::mjtJoint;
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::MjtObjBase;
use nalgebra::{Isometry3, Matrix3, Quaternion, Translation3, UnitQuaternion, Vector3};

use super::plant::{body_inertia_matrix, load_model, name_of};
use crate::dynamics::Body;
use crate::dynamics::JointKind;
use crate::dynamics::UrdfModel;
use crate::dynamics::GRAVITY;
use crate::io::urdf_files::LoadOptions;
use crate::util::error::{Error, Result};

mod meshes;

use meshes::without_missing_meshes;

/// The file format of a nominal model, from its extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NominalFormat {
    /// `.urdf` (and `.xacro`, which is refused with the hint to expand it).
    Urdf,
    /// `.xml`.
    Mjcf,
}

impl NominalFormat {
    /// The format of `path`; any extension but `.xml`, `.urdf` (or `.xacro`) is refused.
    pub fn of(path: &Path) -> Result<Self> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("xml") => Ok(NominalFormat::Mjcf),
            Some("urdf") | Some("xacro") => Ok(NominalFormat::Urdf),
            other => Err(Error::Config(format!(
                "{}: {}; a nominal model is an MJCF (.xml) or a URDF (.urdf)",
                path.display(),
                match other {
                    Some(e) => format!("the extension '.{e}' is neither format"),
                    None => "the file name has no extension".into(),
                }
            ))),
        }
    }
}

/// A nominal model read from a file of either format.
#[derive(Debug, Clone)]
pub struct NominalFile {
    pub format: NominalFormat,
    /// The moving bodies (fixed and jointless bodies merged in).
    pub chain: UrdfModel,
    /// Gravity acceleration in the world frame (a URDF's: `-GRAVITY` along z).
    pub gravity: Vector3<f64>,
    /// What was done to load the file (e.g. missing visual meshes removed).
    pub notices: Vec<String>,
}

/// Reads a nominal model: `.xml` as MJCF, `.urdf` as URDF. `what` names the file in
/// messages (e.g. "nominal model").
pub fn read_nominal(path: &Path, what: &str) -> Result<NominalFile> {
    read_nominal_with(path, what, &LoadOptions::default())
}

/// [`read_nominal`] with `load`'s package folders and notice sink.
pub fn read_nominal_with(path: &Path, what: &str, load: &LoadOptions) -> Result<NominalFile> {
    crate::util::fsguard::check_input(path, what, crate::util::fsguard::MAX_MODEL_BYTES)?;
    match NominalFormat::of(path)? {
        NominalFormat::Urdf => Ok(NominalFile {
            format: NominalFormat::Urdf,
            chain: UrdfModel::from_urdf_file(path)?,
            gravity: Vector3::new(0.0, 0.0, -GRAVITY),
            notices: Vec::new(),
        }),
        NominalFormat::Mjcf => {
            let m = mjcf_nominal_with(path, load)?;
            Ok(NominalFile {
                format: NominalFormat::Mjcf,
                chain: chain_of(path, &m.bodies),
                gravity: m.gravity,
                notices: m.notices,
            })
        }
    }
}

/// The tree of an MJCF file, as MuJoCo compiles it.
#[derive(Debug, Clone)]
pub struct MjcfNominal {
    pub bodies: Vec<Body>,
    pub gravity: Vector3<f64>,
    pub notices: Vec<String>,
}

/// Compiles `path` with MuJoCo (unperturbed) and extracts the nominal tree.
pub fn mjcf_nominal(path: &Path) -> Result<MjcfNominal> {
    mjcf_nominal_with(path, &LoadOptions::default())
}

/// [`mjcf_nominal`] with `load`'s package folders and notice sink.
pub fn mjcf_nominal_with(path: &Path, load: &LoadOptions) -> Result<MjcfNominal> {
    let (m, notices) = load_for_nominal(path, load)?;
    let bodies = tree_bodies(&m, path)?;
    let g = m.opt().gravity;
    let gravity = if m.opt().disableflags & mjtDisableBit::mjDSBL_GRAVITY as i32 != 0 {
        Vector3::zeros()
    } else {
        Vector3::new(g[0], g[1], g[2])
    };
    Ok(MjcfNominal {
        bodies,
        gravity,
        notices,
    })
}

/// The same bodies as the chain the scenario keeps (for the inventory and the units).
fn chain_of(path: &Path, bodies: &[Body]) -> UrdfModel {
    UrdfModel {
        name: path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        bodies: bodies.to_vec(),
    }
}

/// Mass, first moment and inertia about the frame origin of the parts merged into one body.
#[derive(Debug, Clone, Copy)]
struct MassSum {
    mass: f64,
    moment: Vector3<f64>,
    inertia_origin: Matrix3<f64>,
}

/// `m (|c|^2 E - c c^T)`: the parallel-axis term of a point mass `m` at `c`.
fn parallel_axis(m: f64, c: &Vector3<f64>) -> Matrix3<f64> {
    (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * m
}

impl MassSum {
    fn zero() -> Self {
        MassSum {
            mass: 0.0,
            moment: Vector3::zeros(),
            inertia_origin: Matrix3::zeros(),
        }
    }

    /// Adds a body of mass `m`, centre of mass `c` and inertia `i` about it (frame axes).
    fn add(&mut self, m: f64, c: &Vector3<f64>, i: &Matrix3<f64>) {
        self.mass += m;
        self.moment += c * m;
        self.inertia_origin += i + parallel_axis(m, c);
    }

    /// Mass, centre of mass and inertia about the centre of mass.
    fn total(&self) -> (f64, Vector3<f64>, Matrix3<f64>) {
        if self.mass <= 0.0 {
            return (0.0, Vector3::zeros(), self.inertia_origin);
        }
        let c = self.moment / self.mass;
        let i = self.inertia_origin - parallel_axis(self.mass, &c);
        (self.mass, c, (i + i.transpose()) * 0.5)
    }
}

fn v3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

fn quat(q: &[f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
}

fn body_name(m: &MjModel, b: usize) -> String {
    let n = name_of(m, MjtObjBase::mjOBJ_BODY, b);
    if n.is_empty() {
        format!("body{b}")
    } else {
        n
    }
}

/// The joint of body `b`, if any; a second joint, a ball or a free joint is refused.
fn joint_of(m: &MjModel, b: usize, path: &Path) -> Result<Option<usize>> {
    let n = m.body_jntnum()[b] as usize;
    let first = m.body_jntadr()[b].max(0) as usize;
    if n == 0 {
        return Ok(None);
    }
    if n > 1 {
        let names: Vec<String> = (first..first + n).map(|j| joint_name(m, j)).collect();
        return Err(Error::Model(format!(
            "{}: body '{}' has {n} joints ({}); the nominal model takes one hinge or slide joint \
             per body (split the body, one joint each, with zero-mass bodies in between)",
            path.display(),
            body_name(m, b),
            names.join(", ")
        )));
    }
    match m.jnt_type()[first] {
        mjtJoint::mjJNT_HINGE | mjtJoint::mjJNT_SLIDE => Ok(Some(first)),
        other => Err(Error::Model(format!(
            "{}: body '{}' has joint '{}' of type {}; the nominal model takes hinge and slide \
             joints only",
            path.display(),
            body_name(m, b),
            joint_name(m, first),
            match other {
                mjtJoint::mjJNT_BALL => "ball",
                mjtJoint::mjJNT_FREE => "free",
                _ => "unknown",
            }
        ))),
    }
}

/// A joint's name; an unnamed joint is `joint<k>` (counted from 1), as the plant names it.
fn joint_name(m: &MjModel, j: usize) -> String {
    let n = name_of(m, MjtObjBase::mjOBJ_JOINT, j);
    if n.is_empty() {
        format!("joint{}", j + 1)
    } else {
        n
    }
}

/// Where a MuJoCo body is: the tree body it is rigidly part of (`None`: the world) and the
/// pose of its MuJoCo frame in that tree body's frame.
struct Attachment {
    anchor: Option<usize>,
    pose: Isometry3<f64>,
}

/// The tree body of joint `j` on MuJoCo body `b`, whose frame is at `in_parent` in the
/// parent tree body's frame; mass and inertia are filled in later.
fn tree_body(
    m: &MjModel,
    b: usize,
    j: usize,
    parent: Option<usize>,
    in_parent: &Isometry3<f64>,
) -> Body {
    let jpos = v3(&m.jnt_pos()[j]);
    let axis = v3(&m.jnt_axis()[j]);
    let reference = m.qpos0()[m.jnt_qposadr()[j] as usize];
    let (kind, turn_back) = match m.jnt_type()[j] {
        mjtJoint::mjJNT_SLIDE => (
            JointKind::Prismatic,
            Isometry3::from_parts(
                Translation3::from(-axis * reference),
                UnitQuaternion::identity(),
            ),
        ),
        _ => (
            JointKind::Revolute,
            Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_scaled_axis(axis.normalize() * -reference),
            ),
        ),
    };
    let dof = m.jnt_dofadr()[j] as usize;
    Body {
        name: body_name(m, b),
        joint: joint_name(m, j),
        kind,
        parent,
        origin: in_parent * Translation3::from(jpos) * turn_back,
        axis,
        mass: 0.0,
        com: Vector3::zeros(),
        inertia: Matrix3::zeros(),
        damping: m.dof_damping()[dof],
        armature: m.dof_armature()[dof],
        friction: m.dof_frictionloss()[dof],
    }
}

/// Every hinge and slide joint of a compiled model as a tree, jointless bodies merged.
pub(crate) fn tree_bodies(m: &MjModel, path: &Path) -> Result<Vec<Body>> {
    let nbody = m.nbody() as usize;
    let mut at = vec![Attachment {
        anchor: None,
        pose: Isometry3::identity(),
    }];
    let mut out: Vec<Body> = Vec::new();
    let mut sums: Vec<MassSum> = Vec::new();
    for b in 1..nbody {
        let p = m.body_parentid()[b] as usize;
        let local = Isometry3::from_parts(
            Translation3::from(v3(&m.body_pos()[b])),
            quat(&m.body_quat()[b]),
        );
        let in_parent = at[p].pose * local;
        let (anchor, pose) = match joint_of(m, b, path)? {
            None => (at[p].anchor, in_parent),
            Some(j) => {
                out.push(tree_body(m, b, j, at[p].anchor, &in_parent));
                sums.push(MassSum::zero());
                let jpos = v3(&m.jnt_pos()[j]);
                (
                    Some(out.len() - 1),
                    Isometry3::translation(-jpos.x, -jpos.y, -jpos.z),
                )
            }
        };
        if let Some(k) = anchor {
            let r = pose.rotation.to_rotation_matrix().into_inner();
            let com = pose * nalgebra::Point3::from(v3(&m.body_ipos()[b]));
            let inertia = r * body_inertia_matrix(m, b) * r.transpose();
            sums[k].add(m.body_mass()[b], &com.coords, &inertia);
        }
        at.push(Attachment { anchor, pose });
    }
    if out.is_empty() {
        return Err(Error::Model(format!(
            "{}: the model has no hinge or slide joints",
            path.display()
        )));
    }
    for (body, s) in out.iter_mut().zip(&sums) {
        (body.mass, body.com, body.inertia) = s.total();
    }
    Ok(out)
}

/// Compiles the file; when that fails and mesh files are missing, compiles it again without
/// them if no body takes its inertia from them.
pub(crate) fn load_for_nominal(path: &Path, load: &LoadOptions) -> Result<(MjModel, Vec<String>)> {
    match load_model(path, load) {
        Ok(m) => Ok((m, Vec::new())),
        // Only a file MuJoCo itself could not compile is retried without its missing meshes;
        // a FIFO, a device or an oversized file was refused before anything opened it.
        // (A URDF's meshes are resolved or dropped by its own rewriting, before MuJoCo.)
        Err(e @ Error::MujocoLoad { .. }) if !is_urdf(path) => {
            match without_missing_meshes(path)? {
                Some((m, notice)) => Ok((m, vec![notice])),
                None => Err(e),
            }
        }
        Err(e) => Err(e),
    }
}

fn is_urdf(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("urdf"))
}
