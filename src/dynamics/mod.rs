//! Nominal rigid-body dynamics of the arm, the model the controllers know:
//!
//! `H(q) qdd + C(q, qd) qd + G(q) + D qd = tau`
//!
//! Two implementations: [`TwoLink`], the closed form of the paper's 2-link arm (errata
//! corrected), and [`SerialChain`], a general serial chain from any URDF (CRBA for H,
//! RNEA for the bias, and a Christoffel-consistent Coriolis matrix).

mod chain;
pub mod spatial;
pub mod tree;
mod two_link;
pub mod urdf;

pub use chain::SerialChain;
pub use tree::{TreeBody, TreeData, TreeModel};
pub use two_link::{TwoLink, TwoLinkParams};
pub use urdf::{ChainModel, JointKind};

use nalgebra::{DMatrix, DVector};

use crate::error::Result;
use crate::validate::{vector, Kind, Sign};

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

/// Checks a user-supplied state against the arm: lengths and finiteness.
pub fn check_state(dyns: &dyn Dynamics, q: &[f64], qd: &[f64]) -> Result<()> {
    vector("q", q, Some(dyns.dof()), Sign::Any, Kind::State)?;
    vector("qd", qd, Some(dyns.dof()), Sign::Any, Kind::State)
}
