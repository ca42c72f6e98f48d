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
//! pose in the parent body frame (the convention of [`ChainModel`] and of MuJoCo's bodies
//! with the joint at the body origin). In body coordinates the motion subspace `S_i` is the
//! constant `(axis_i, 0)` (revolute) or `(0, axis_i)` (prismatic). Spatial vectors are
//! Plücker coordinates with the angular part first, as in [`crate::dynamics::spatial`].
//!
//! # Coriolis matrix
//!
//! [`coriolis_matrix`] returns the Christoffel-consistent factorization: with `J_k` the
//! Jacobian of body `k`, `v_k` its velocity and `I_k` its inertia,
//!
//! `C = sum_k J_k^T (I_k J_dot_k + B_k J_k)`,
//! `B_k = 1/2 (v_k x* I_k - I_k v_k x + (I_k v_k) xbar)`,
//!
//! where `(f xbar) m = m x* f`. This is the factorization of [`crate::dynamics::SerialChain`]
//! and Pinocchio's `computeCoriolisMatrix`; its entries are the Christoffel symbols of the
//! first kind of `H`, `C_ij = sum_k 1/2 (dH_ij/dq_k + dH_ik/dq_j - dH_jk/dq_i) qd_k`, so
//! `H_dot - 2 C` is skew-symmetric and `C qd + G` is the bias. Armature is constant and
//! contributes nothing to `C`.
//!
//! # Passivity-based recursion
//!
//! [`passivity_rnea`] evaluates `H(q) a + C(q, qd) v + G(q)` with the same `C` in one O(n)
//! forward/backward pass (after Niemeyer and Slotine 1991), by carrying three velocities:
//! the body velocity `w_i` from `qd`, the reference velocity `u_i` from `v` and the
//! reference acceleration `alpha_i` from `a`:
//!
//! ```text
//! w_i     = X_i w_lambda     + S_i qd_i
//! u_i     = X_i u_lambda     + S_i v_i
//! alpha_i = X_i alpha_lambda + S_i a_i + w_i x (S_i v_i)        (alpha_world = -g)
//! f_i     = I_i alpha_i + 1/2 (w_i x* I_i u_i - I_i (w_i x u_i) + u_i x* I_i w_i)
//! tau_i   = S_i^T f_i + armature_i a_i,   f_lambda += X_i^T f_i
//! ```
//!
//! Since `J_k v = u_k`, `J_k a + J_dot_k v = alpha_k` (plus gravity) and
//! `B_k u_k = 1/2 (...)` above, this is exactly `sum_k J_k^T (I_k (J_k a + J_dot_k v) + B_k
//! J_k v)` plus gravity. With `v = qd` the bracket reduces to `w x* I w` and the recursion is
//! the classical RNEA.
//!
//! # Example
//!
//! ```
//! use cobot_track::dynamics::tree::{crba, passivity_rnea};
//! use cobot_track::dynamics::{JointKind, TreeBody, TreeModel};
//! use nalgebra::{DMatrix, Isometry3, Matrix3, Vector3};
//!
//! let link = |parent, kind| TreeBody {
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

mod local;
mod packed;

use nalgebra::{
    DMatrix, Isometry3, Matrix3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6,
};

use self::local::{cross_mm, join, BodyInertia, Xform};
use self::packed::{PInertia, PXform, R6, S6, V4};
use super::spatial::{cross_force, cross_force_bar, cross_motion, skew};
use super::urdf::{check_inertia, ChainModel, JointKind};
use super::wide::{multiversion, Lanes};
use super::GRAVITY;
use crate::error::{Error, Result};

/// Plain description of one moving body of a tree and its joint (parameters only).
#[derive(Debug, Clone, PartialEq)]
pub struct TreeBody {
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
    bodies: Vec<TreeBody>,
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
    pub fn new(mut bodies: Vec<TreeBody>) -> Result<Self> {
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
            check_inertia(&what, &b.inertia).map_err(model_err)?;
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

    /// Builds the tree of a [`ChainModel`] (any parent structure, not only a serial chain),
    /// with per-joint `armature` (one entry per body, or empty for none). Gravity is
    /// [`GRAVITY`] along -z.
    pub fn from_chain_model(chain: &ChainModel, armature: &[f64]) -> Result<Self> {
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
                .map(|(i, b)| TreeBody {
                    armature: armature.get(i).copied().unwrap_or(b.armature),
                    ..super::urdf::body_to_tree(b)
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
    pub fn bodies(&self) -> &[TreeBody] {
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
    pub fn body_rotation(&self, i: usize) -> &Matrix3<f64> {
        &self.world_rot[i]
    }

    /// World position of body `i`'s frame origin at the `q` of the last
    /// [`forward_kinematics`].
    pub fn body_position(&self, i: usize) -> &Vector3<f64> {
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

/// Parent-to-body transform of `link` at joint position `qi`, packed.
#[inline(always)]
fn joint_xform<L: Lanes>(link: &Link, qi: f64) -> PXform {
    let pos0 = L::ld(&link.pos04);
    match link.kind {
        JointKind::Revolute => {
            // E = (R0 Rot(axis, q))^T = Rot(axis, q)^T R0^T, Rodrigues' formula transposed:
            // R0^T - sin(q) K R0^T + (1 - cos(q)) K^2 R0^T, column by column.
            let (s, c) = qi.sin_cos();
            let (s, c1) = (L::splat(s), L::splat(1.0 - c));
            let [r0, k1, k2] = &link.rot4;
            let col = |j: usize| {
                L::ld(&r0[j])
                    .sub(L::ld(&k1[j]).mul(s))
                    .add(L::ld(&k2[j]).mul(c1))
            };
            PXform::from_columns([col(0), col(1), col(2)], pos0)
        }
        JointKind::Prismatic => PXform::from_columns(
            packed::ld3(&link.rot4[0]),
            pos0.add(L::ld(&link.axis_in_parent4).mul(L::splat(qi))),
        ),
    }
}

/// Parent-to-body transforms at `q`, unless the workspace already holds this model's at the
/// same `q` (compared bit for bit).
fn update_xforms(model: &TreeModel, data: &mut TreeData, q: &[f64]) {
    update_packed_xforms(model, data, q);
    if !data.xup_unpacked {
        for (x, p) in data.xup.iter_mut().zip(&data.pxup) {
            *x = p.unpacked();
        }
        data.xup_unpacked = true;
    }
}

/// The packed transforms at `q` alone (the per-step recursions use no others).
fn update_packed_xforms(model: &TreeModel, data: &mut TreeData, q: &[f64]) {
    if stale_xforms(model, data, q) {
        joint_xforms(model, data, q);
    }
}

/// Whether the workspace's packed transforms are not this model's at `q` (compared bit for
/// bit); if so, records `q` and the model as theirs: the caller computes them next.
#[inline(always)]
fn stale_xforms(model: &TreeModel, data: &mut TreeData, q: &[f64]) -> bool {
    let same_q = data
        .xup_q
        .iter()
        .zip(q)
        .all(|(a, b)| a.to_bits() == b.to_bits());
    if data.xup_model == model.id && same_q {
        return false;
    }
    data.xup_q.copy_from_slice(q);
    data.xup_model = model.id;
    data.xup_unpacked = false;
    true
}

multiversion! {
    /// Every parent-to-body transform at `q`.
    fn joint_xforms / joint_xforms_baseline(model: &TreeModel, data: &mut TreeData, q: &[f64]) {
        let pxup = &mut data.pxup[..model.links.len()];
        for ((x, link), &qi) in pxup.iter_mut().zip(&model.links).zip(q) {
            *x = joint_xform::<L>(link, qi);
        }
    }
}

/// Body poses at `q`: afterwards [`TreeData::body_pose`] (and `body_rotation`,
/// `body_position`) give each body frame in the world.
///
/// # Panics
/// If `q` or `data` is not sized for the model (also true of every function below).
pub fn forward_kinematics(model: &TreeModel, data: &mut TreeData, q: &[f64]) {
    check_sizes(model, data, &[("q", q.len())]);
    update_xforms(model, data, q);
    for (i, link) in model.links.iter().enumerate() {
        let x = &data.xup[i];
        let r_local = x.e.transpose();
        let (rot, pos) = match link.parent {
            Some(p) => (
                data.world_rot[p] * r_local,
                data.world_pos[p] + data.world_rot[p] * x.r,
            ),
            None => (r_local, x.r),
        };
        data.world_rot[i] = rot;
        data.world_pos[i] = pos;
    }
}

/// Newton-Euler pass shared by [`rnea`], [`bias`] and [`gravity`]; a `None` rate is zero.
fn rnea_impl(
    model: &TreeModel,
    data: &mut TreeData,
    q: &[f64],
    qd: Option<&[f64]>,
    qdd: Option<&[f64]>,
    tau: &mut [f64],
) {
    update_packed_xforms(model, data, q);
    rnea_pass(model, data, qd, qdd, tau);
}

multiversion! {
    /// The two recursions of [`rnea_impl`] on the packed transforms already at `q`.
    fn rnea_pass / rnea_pass_baseline(
        model: &TreeModel,
        data: &mut TreeData,
        qd: Option<&[f64]>,
        qdd: Option<&[f64]>,
        tau: &mut [f64],
    ) {
        use packed::{add6, cross_mf, cross_mm, ld6, st6, ZERO};
        let n = model.links.len();
        let (pxup, pw, pa, pf) = (
            &data.pxup[..n],
            &mut data.pw[..n],
            &mut data.pa[..n],
            &mut data.pf[..n],
        );
        let root_a: S6 = (ZERO, packed::v4(&-model.gravity));
        for (i, link) in model.links.iter().enumerate() {
            let x = &pxup[i];
            let qdi = qd.map_or(0.0, |v| v[i]);
            let qddi = qdd.map_or(0.0, |v| v[i]);
            let (vp, ap): (R6<L>, R6<L>) = match link.parent {
                Some(p) => (x.motion(&pw[p]), x.motion(&pa[p])),
                None => ((L::zero(), L::zero()), x.motion(&root_a)),
            };
            let vj = link.joint4(qdi);
            let v = add6(vp, vj);
            let a = add6(add6(ap, link.joint4(qddi)), cross_mm(v, vj));
            let iner = &link.inertia4;
            pf[i] = st6(add6(iner.apply(a), cross_mf(v, iner.apply(v))));
            pw[i] = st6(v);
            pa[i] = st6(a);
        }
        for i in (0..n).rev() {
            let link = &model.links[i];
            let qddi = qdd.map_or(0.0, |v| v[i]);
            let f = pf[i];
            tau[i] = link.transmitted4(ld6::<L>(&f)) + model.armature[i] * qddi;
            if let Some(p) = link.parent {
                pf[p] = st6(add6(ld6::<L>(&pf[p]), pxup[i].force_in_parent(&f)));
            }
        }
    }
}

/// Inverse dynamics: `tau = H(q) qdd + C(q, qd) qd + G(q)`, armature included in `H qdd`,
/// damping not included (add [`damping_torque`] for the full joint torque).
pub fn rnea(
    model: &TreeModel,
    data: &mut TreeData,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    tau: &mut [f64],
) {
    check_sizes(
        model,
        data,
        &[
            ("q", q.len()),
            ("qd", qd.len()),
            ("qdd", qdd.len()),
            ("tau", tau.len()),
        ],
    );
    rnea_impl(model, data, q, Some(qd), Some(qdd), tau);
}

/// `C(q, qd) qd + G(q)`, the torque at zero acceleration without damping (MuJoCo's
/// `qfrc_bias`).
pub fn bias(model: &TreeModel, data: &mut TreeData, q: &[f64], qd: &[f64], out: &mut [f64]) {
    check_sizes(
        model,
        data,
        &[("q", q.len()), ("qd", qd.len()), ("out", out.len())],
    );
    rnea_impl(model, data, q, Some(qd), None, out);
}

/// Gravity torques `G(q)`.
pub fn gravity(model: &TreeModel, data: &mut TreeData, q: &[f64], out: &mut [f64]) {
    check_sizes(model, data, &[("q", q.len()), ("out", out.len())]);
    rnea_impl(model, data, q, None, None, out);
}

/// Viscous damping torques `D qd`.
pub fn damping_torque(model: &TreeModel, qd: &[f64], out: &mut [f64]) {
    let n = model.dof();
    assert!(
        qd.len() == n && out.len() == n,
        "qd and out must have {n} entries"
    );
    for i in 0..n {
        out[i] = model.damping[i] * qd[i];
    }
}

/// Composite inertias of every subtree, in the subtree root's frame, into `data.ic`.
fn composite_inertias(model: &TreeModel, data: &mut TreeData) {
    for (i, link) in model.links.iter().enumerate() {
        data.ic[i] = link.inertia;
    }
    for i in (0..model.dof()).rev() {
        if let Some(p) = model.links[i].parent {
            let moved = data.ic[i].in_parent(&data.xup[i]);
            data.ic[p].add(&moved);
        }
    }
}

/// Joint-space inertia matrix `H(q)` (composite-rigid-body algorithm), armature on the
/// diagonal, written into `h` (n x n; every entry is overwritten, the result is exactly
/// symmetric).
pub fn crba(model: &TreeModel, data: &mut TreeData, q: &[f64], h: &mut DMatrix<f64>) {
    check_sizes(model, data, &[("q", q.len())]);
    check_matrix(model, "H", h);
    update_xforms(model, data, q);
    composite_inertias(model, data);
    h.fill(0.0);
    for i in 0..model.dof() {
        let link = &model.links[i];
        let mut f = data.ic[i].apply(&link.s);
        h[(i, i)] = link.s.dot(&f) + model.armature[i];
        let mut j = i;
        while let Some(p) = model.links[j].parent {
            f = data.xup[j].force_in_parent(&f);
            j = p;
            let hij = model.links[j].s.dot(&f);
            h[(i, j)] = hij;
            h[(j, i)] = hij;
        }
    }
}

/// The Christoffel-consistent Coriolis matrix `C(q, qd)` (see the module documentation),
/// written into `c` (n x n, every entry overwritten). `C qd = bias - G` and `H_dot - 2 C` is
/// skew-symmetric. Cost O(n d) for tree depth d, plus the n x n fill.
pub fn coriolis_matrix(
    model: &TreeModel,
    data: &mut TreeData,
    q: &[f64],
    qd: &[f64],
    c: &mut DMatrix<f64>,
) {
    check_sizes(model, data, &[("q", q.len()), ("qd", qd.len())]);
    check_matrix(model, "C", c);
    update_xforms(model, data, q);
    for (i, link) in model.links.iter().enumerate() {
        let vp = match link.parent {
            Some(p) => data.xup[i].motion(&data.v[p]),
            None => Vector6::zeros(),
        };
        let v = vp + link.s * qd[i];
        data.v[i] = v;
        data.sdot[i] = cross_mm(&v, &link.s);
        let im = link.inertia.matrix();
        let h = link.inertia.apply(&v);
        data.bc[i] = (cross_force(&v) * im - im * cross_motion(&v) + cross_force_bar(&h)) * 0.5;
    }
    composite_inertias(model, data);
    for i in (0..model.dof()).rev() {
        if let Some(p) = model.links[i].parent {
            let x = data.xup[i].matrix();
            let moved = x.transpose() * data.bc[i] * x;
            data.bc[p] += moved;
        }
    }
    c.fill(0.0);
    for i in 0..model.dof() {
        let s = &model.links[i].s;
        // Column i (rows: i and its ancestors): S_a^T (Ic_i S_dot_i + Bc_i S_i).
        let mut col = data.ic[i].apply(&data.sdot[i]) + data.bc[i] * s;
        // Row i (columns: strict ancestors j): (Ic_i S_i) . S_dot_j + (Bc_i^T S_i) . S_j.
        let mut g1 = data.ic[i].apply(s);
        let mut g2 = data.bc[i].tr_mul(s);
        c[(i, i)] = s.dot(&col);
        let mut j = i;
        while let Some(p) = model.links[j].parent {
            let x = &data.xup[j];
            col = x.force_in_parent(&col);
            g1 = x.force_in_parent(&g1);
            g2 = x.force_in_parent(&g2);
            j = p;
            let sj = &model.links[j].s;
            c[(j, i)] = sj.dot(&col);
            c[(i, j)] = g1.dot(&data.sdot[j]) + g2.dot(sj);
        }
    }
}

/// `H(q) a + C(q, qd) v + G(q)` in one O(n) pass without forming H or C (the passivity-based
/// recursion of the module documentation); armature included in `H a`, damping not.
/// Equals `crba(q) a + coriolis_matrix(q, qd) v + G(q)` to rounding; with `v = qd` and
/// `a = qdd` it equals [`rnea`].
#[allow(clippy::too_many_arguments)]
pub fn passivity_rnea(
    model: &TreeModel,
    data: &mut TreeData,
    q: &[f64],
    qd: &[f64],
    v: &[f64],
    a: &[f64],
    tau: &mut [f64],
) {
    passivity_checked(model, data, q, qd, v, a, tau, false);
}

/// The model torque of the robust and computed-torque laws:
/// `H(q) a + C(q, qd) v + G(q) + D qd` ([`passivity_rnea`] with the damping added in the same
/// pass).
#[allow(clippy::too_many_arguments)]
pub fn model_torque(
    model: &TreeModel,
    data: &mut TreeData,
    q: &[f64],
    qd: &[f64],
    v: &[f64],
    a: &[f64],
    tau: &mut [f64],
) {
    passivity_checked(model, data, q, qd, v, a, tau, true);
}

/// [`passivity_pass`] after the size checks, computing the transforms in the same pass
/// unless the workspace holds them at `q`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn passivity_checked(
    model: &TreeModel,
    data: &mut TreeData,
    q: &[f64],
    qd: &[f64],
    v: &[f64],
    a: &[f64],
    tau: &mut [f64],
    damping: bool,
) {
    let n = model.dof();
    if data.dof() != n || q.len() != n || qd.len() != n || v.len() != n || a.len() != n {
        size_mismatch(model, data, &[q, qd, v, a]);
    }
    if tau.len() != n {
        size_mismatch(model, data, &[tau]);
    }
    let fresh = stale_xforms(model, data, q);
    passivity_pass(model, data, fresh.then_some(q), qd, v, a, tau, damping);
}

/// The panic of [`check_sizes`] for the vectors of a fused check that failed.
#[cold]
#[inline(never)]
fn size_mismatch(model: &TreeModel, data: &TreeData, vectors: &[&[f64]]) -> ! {
    const NAMES: [&str; 4] = ["q", "qd", "v", "a"];
    let named: Vec<(&str, usize)> = if vectors.len() == 1 {
        vec![("tau", vectors[0].len())]
    } else {
        NAMES
            .iter()
            .zip(vectors)
            .map(|(k, v)| (*k, v.len()))
            .collect()
    };
    check_sizes(model, data, &named);
    unreachable!("a size check failed without naming the vector")
}

multiversion! {
    /// The two recursions of [`passivity_rnea`] (and, with `damping`, of [`model_torque`]),
    /// on the transforms already at `q` or, given `q`, on transforms computed first.
    #[allow(clippy::too_many_arguments)]
    fn passivity_pass / passivity_pass_baseline(
        model: &TreeModel,
        data: &mut TreeData,
        q: Option<&[f64]>,
        qd: &[f64],
        v: &[f64],
        a: &[f64],
        tau: &mut [f64],
        damping: bool,
    ) {
        use packed::{add6, cross, cross_mf, cross_mm, ld6, scale6, st6, sub6, ZERO};
        let n = model.links.len();
        let (qd, v, a, tau) = (&qd[..n], &v[..n], &a[..n], &mut tau[..n]);
        let (armature, damp) = (&model.armature[..n], &model.damping[..n]);
        if let Some(q) = q {
            for ((x, link), &qi) in data.pxup[..n].iter_mut().zip(&model.links).zip(q) {
                *x = joint_xform::<L>(link, qi);
            }
        }
        let (pxup, pw, pu, pa, pf) = (
            &data.pxup[..n],
            &mut data.pw[..n],
            &mut data.pu[..n],
            &mut data.pa[..n],
            &mut data.pf[..n],
        );
        let root_a: S6 = (ZERO, packed::v4(&-model.gravity));
        let half = L::splat(0.5);
        for (i, link) in model.links.iter().enumerate() {
            let x = &pxup[i];
            let (wp, up, ap): (R6<L>, R6<L>, R6<L>) = match link.parent {
                Some(p) => (x.motion(&pw[p]), x.motion(&pu[p]), x.motion(&pa[p])),
                None => (
                    (L::zero(), L::zero()),
                    (L::zero(), L::zero()),
                    x.motion(&root_a),
                ),
            };
            let (dw, du, da): (L, L, L) = (
                link.axis_times(qd[i]),
                link.axis_times(v[i]),
                link.axis_times(a[i]),
            );
            let (w, u) = (link.plus_joint4(wp, dw), link.plus_joint4(up, du));
            // (ap + S a) + w x (S v), with S x zero in one half.
            let alpha = match link.kind {
                JointKind::Revolute => (
                    ap.0.add(da).add(cross(w.0, du)),
                    ap.1.add(cross(w.1, du)),
                ),
                JointKind::Prismatic => (ap.0, ap.1.add(da).add(cross(w.0, du))),
            };
            let iner = &link.inertia4;
            let (iw, iu) = (iner.apply(w), iner.apply(u));
            // I alpha + 1/2 (w x* I u - I (w x u) + u x* I w), with the two I products merged.
            let coupling = add6(cross_mf(w, iu), cross_mf(u, iw));
            let arg = sub6(alpha, scale6(cross_mm(w, u), half));
            pf[i] = st6(add6(iner.apply(arg), scale6(coupling, half)));
            pw[i] = st6(w);
            pu[i] = st6(u);
            pa[i] = st6(alpha);
        }
        for i in (0..n).rev() {
            let link = &model.links[i];
            let f = pf[i];
            let t = link.transmitted4(ld6::<L>(&f)) + armature[i] * a[i];
            tau[i] = if damping { t + damp[i] * qd[i] } else { t };
            if let Some(p) = link.parent {
                pf[p] = st6(add6(ld6::<L>(&pf[p]), pxup[i].force_in_parent(&f)));
            }
        }
    }
}

/// `s^T H(q) s` without forming H: `sum_k u_k . (I_k u_k) + sum_i armature_i s_i^2` with
/// `u_k` the velocity of body k under joint rates `s` (twice the kinetic energy).
pub fn kinetic_form(model: &TreeModel, data: &mut TreeData, q: &[f64], s: &[f64]) -> f64 {
    check_sizes(model, data, &[("q", q.len()), ("s", s.len())]);
    update_packed_xforms(model, data, q);
    kinetic_pass(model, data, s)
}

multiversion! {
    /// The recursion of [`kinetic_form`] on the transforms already at `q`.
    fn kinetic_pass / kinetic_pass_baseline(model: &TreeModel, data: &mut TreeData, s: &[f64]) -> f64 {
        use packed::st6;
        let n = model.links.len();
        let (s, pxup, pu) = (&s[..n], &data.pxup[..n], &mut data.pu[..n]);
        let mut sum = 0.0;
        for (i, link) in model.links.iter().enumerate() {
            let up: R6<L> = match link.parent {
                Some(p) => pxup[i].motion(&pu[p]),
                None => (L::zero(), L::zero()),
            };
            let u = link.plus_joint4(up, link.axis_times(s[i]));
            let iu = link.inertia4.apply(u);
            sum += u.0.dot(iu.0) + u.1.dot(iu.1) + model.armature[i] * s[i] * s[i];
            pu[i] = st6(u);
        }
        sum
    }
}

#[cfg(test)]
mod tests;
