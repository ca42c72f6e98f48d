//! Nominal rigid-body dynamics of the arm, the model the controllers know:
//!
//! `H(q) qdd + C(q, qd) qd + G(q) + D qd = tau`
//!
//! Three implementations of [`Dynamics`]: [`TwoLink`], the closed form of the paper's 2-link
//! arm (errata corrected); [`TreeModel`], any kinematic tree of revolute and prismatic joints
//! in O(n) body-local recursions (CRBA, RNEA, the passivity-based model torque), the default
//! nominal model; and `SerialChain`, a world-frame serial chain kept as an independent
//! reference for tests (built for the crate's own tests, or with the `test-reference` feature;
//! not part of the API). [`Nominal`] is the one type of the controllers' model: the two
//! nominal kinds, one enum match per call. The controllers call the allocation-free `*_into`
//! methods with a [`NominalData`] of their own.

#[cfg(any(test, feature = "test-reference"))]
mod chain;
mod nominal;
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
pub use nominal::{Nominal, NominalData};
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
/// Implementations hold parameters only; the state of their algorithms lives in a
/// [`Dynamics::Data`] made by [`Dynamics::make_data`], one per user (a controller), so that
/// the calls allocate nothing. Every quantity is one required method writing into a slice or
/// matrix sized by the caller ([`Dynamics::dof`] entries, n x n matrices, every entry
/// overwritten); the allocating forms below (`mass_matrix`, `gravity`, ...) are written once,
/// on top of those, for tests and the few places off the control loop that want a matrix.
pub trait Dynamics: Send + Sync {
    /// Scratch space of the model's algorithms (`()` for a closed form).
    type Data: Clone + Send + std::fmt::Debug;
    /// Scratch space for the calls below, sized for this model.
    fn make_data(&self) -> Self::Data;
    /// Number of joints.
    fn dof(&self) -> usize;
    /// Joint names, in the order of the state vector.
    fn joint_names(&self) -> Vec<String>;
    /// The diagonal of the viscous joint damping D into `out`.
    fn damping_into(&self, out: &mut [f64]);
    /// Joint-space inertia matrix H(q), symmetric positive definite, into `h` (n x n).
    fn mass_matrix_into(&self, data: &mut Self::Data, q: &[f64], h: &mut DMatrix<f64>);
    /// Coriolis matrix C(q, qd), chosen so that `H_dot - 2 C` is skew-symmetric, into `c`.
    fn coriolis_matrix_into(
        &self,
        data: &mut Self::Data,
        q: &[f64],
        qd: &[f64],
        c: &mut DMatrix<f64>,
    );
    /// Gravity torques G(q) into `out`.
    fn gravity_into(&self, data: &mut Self::Data, q: &[f64], out: &mut [f64]);
    /// `C(q, qd) qd + G(q)`, the torque at zero acceleration without damping
    /// (MuJoCo's `qfrc_bias`), into `out`.
    fn bias_into(&self, data: &mut Self::Data, q: &[f64], qd: &[f64], out: &mut [f64]);
    /// `s^T H(q) s` (twice the kinetic energy of velocity `s`).
    fn inertia_form_into(&self, data: &mut Self::Data, q: &[f64], s: &[f64]) -> f64;
    /// `H(q) a + C(q, qd) v + G(q) + D qd` into `out`: the model torque of the robust and
    /// computed-torque laws (with `v = qd_r, a = qdd_r` for PDR, `v = qd, a = qdd_ref - Kd
    /// e_dot - Kp e` for computed torque). Implementations may fuse the terms for speed.
    fn model_torque_into(&self, data: &mut Self::Data, x: ModelTorqueArgs, out: &mut [f64]);

    /// H(q) as a new matrix.
    fn mass_matrix(&self, q: &DVector<f64>) -> DMatrix<f64> {
        let n = self.dof();
        let mut h = DMatrix::zeros(n, n);
        self.mass_matrix_into(&mut self.make_data(), q.as_slice(), &mut h);
        h
    }
    /// C(q, qd) as a new matrix.
    fn coriolis_matrix(&self, q: &DVector<f64>, qd: &DVector<f64>) -> DMatrix<f64> {
        let n = self.dof();
        let mut c = DMatrix::zeros(n, n);
        let d = &mut self.make_data();
        self.coriolis_matrix_into(d, q.as_slice(), qd.as_slice(), &mut c);
        c
    }
    /// G(q) as a new vector.
    fn gravity(&self, q: &DVector<f64>) -> DVector<f64> {
        let mut g = DVector::zeros(self.dof());
        self.gravity_into(&mut self.make_data(), q.as_slice(), g.as_mut_slice());
        g
    }
    /// D as a new (diagonal) matrix.
    fn damping(&self) -> DMatrix<f64> {
        let mut d = DVector::zeros(self.dof());
        self.damping_into(d.as_mut_slice());
        DMatrix::from_diagonal(&d)
    }
    /// `C(q, qd) qd + G(q)` as a new vector.
    fn bias(&self, q: &DVector<f64>, qd: &DVector<f64>) -> DVector<f64> {
        let mut b = DVector::zeros(self.dof());
        let d = &mut self.make_data();
        self.bias_into(d, q.as_slice(), qd.as_slice(), b.as_mut_slice());
        b
    }
    /// `s^T H(q) s` through a fresh [`Dynamics::Data`].
    fn inertia_form(&self, q: &DVector<f64>, s: &DVector<f64>) -> f64 {
        self.inertia_form_into(&mut self.make_data(), q.as_slice(), s.as_slice())
    }
    /// `H(q) a + C(q, qd) v + G(q) + D qd` as a new vector.
    fn model_torque(
        &self,
        q: &DVector<f64>,
        qd: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
    ) -> DVector<f64> {
        let mut out = DVector::zeros(self.dof());
        let x = ModelTorqueArgs {
            q: q.as_slice(),
            qd: qd.as_slice(),
            v: v.as_slice(),
            a: a.as_slice(),
        };
        self.model_torque_into(&mut self.make_data(), x, out.as_mut_slice());
        out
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

/// Checks a user-supplied state against the arm: lengths and finiteness.
pub(crate) fn check_state<D: Dynamics + ?Sized>(dyns: &D, q: &[f64], qd: &[f64]) -> Result<()> {
    vector("q", q, Some(dyns.dof()), Sign::Any, Kind::State)?;
    vector("qd", qd, Some(dyns.dof()), Sign::Any, Kind::State)
}
