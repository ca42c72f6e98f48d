//! Rigid-body dynamics of a kinematic tree of revolute and prismatic joints, in body-local
//! frames (Featherstone, *Rigid Body Dynamics Algorithms*, 2008), with a parameters/workspace
//! split: [`TreeModel`] holds the parameters and is immutable (`Send + Sync`), [`TreeData`]
//! holds every per-body buffer, sized once for the model's bodies. Given a `&mut TreeData` and
//! output buffers of the right size, no algorithm allocates.
//!
//! The equations of motion are
//!
//! `H(q) qdd + C(q, qd) qd + G(q) + D qd = tau`
//!
//! with `H` including the joint armature (rotor inertia on its diagonal, as MuJoCo adds it)
//! and `D` the diagonal viscous damping, which no algorithm below includes except
//! [`model_torque`] (it is exposed separately by [`damping_torque`] and
//! [`TreeModel::damping`]).
//!
//! # Frames and conventions
//!
//! Body `i` has parent `lambda(i)` (`None` for the world); its frame is its joint frame moved
//! by the joint: `T_i(q_i) = origin_i * Rot(axis_i, q_i)` for a revolute joint and
//! `origin_i * Trans(axis_i q_i)` for a prismatic one, where `origin_i` is the joint frame's
//! pose in the parent body frame (the convention of [`UrdfModel`] and of MuJoCo's bodies
//! with the joint at the body origin). In body coordinates the motion subspace `S_i` is the
//! constant `(axis_i, 0)` (revolute) or `(0, axis_i)` (prismatic). Spatial vectors are
//! Plücker coordinates with the angular part first, as in [`crate::dynamics::spatial`].
//!
//!
//! The algorithms, each beside its derivation: [`kinematics`] (the joint transforms and the
//! body poses), [`rnea`] (inverse dynamics, bias, gravity), [`crba`] (the inertia matrix),
//! [`coriolis`] (the Coriolis matrix) and [`passivity`] (the model torque and the kinetic
//! form, the recursions of every control step).
//!
//! # Example
//!
//! ```
//! use cobot_track::dynamics::tree::{crba, passivity_rnea};
//! use cobot_track::dynamics::{JointKind, Body, TreeModel};
//! use nalgebra::{DMatrix, Isometry3, Matrix3, Vector3};
//!
//! let link = |parent, kind| Body {
//!     name: "link".into(),
//!     joint: "joint".into(),
//!     kind,
//!     parent,
//!     origin: Isometry3::translation(0.0, 0.0, 0.3),
//!     axis: Vector3::y(),
//!     mass: 1.0,
//!     com: Vector3::new(0.0, 0.0, 0.15),
//!     inertia: Matrix3::identity() * 0.01,
//!     damping: 0.1,
//!     armature: 0.05,
//!     friction: 0.0,
//! };
//! // A hinge carrying a second hinge and, beside it, a slide: a tree of three joints.
//! let model = TreeModel::new(vec![
//!     link(None, JointKind::Revolute),
//!     link(Some(0), JointKind::Revolute),
//!     link(Some(0), JointKind::Prismatic),
//! ])
//! .unwrap();
//! let mut data = model.make_data();
//! let (q, qd) = ([0.1, -0.4, 0.02], [0.5, 1.0, -0.1]);
//! let mut h = DMatrix::zeros(3, 3);
//! crba(&model, &mut data, &q, &mut h);
//! assert_eq!(h[(1, 2)], 0.0); // siblings do not couple through H
//! let mut tau = [0.0; 3];
//! passivity_rnea(&model, &mut data, &q, &qd, &qd, &[0.0; 3], &mut tau); // = bias
//! ```

mod coriolis;
mod crba;
mod kinematics;
mod local;
mod packed;
mod passivity;
mod rnea;

use nalgebra::{
    DMatrix, Isometry3, Matrix3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6,
};

use self::local::{join, BodyInertia, Xform};
use self::packed::{PInertia, PXform, R6, S6, V4};
use super::spatial::skew;
use super::urdf::{check_inertia, JointKind, UrdfModel};
use super::wide::Lanes;
use super::GRAVITY;
use crate::util::core_error::{CoreError, Layer};
use crate::util::error::{Error, Result};

pub use self::coriolis::coriolis_matrix;
pub use self::crba::crba;
pub use self::kinematics::forward_kinematics;
pub use self::passivity::{kinetic_form, model_torque, passivity_rnea};
pub use self::rnea::{bias, damping_torque, gravity, rnea};
#[cfg(test)]
use self::{kinematics::*, passivity::*, rnea::*};

/// One moving body of a tree and its joint (parameters only, no state): what the URDF and
/// MJCF readers produce and [`TreeModel::new`] takes.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Body name.
    pub name: String,
    /// Name of the joint that moves the body.
    pub joint: String,
    pub kind: JointKind,
    /// Index of the parent body, `None` when the parent is the world. Must be smaller than
    /// the body's own index (bodies in topological order).
    pub parent: Option<usize>,
    /// Pose of the joint frame in the parent body frame (or in the world) at `q = 0`.
    pub origin: Isometry3<f64>,
    /// Joint axis in the joint (= body) frame; normalised by the constructor.
    pub axis: Vector3<f64>,
    /// Mass [kg].
    pub mass: f64,
    /// Centre of mass in the body frame [m].
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, body axes [kg m^2].
    pub inertia: Matrix3<f64>,
    /// Viscous joint damping [N m s/rad or N s/m].
    pub damping: f64,
    /// Rotor (reflected) inertia added to H's diagonal [kg m^2 or kg].
    pub armature: f64,
    /// Coulomb friction (MuJoCo's frictionloss); kept with the parameters, used by no
    /// algorithm here.
    pub friction: f64,
}

/// Per-body parameters in the form the algorithms use.
#[derive(Debug, Clone)]
struct Link {
    parent: Option<usize>,
    kind: JointKind,
    /// Motion subspace in body coordinates: `(axis, 0)` (revolute) or `(0, axis)`.
    s: Vector6<f64>,
    inertia: BodyInertia,
    /// The joint axis in body coordinates (the non-zero half of `s`), and `inertia`, in the
    /// packed layout of the per-step recursions.
    axis4: V4,
    inertia4: PInertia,
    /// The columns of the transpose of the origin's rotation `R0^T` (parent coordinates to
    /// joint coordinates), of `K R0^T` and of `K^2 R0^T` with `K = skew(axis)`: the
    /// parent-to-body rotation at angle `q` is
    /// `Rot(axis, q)^T R0^T = R0^T - sin(q) K R0^T + (1 - cos(q)) K^2 R0^T`.
    rot4: [[V4; 3]; 3],
    /// The origin's rotation times the axis (prismatic joints move along it in the parent
    /// frame), and the origin's position.
    axis_in_parent4: V4,
    pos04: V4,
}

impl Link {
    /// The joint axis times `x`.
    #[inline(always)]
    fn axis_times<L: Lanes>(&self, x: f64) -> L {
        L::ld(&self.axis4).mul(L::splat(x))
    }

    /// `S x` in the packed layout: the axis times `x` in the joint's half, zero in the other.
    #[inline(always)]
    fn joint4<L: Lanes>(&self, x: f64) -> R6<L> {
        let d = self.axis_times(x);
        match self.kind {
            JointKind::Revolute => (d, L::zero()),
            JointKind::Prismatic => (L::zero(), d),
        }
    }

    /// `m + S x`, adding only the half of `S x` that is not zero (`d = axis x`).
    #[inline(always)]
    fn plus_joint4<L: Lanes>(&self, m: R6<L>, d: L) -> R6<L> {
        match self.kind {
            JointKind::Revolute => (m.0.add(d), m.1),
            JointKind::Prismatic => (m.0, m.1.add(d)),
        }
    }

    /// `S^T f`: the axis against the half of `f` that the joint transmits.
    #[inline(always)]
    fn transmitted4<L: Lanes>(&self, f: R6<L>) -> f64 {
        let axis = L::ld(&self.axis4);
        match self.kind {
            JointKind::Revolute => axis.dot(f.0),
            JointKind::Prismatic => axis.dot(f.1),
        }
    }
}

/// Parameters of a kinematic tree: immutable, shareable across threads.
#[derive(Debug, Clone)]
pub struct TreeModel {
    bodies: Vec<Body>,
    links: Vec<Link>,
    joint_names: Vec<String>,
    damping: Vec<f64>,
    armature: Vec<f64>,
    gravity: Vector3<f64>,
    /// Identity of the parameters (copied by `clone`, which copies them unchanged), so a
    /// workspace knows whose transforms it caches.
    id: u64,
}

/// Source of [`TreeModel`] identities.
static NEXT_MODEL_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

/// Workspace of the algorithms for one [`TreeModel`]: every per-body buffer, allocated once.
/// After [`forward_kinematics`] it holds the bodies' world poses; after any other algorithm
/// its contents are scratch.
#[derive(Debug, Clone)]
pub struct TreeData {
    /// Parent-to-body transforms at the last `q`.
    xup: Vec<Xform>,
    /// The `q` and model the transforms were computed for: a second algorithm at the same
    /// configuration (the Lyapunov function after the control torque) reuses them.
    xup_q: Vec<f64>,
    xup_model: u64,
    /// Whether `xup` holds the packed transforms `pxup` (the per-step recursions skip it).
    xup_unpacked: bool,
    /// The transforms at the last `q` in the packed layout, and the per-step recursions'
    /// velocities `w` (of `qd`), `u` (of `v`), accelerations and forces in it.
    pxup: Vec<PXform>,
    pw: Vec<S6>,
    pu: Vec<S6>,
    pa: Vec<S6>,
    pf: Vec<S6>,
    /// World orientation and position of each body frame.
    world_rot: Vec<Matrix3<f64>>,
    world_pos: Vec<Vector3<f64>>,
    /// Velocities of the Coriolis-matrix recursion.
    v: Vec<Vector6<f64>>,
    /// `v_i x S_i`.
    sdot: Vec<Vector6<f64>>,
    /// Composite inertias and composite Coriolis blocks `B`.
    ic: Vec<BodyInertia>,
    bc: Vec<Matrix6<f64>>,
}

fn model_err(msg: String) -> Error {
    Error::Model(msg)
}

fn finite3(v: &Vector3<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl TreeModel {
    /// Builds a tree from plain body descriptors. Gravity is [`GRAVITY`] along -z of the
    /// world. Fails (naming the body) on a parent index that is not smaller than the body's
    /// own, a zero or non-finite axis, a negative or non-finite mass, damping or armature, a
    /// non-finite origin or centre of mass, or a non-physical inertia.
    pub fn new(mut bodies: Vec<Body>) -> Result<Self> {
        if bodies.is_empty() {
            return Err(model_err("the tree has no bodies".into()));
        }
        let mut links = Vec::with_capacity(bodies.len());
        for (i, b) in bodies.iter_mut().enumerate() {
            let what = format!("body {i} ('{}', joint '{}')", b.name, b.joint);
            if let Some(p) = b.parent {
                if p >= i {
                    return Err(model_err(format!(
                        "{what}: parent index {p} is not smaller than the body's index; \
                         bodies must come in topological order"
                    )));
                }
            }
            let norm = b.axis.norm();
            if !norm.is_finite() || norm < 1e-12 {
                return Err(model_err(format!("{what}: zero or non-finite joint axis")));
            }
            b.axis /= norm;
            for (key, v) in [
                ("mass", b.mass),
                ("damping", b.damping),
                ("armature", b.armature),
                ("friction", b.friction),
            ] {
                if !v.is_finite() || v < 0.0 {
                    return Err(model_err(format!(
                        "{what}: {key} {v} must be a non-negative number"
                    )));
                }
            }
            let t = &b.origin.translation.vector;
            let qr = b.origin.rotation.quaternion();
            if !finite3(t) || !qr.coords.iter().all(|x| x.is_finite()) || !finite3(&b.com) {
                return Err(model_err(format!(
                    "{what}: non-finite origin or centre of mass"
                )));
            }
            check_inertia(&b.inertia)
                .map_err(|r| CoreError::bad_inertia(Layer::Model, what.clone(), r))?;
            let inertia = (b.inertia + b.inertia.transpose()) * 0.5;
            let rot0 = b.origin.rotation.to_rotation_matrix().into_inner();
            let k = skew(&b.axis);
            let s = match b.kind {
                JointKind::Revolute => join(&b.axis, &Vector3::zeros()),
                JointKind::Prismatic => join(&Vector3::zeros(), &b.axis),
            };
            let body_inertia = BodyInertia::from_com(b.mass, &b.com, &inertia);
            links.push(Link {
                parent: b.parent,
                kind: b.kind,
                s,
                inertia: body_inertia,
                axis4: packed::v4(&b.axis),
                rot4: [
                    packed::columns(&rot0.transpose()),
                    packed::columns(&(k * rot0.transpose())),
                    packed::columns(&(k * k * rot0.transpose())),
                ],
                axis_in_parent4: packed::v4(&(rot0 * b.axis)),
                pos04: packed::v4(t),
                inertia4: PInertia::new(&body_inertia),
            });
        }
        Ok(TreeModel {
            joint_names: bodies.iter().map(|b| b.joint.clone()).collect(),
            damping: bodies.iter().map(|b| b.damping).collect(),
            armature: bodies.iter().map(|b| b.armature).collect(),
            bodies,
            links,
            gravity: Vector3::new(0.0, 0.0, -GRAVITY),
            id: NEXT_MODEL_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
        })
    }

    /// Builds the tree of a [`UrdfModel`] (any parent structure, not only a serial chain),
    /// with per-joint `armature` (one entry per body, or empty for none). Gravity is
    /// [`GRAVITY`] along -z.
    pub fn from_urdf_model(chain: &UrdfModel, armature: &[f64]) -> Result<Self> {
        let n = chain.bodies.len();
        if !armature.is_empty() && armature.len() != n {
            return Err(model_err(format!(
                "armature has {} entries but the model has {n} joints",
                armature.len()
            )));
        }
        Self::new(
            chain
                .bodies
                .iter()
                .enumerate()
                .map(|(i, b)| Body {
                    armature: armature.get(i).copied().unwrap_or(b.armature),
                    ..b.clone()
                })
                .collect(),
        )
    }

    /// The same model with gravity `g` (the world-frame acceleration of free fall, e.g.
    /// `(0, 0, -9.81)`).
    pub fn with_gravity(mut self, g: Vector3<f64>) -> Self {
        self.gravity = g;
        self
    }

    /// Gravity acceleration in the world frame.
    pub fn gravity_vector(&self) -> Vector3<f64> {
        self.gravity
    }

    /// Number of joints (= bodies).
    pub fn dof(&self) -> usize {
        self.links.len()
    }

    /// The body descriptors (axes normalised).
    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }

    /// Parent of body `i` (`None`: the world).
    pub fn parent(&self, i: usize) -> Option<usize> {
        self.links[i].parent
    }

    /// Joint names in the order of the state vector.
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// Viscous damping of each joint (the diagonal of D).
    pub fn damping(&self) -> &[f64] {
        &self.damping
    }

    /// Armature of each joint (added to H's diagonal).
    pub fn armature(&self) -> &[f64] {
        &self.armature
    }

    /// A workspace sized for this model.
    pub fn make_data(&self) -> TreeData {
        TreeData::new(self)
    }
}

impl TreeData {
    /// Allocates every per-body buffer for `model`.
    pub fn new(model: &TreeModel) -> Self {
        let n = model.dof();
        TreeData {
            xup: vec![Xform::identity(); n],
            xup_q: vec![0.0; n],
            xup_model: 0,
            xup_unpacked: false,
            pxup: vec![PXform::IDENTITY; n],
            pw: vec![(packed::ZERO, packed::ZERO); n],
            pu: vec![(packed::ZERO, packed::ZERO); n],
            pa: vec![(packed::ZERO, packed::ZERO); n],
            pf: vec![(packed::ZERO, packed::ZERO); n],
            world_rot: vec![Matrix3::identity(); n],
            world_pos: vec![Vector3::zeros(); n],
            v: vec![Vector6::zeros(); n],
            sdot: vec![Vector6::zeros(); n],
            ic: vec![BodyInertia::zero(); n],
            bc: vec![Matrix6::zeros(); n],
        }
    }

    /// Number of bodies the workspace is sized for.
    pub fn dof(&self) -> usize {
        self.xup.len()
    }

    /// World orientation of body `i`'s frame at the `q` of the last [`forward_kinematics`].
    pub(crate) fn body_rotation(&self, i: usize) -> &Matrix3<f64> {
        &self.world_rot[i]
    }

    /// World position of body `i`'s frame origin at the `q` of the last
    /// [`forward_kinematics`].
    pub(crate) fn body_position(&self, i: usize) -> &Vector3<f64> {
        &self.world_pos[i]
    }

    /// World pose of body `i`'s frame at the `q` of the last [`forward_kinematics`].
    pub fn body_pose(&self, i: usize) -> Isometry3<f64> {
        let rot = nalgebra::Rotation3::from_matrix_unchecked(self.world_rot[i]);
        Isometry3::from_parts(
            Translation3::from(self.world_pos[i]),
            UnitQuaternion::from_rotation_matrix(&rot),
        )
    }
}

fn check_sizes(model: &TreeModel, data: &TreeData, vectors: &[(&str, usize)]) {
    let n = model.dof();
    assert_eq!(
        data.dof(),
        n,
        "TreeData was made for {} bodies, the model has {n}",
        data.dof()
    );
    for (what, len) in vectors {
        assert_eq!(
            *len, n,
            "{what} has {len} entries but the model has {n} joints"
        );
    }
}

fn check_matrix(model: &TreeModel, what: &str, m: &DMatrix<f64>) {
    let n = model.dof();
    assert!(
        m.nrows() == n && m.ncols() == n,
        "{what} is {} x {} but the model has {n} joints",
        m.nrows(),
        m.ncols()
    );
}

#[cfg(test)]
mod tests;
