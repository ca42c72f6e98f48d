//! General serial chain from a URDF.
//!
//! All spatial quantities are expressed in the world frame at the world origin, which makes
//! every algorithm a plain sum: with `s_j` the world-frame screw of joint j and `v_k` the
//! spatial velocity of body k,
//!
//! - `H = sum_k J_k^T I_k J_k` (composite-rigid-body form),
//! - the bias is the recursive Newton-Euler pass with `a_0 = -g`,
//! - `C = sum_k J_k^T (I_k J_dot_k + B_k J_k)` with
//!   `B_k = 1/2 (v_k x* I_k - I_k v_k x + (I_k v_k) xbar)`, the Christoffel-consistent
//!   Coriolis matrix (Echeandia and Wensing 2021): `H_dot - 2 C` is skew-symmetric and
//!   `C qd` equals the velocity-product torques.
//!
//! Column j of `J_k` is `s_j` when joint j is an ancestor of (or is) body k's joint; its time
//! derivative is `v_j x s_j`.

use nalgebra::{
    DMatrix, DVector, Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6,
};

use super::spatial::{cross_force, cross_force_bar, cross_motion, inertia};
use super::urdf::{JointKind, UrdfModel};
use super::{Dynamics, ModelTorqueArgs, GRAVITY};
use crate::util::error::Result;
use std::path::Path;

/// Serial-chain nominal dynamics built from any URDF.
#[derive(Debug, Clone)]
pub struct SerialChain {
    model: UrdfModel,
    gravity: Vector3<f64>,
}

/// World-frame kinematics of the chain at one state (scratch, not parameters).
struct Kin {
    s: Vec<Vector6<f64>>,
    i: Vec<Matrix6<f64>>,
    v: Vec<Vector6<f64>>,
}

impl SerialChain {
    /// Builds the chain; gravity is `GRAVITY` along -z.
    pub fn new(model: UrdfModel) -> Self {
        SerialChain {
            model,
            gravity: Vector3::new(0.0, 0.0, -GRAVITY),
        }
    }

    /// Reads a URDF file.
    pub fn from_urdf(path: &Path) -> Result<Self> {
        Ok(Self::new(UrdfModel::from_urdf_file(path)?))
    }

    /// The parameters.
    pub fn model(&self) -> &UrdfModel {
        &self.model
    }

    fn kin(&self, q: &DVector<f64>, qd: Option<&DVector<f64>>) -> Kin {
        let n = self.model.dof();
        let mut pose: Vec<Isometry3<f64>> = Vec::with_capacity(n);
        let mut kin = Kin {
            s: Vec::with_capacity(n),
            i: Vec::with_capacity(n),
            v: Vec::with_capacity(n),
        };
        for (k, b) in self.model.bodies.iter().enumerate() {
            let parent = b
                .parent
                .map(|p| pose[p])
                .unwrap_or_else(Isometry3::identity);
            let joint = parent * b.origin;
            let axis = joint.rotation * b.axis;
            let s = match b.kind {
                JointKind::Revolute => {
                    let p = joint.translation.vector;
                    let lin = p.cross(&axis);
                    Vector6::new(axis.x, axis.y, axis.z, lin.x, lin.y, lin.z)
                }
                JointKind::Prismatic => Vector6::new(0.0, 0.0, 0.0, axis.x, axis.y, axis.z),
            };
            let motion = match b.kind {
                JointKind::Revolute => Isometry3::from_parts(
                    Translation3::identity(),
                    UnitQuaternion::from_scaled_axis(b.axis * q[k]),
                ),
                JointKind::Prismatic => Isometry3::from_parts(
                    Translation3::from(b.axis * q[k]),
                    UnitQuaternion::identity(),
                ),
            };
            let world = joint * motion;
            let r = world.rotation.to_rotation_matrix();
            let c = world.transform_point(&b.com.into()).coords;
            let ic = r.matrix() * b.inertia * r.matrix().transpose();
            kin.i.push(inertia(b.mass, &c, &ic));
            let vp = b.parent.map(|p| kin.v[p]).unwrap_or_else(Vector6::zeros);
            let qdk = qd.map(|v| v[k]).unwrap_or(0.0);
            kin.v.push(vp + s * qdk);
            kin.s.push(s);
            pose.push(world);
        }
        kin
    }

    /// Indices of the joints that move body k (its ancestors and itself).
    fn ancestors(&self, k: usize) -> Vec<usize> {
        let mut out = vec![k];
        let mut p = self.model.bodies[k].parent;
        while let Some(j) = p {
            out.push(j);
            p = self.model.bodies[j].parent;
        }
        out
    }

    fn base_accel(&self) -> Vector6<f64> {
        let g = -self.gravity;
        Vector6::new(0.0, 0.0, 0.0, g.x, g.y, g.z)
    }
}

impl SerialChain {
    fn h(&self, q: &DVector<f64>) -> DMatrix<f64> {
        let n = self.model.dof();
        let kin = self.kin(q, None);
        // Composite inertias: world-frame spatial inertias simply add up the subtree.
        let mut ic = kin.i.clone();
        for k in (0..n).rev() {
            if let Some(p) = self.model.bodies[k].parent {
                let child = ic[k];
                ic[p] += child;
            }
        }
        let mut h = DMatrix::zeros(n, n);
        for j in 0..n {
            let f = ic[j] * kin.s[j];
            for i in self.ancestors(j) {
                let v = kin.s[i].dot(&f);
                h[(i, j)] = v;
                h[(j, i)] = v;
            }
        }
        h
    }

    fn c(&self, q: &DVector<f64>, qd: &DVector<f64>) -> DMatrix<f64> {
        let n = self.model.dof();
        let kin = self.kin(q, Some(qd));
        let sdot: Vec<Vector6<f64>> = (0..n).map(|j| cross_motion(&kin.v[j]) * kin.s[j]).collect();
        let mut c = DMatrix::zeros(n, n);
        for k in 0..n {
            let ik = kin.i[k];
            let vk = kin.v[k];
            let b = 0.5
                * (cross_force(&vk) * ik - ik * cross_motion(&vk) + cross_force_bar(&(ik * vk)));
            let anc = self.ancestors(k);
            for &j in &anc {
                let col = ik * sdot[j] + b * kin.s[j];
                for &i in &anc {
                    c[(i, j)] += kin.s[i].dot(&col);
                }
            }
        }
        c
    }

    fn d(&self) -> DMatrix<f64> {
        DMatrix::from_diagonal(&DVector::from_iterator(
            self.model.dof(),
            self.model.bodies.iter().map(|b| b.damping),
        ))
    }

    fn b(&self, q: &DVector<f64>, qd: &DVector<f64>) -> DVector<f64> {
        let n = self.model.dof();
        let kin = self.kin(q, Some(qd));
        let mut a: Vec<Vector6<f64>> = Vec::with_capacity(n);
        let mut f: Vec<Vector6<f64>> = Vec::with_capacity(n);
        for k in 0..n {
            let ap = self.model.bodies[k]
                .parent
                .map(|p| a[p])
                .unwrap_or_else(|| self.base_accel());
            let ak = ap + cross_motion(&kin.v[k]) * kin.s[k] * qd[k];
            let h = kin.i[k] * kin.v[k];
            f.push(kin.i[k] * ak + cross_force(&kin.v[k]) * h);
            a.push(ak);
        }
        let mut tau = DVector::zeros(n);
        for k in (0..n).rev() {
            tau[k] = kin.s[k].dot(&f[k]);
            if let Some(p) = self.model.bodies[k].parent {
                let fk = f[k];
                f[p] += fk;
            }
        }
        tau
    }
}

/// The trait on the world-frame matrices above, each quantity the same expression as
/// before the trait had a data type (G is the bias at rest, the model torque and the inertia
/// form come from the matrices).
impl Dynamics for SerialChain {
    type Data = ();

    fn make_data(&self) {}

    fn dof(&self) -> usize {
        self.model.dof()
    }

    fn joint_names(&self) -> Vec<String> {
        self.model.bodies.iter().map(|b| b.joint.clone()).collect()
    }

    fn damping_into(&self, out: &mut [f64]) {
        for (o, b) in out.iter_mut().zip(&self.model.bodies) {
            *o = b.damping;
        }
    }

    fn mass_matrix_into(&self, _: &mut (), q: &[f64], h: &mut DMatrix<f64>) {
        h.copy_from(&self.h(&dv(q)));
    }

    fn coriolis_matrix_into(&self, _: &mut (), q: &[f64], qd: &[f64], c: &mut DMatrix<f64>) {
        c.copy_from(&self.c(&dv(q), &dv(qd)));
    }

    fn gravity_into(&self, _: &mut (), q: &[f64], out: &mut [f64]) {
        let g = self.b(&dv(q), &DVector::zeros(self.model.dof()));
        out.copy_from_slice(g.as_slice());
    }

    fn bias_into(&self, _: &mut (), q: &[f64], qd: &[f64], out: &mut [f64]) {
        out.copy_from_slice(self.b(&dv(q), &dv(qd)).as_slice());
    }

    fn inertia_form_into(&self, _: &mut (), q: &[f64], s: &[f64]) -> f64 {
        let s = dv(s);
        s.dot(&(self.h(&dv(q)) * &s))
    }

    fn model_torque_into(&self, _: &mut (), x: ModelTorqueArgs, out: &mut [f64]) {
        let (q, qd) = (dv(x.q), dv(x.qd));
        let t = self.h(&q) * dv(x.a)
            + self.c(&q, &qd) * dv(x.v)
            + self.b(&q, &DVector::zeros(self.model.dof()))
            + self.d() * &qd;
        out.copy_from_slice(t.as_slice());
    }
}

fn dv(x: &[f64]) -> DVector<f64> {
    DVector::from_column_slice(x)
}
