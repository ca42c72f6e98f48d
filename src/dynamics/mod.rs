//! Nominal rigid-body dynamics of the arm, the model the controllers know:
//!
//! `H(q) qdd + C(q, qd) qd + G(q) + D qd = tau`
//!
//! Three implementations: [`TwoLink`], the closed form of the paper's 2-link arm (errata
//! corrected); [`TreeModel`], any kinematic tree of revolute and prismatic joints in O(n)
//! body-local recursions (CRBA, RNEA, the passivity-based model torque), the default nominal
//! model; and `SerialChain`, a world-frame serial chain kept as an independent reference
//! for tests (built for the crate's own tests, or with the `test-reference` feature; not part
//! of the API). The controllers call the allocation-free `*_into` methods with a
//! [`Workspace`] of their own.

#[cfg(any(test, feature = "test-reference"))]
mod chain;
pub mod pairing;
pub mod reduce;
pub mod spatial;
pub mod tree;
mod tree_dynamics;
mod two_link;
pub mod urdf;
pub(crate) mod wide;

/// Which copy of the tree's per-step recursions this process runs: `"avx2"` or
/// `"baseline"` (both give the same bits; docs/speed.md).
pub fn simd_copy() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    if wide::avx2() {
        return "avx2";
    }
    "baseline"
}

#[cfg(any(test, feature = "test-reference"))]
#[doc(hidden)]
pub use chain::SerialChain;
pub use tree::{Body, TreeData, TreeModel};
pub use two_link::{TwoLink, TwoLinkParams};
pub use urdf::{JointKind, Mimic, UrdfModel};

use nalgebra::{DMatrix, DVector};

use crate::util::error::Result;
use crate::util::validate::{vector, Kind, Sign};

/// Standard gravity [m/s^2]; gravity acts along -z of the world.
pub const GRAVITY: f64 = 9.81;

/// The nominal dynamics `H(q) qdd + C(q, qd) qd + G(q) + D qd = tau`.
///
/// Implementations hold parameters only; every method is a pure function of the state.
/// Vectors are sized at run time: [`Dynamics::dof`] entries.
pub trait Dynamics: Send + Sync {
    /// Number of joints.
    fn dof(&self) -> usize;
    /// Joint names, in the order of the state vector.
    fn joint_names(&self) -> Vec<String>;
    /// Joint-space inertia matrix H(q), symmetric positive definite.
    fn mass_matrix(&self, q: &DVector<f64>) -> DMatrix<f64>;
    /// Coriolis matrix C(q, qd), chosen so that `H_dot - 2 C` is skew-symmetric.
    fn coriolis_matrix(&self, q: &DVector<f64>, qd: &DVector<f64>) -> DMatrix<f64>;
    /// Gravity torques G(q).
    fn gravity(&self, q: &DVector<f64>) -> DVector<f64>;
    /// Viscous joint damping D (diagonal).
    fn damping(&self) -> DMatrix<f64>;
    /// `C(q, qd) qd + G(q)`, the torque at zero acceleration without damping
    /// (MuJoCo's `qfrc_bias`).
    fn bias(&self, q: &DVector<f64>, qd: &DVector<f64>) -> DVector<f64> {
        self.coriolis_matrix(q, qd) * qd + self.gravity(q)
    }
    /// `s^T H(q) s` (twice the kinetic energy of velocity `s`).
    fn inertia_form(&self, q: &DVector<f64>, s: &DVector<f64>) -> f64 {
        s.dot(&(self.mass_matrix(q) * s))
    }
    /// A workspace for the allocation-free calls below, sized for this model.
    fn workspace(&self) -> Workspace {
        Workspace::new(self.dof(), None)
    }
    /// [`Dynamics::model_torque`] into `out`, through a workspace: implementations override
    /// it to allocate nothing (the default allocates).
    fn model_torque_into(&self, _ws: &mut Workspace, x: ModelTorqueArgs, out: &mut [f64]) {
        let d = |v: &[f64]| DVector::from_column_slice(v);
        let t = self.model_torque(&d(x.q), &d(x.qd), &d(x.v), &d(x.a));
        out.copy_from_slice(t.as_slice());
    }
    /// [`Dynamics::gravity`] into `out`, through a workspace.
    fn gravity_into(&self, _ws: &mut Workspace, q: &[f64], out: &mut [f64]) {
        out.copy_from_slice(self.gravity(&DVector::from_column_slice(q)).as_slice());
    }
    /// [`Dynamics::inertia_form`] through a workspace.
    fn inertia_form_into(&self, _ws: &mut Workspace, q: &[f64], s: &[f64]) -> f64 {
        self.inertia_form(
            &DVector::from_column_slice(q),
            &DVector::from_column_slice(s),
        )
    }
    /// `H(q) a + C(q, qd) v + G(q) + D qd`: the model torque of the robust and computed-torque
    /// laws (with `v = qd_r, a = qdd_r` for PDR, `v = qd, a = qdd_ref - Kd e_dot - Kp e` for
    /// computed torque). Implementations may fuse the terms for speed.
    fn model_torque(
        &self,
        q: &DVector<f64>,
        qd: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
    ) -> DVector<f64> {
        self.mass_matrix(q) * a
            + self.coriolis_matrix(q, qd) * v
            + self.gravity(q)
            + self.damping() * qd
    }
}

/// The arguments of the model torque `H(q) a + C(q, qd) v + G(q) + D qd`.
#[derive(Debug, Clone, Copy)]
pub struct ModelTorqueArgs<'a> {
    pub q: &'a [f64],
    pub qd: &'a [f64],
    pub v: &'a [f64],
    pub a: &'a [f64],
}

/// Scratch space of one user of a [`Dynamics`] (a controller): every buffer sized once, so
/// that the `*_into` calls allocate nothing. Parameters stay in the (shared, read-only)
/// model; this is the state of its algorithms.
#[derive(Debug, Clone)]
pub struct Workspace {
    pub(crate) tree: Option<TreeData>,
}

impl Workspace {
    pub(crate) fn new(_n: usize, tree: Option<TreeData>) -> Self {
        Workspace { tree }
    }
}

/// Checks a user-supplied state against the arm: lengths and finiteness.
pub fn check_state(dyns: &dyn Dynamics, q: &[f64], qd: &[f64]) -> Result<()> {
    vector("q", q, Some(dyns.dof()), Sign::Any, Kind::State)?;
    vector("qd", qd, Some(dyns.dof()), Sign::Any, Kind::State)
}
