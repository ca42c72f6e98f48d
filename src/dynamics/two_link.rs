//! Closed-form dynamics of the paper's planar 2-link arm (paper Eqs. 1-5, errata corrected;
//! docs/dynamics.md#two-link-closed-form and docs/dynamics.md#paper-errata).
//!
//! With `h = m2 l1 lc2 sin q2`:
//!
//! - `H11 = I1 + I2 + m1 lc1^2 + m2 (l1^2 + lc2^2 + 2 l1 lc2 cos q2)`
//! - `H12 = H21 = I2 + m2 (lc2^2 + l1 lc2 cos q2)`, `H22 = I2 + m2 lc2^2`
//! - `C = [[-h qd2, -h (qd1 + qd2)], [h qd1, 0]]` (Christoffel form)
//! - `G1 = g ((m1 lc1 + m2 l1) cos q1 + m2 lc2 cos(q1 + q2))`, `G2 = g m2 lc2 cos(q1 + q2)`
//! - `D = diag(s1, s2)`
//!
//! The paper's Eq. 3 prints cos q2 in C (it is sin q2) and Eq. 4 uses cosines of the joint
//! velocities and l2 where lc2 belongs; the formulas above are the corrected ones.

use std::path::Path;

use nalgebra::{DMatrix, Matrix2, Vector2, Vector3};

use super::urdf::{JointKind, UrdfModel};
use super::{Dynamics, ModelTorqueArgs, GRAVITY};
use crate::util::error::{Error, Result};

/// Parameters of the planar 2-link arm (paper Table 1 symbols).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TwoLinkParams {
    pub m1: f64,
    pub m2: f64,
    pub l1: f64,
    pub lc1: f64,
    pub lc2: f64,
    /// Link inertias about the COM, parallel to the joint axis [kg m^2].
    pub i1: f64,
    pub i2: f64,
    /// Viscous damping of joints 1 and 2 [N m s/rad].
    pub s1: f64,
    pub s2: f64,
    /// Gravity [m/s^2].
    pub g: f64,
}

impl TwoLinkParams {
    /// The paper's Table 1 with this project's nominal damping (0.2, 0.1 N m s/rad).
    pub fn paper() -> Self {
        TwoLinkParams {
            m1: 4.8152,
            m2: 0.7134,
            l1: 0.31,
            lc1: 0.132,
            lc2: 0.118,
            i1: 7.561,
            i2: 0.116,
            s1: 0.2,
            s2: 0.1,
            g: GRAVITY,
        }
    }
}

/// Closed-form nominal dynamics of the planar 2-link arm.
#[derive(Debug, Clone)]
pub struct TwoLink {
    p: TwoLinkParams,
    names: [String; 2],
}

const TOL: f64 = 1e-9;

fn not_planar(path: &Path, why: &str) -> Error {
    Error::Model(format!(
        "{} is not the planar 2-link arm of the closed form: {why}",
        path.display()
    ))
}

impl TwoLink {
    pub fn new(p: TwoLinkParams) -> Self {
        TwoLink {
            p,
            names: ["joint1".into(), "joint2".into()],
        }
    }

    pub fn params(&self) -> &TwoLinkParams {
        &self.p
    }

    /// Reads the parameters from a URDF. The URDF must describe two revolute joints with
    /// parallel horizontal axes, angles measured from the horizontal, positive angles lifting
    /// the links, and centres of mass on the link lines.
    pub fn from_urdf(path: &Path) -> Result<Self> {
        let chain = UrdfModel::from_urdf_file(path)?;
        Self::from_chain(&chain, path)
    }

    /// Extracts the closed-form parameters from a parsed chain; `path` names it in messages.
    pub fn from_chain(chain: &UrdfModel, path: &Path) -> Result<Self> {
        let b = &chain.bodies;
        if b.len() != 2 {
            return Err(not_planar(
                path,
                &format!("it has {} moving joints", b.len()),
            ));
        }
        if b.iter().any(|x| x.kind != JointKind::Revolute) {
            return Err(not_planar(path, "both joints must be revolute"));
        }
        // Joint frames: rotation parts of the origins must be the identity so that both
        // axes and link lines are expressed in the world frame at q = 0.
        for x in b {
            if x.origin.rotation.angle() > TOL {
                return Err(not_planar(
                    path,
                    &format!("joint '{}' has a rotated origin", x.joint),
                ));
            }
        }
        let a1 = b[0].axis;
        let a2 = b[1].axis;
        if (a1 - a2).norm() > TOL {
            return Err(not_planar(
                path,
                "the joint axes are not parallel and equally oriented",
            ));
        }
        let up = Vector3::z();
        if a1.dot(&up).abs() > TOL {
            return Err(not_planar(path, "the joint axes are not horizontal"));
        }
        let l1v = b[1].origin.translation.vector;
        let l1 = l1v.norm();
        if l1 < TOL || l1v.dot(&a1).abs() > TOL || l1v.dot(&up).abs() > TOL {
            return Err(not_planar(
                path,
                "link 1 must run horizontally, perpendicular to the axis",
            ));
        }
        let dir = l1v / l1;
        if (a1.cross(&dir) - up).norm() > TOL {
            return Err(not_planar(
                path,
                "a positive joint angle must lift the link against gravity",
            ));
        }
        let mut lc = [0.0; 2];
        for (k, x) in b.iter().enumerate() {
            let c = x.com;
            let along = c.dot(&dir);
            if (c - dir * along).norm() > TOL {
                return Err(not_planar(
                    path,
                    &format!("the centre of mass of '{}' is off the link line", x.name),
                ));
            }
            lc[k] = along;
        }
        let inertia_about_axis = |k: usize| (b[k].inertia * a1).dot(&a1);
        Ok(Self::new(TwoLinkParams {
            m1: b[0].mass,
            m2: b[1].mass,
            l1,
            lc1: lc[0],
            lc2: lc[1],
            i1: inertia_about_axis(0),
            i2: inertia_about_axis(1),
            s1: b[0].damping,
            s2: b[1].damping,
            g: GRAVITY,
        }))
        .map(|mut t: TwoLink| {
            t.names = [b[0].joint.clone(), b[1].joint.clone()];
            t
        })
    }

    /// H(q) as a fixed-size matrix.
    pub fn h2(&self, q: &Vector2<f64>) -> Matrix2<f64> {
        let p = &self.p;
        let c2 = q[1].cos();
        let h22 = p.i2 + p.m2 * p.lc2 * p.lc2;
        let h12 = h22 + p.m2 * p.l1 * p.lc2 * c2;
        let h11 = p.i1
            + p.i2
            + p.m1 * p.lc1 * p.lc1
            + p.m2 * (p.l1 * p.l1 + p.lc2 * p.lc2 + 2.0 * p.l1 * p.lc2 * c2);
        Matrix2::new(h11, h12, h12, h22)
    }

    /// C(q, qd) as a fixed-size matrix.
    pub fn c2(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> Matrix2<f64> {
        let p = &self.p;
        let h = p.m2 * p.l1 * p.lc2 * q[1].sin();
        Matrix2::new(-h * qd[1], -h * (qd[0] + qd[1]), h * qd[0], 0.0)
    }

    /// G(q) as a fixed-size vector.
    pub(crate) fn g2(&self, q: &Vector2<f64>) -> Vector2<f64> {
        let p = &self.p;
        let c12 = (q[0] + q[1]).cos();
        Vector2::new(
            p.g * ((p.m1 * p.lc1 + p.m2 * p.l1) * q[0].cos() + p.m2 * p.lc2 * c12),
            p.g * p.m2 * p.lc2 * c12,
        )
    }
}

fn v2(x: &[f64]) -> Vector2<f64> {
    Vector2::new(x[0], x[1])
}

impl Dynamics for TwoLink {
    type Data = ();

    fn make_data(&self) {}

    fn dof(&self) -> usize {
        2
    }

    fn joint_names(&self) -> Vec<String> {
        self.names.to_vec()
    }

    fn damping_into(&self, out: &mut [f64]) {
        out.copy_from_slice(&[self.p.s1, self.p.s2]);
    }

    fn mass_matrix_into(&self, _: &mut (), q: &[f64], h: &mut DMatrix<f64>) {
        h.copy_from(&self.h2(&v2(q)));
    }

    fn coriolis_matrix_into(&self, _: &mut (), q: &[f64], qd: &[f64], c: &mut DMatrix<f64>) {
        c.copy_from(&self.c2(&v2(q), &v2(qd)));
    }

    fn gravity_into(&self, _: &mut (), q: &[f64], out: &mut [f64]) {
        out.copy_from_slice(self.g2(&v2(q)).as_slice());
    }

    fn bias_into(&self, _: &mut (), q: &[f64], qd: &[f64], out: &mut [f64]) {
        let (q2, qd2) = (v2(q), v2(qd));
        let b = self.c2(&q2, &qd2) * qd2 + self.g2(&q2);
        out.copy_from_slice(b.as_slice());
    }

    fn inertia_form_into(&self, _: &mut (), q: &[f64], s: &[f64]) -> f64 {
        let s2 = v2(s);
        s2.dot(&(self.h2(&v2(q)) * s2))
    }

    fn model_torque_into(&self, _: &mut (), x: ModelTorqueArgs, out: &mut [f64]) {
        let (q2, qd2) = (v2(x.q), v2(x.qd));
        let t = self.h2(&q2) * v2(x.a)
            + self.c2(&q2, &qd2) * v2(x.v)
            + self.g2(&q2)
            + Vector2::new(self.p.s1 * qd2[0], self.p.s2 * qd2[1]);
        out.copy_from_slice(t.as_slice());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    /// The closed form's bias `C qd + G` in 2-vectors gives the bits of the matrix form it
    /// replaced (`DMatrix C * DVector qd + DVector G`).
    #[test]
    fn bias_equals_the_matrix_form_bit_for_bit() {
        let m = TwoLink::new(TwoLinkParams::paper());
        let mut out = [0.0; 2];
        for k in 0..2000 {
            let t = k as f64 * 0.37;
            let q = [t.sin() * 3.0, (1.3 * t).cos() * 2.0];
            let qd = [(0.7 * t).cos() * 5.0, (2.1 * t).sin() * 4.0 - 1.0];
            let (qv, qdv) = (
                DVector::from_column_slice(&q),
                DVector::from_column_slice(&qd),
            );
            let c = DMatrix::from_column_slice(2, 2, m.c2(&v2(&q), &v2(&qd)).as_slice());
            let g = DVector::from_column_slice(m.g2(&v2(&q)).as_slice());
            let want = c * &qdv + g;
            m.bias_into(&mut (), &q, &qd, &mut out);
            assert_eq!(out[0].to_bits(), want[0].to_bits());
            assert_eq!(out[1].to_bits(), want[1].to_bits());
            assert_eq!(m.bias(&qv, &qdv), want);
        }
    }
}
