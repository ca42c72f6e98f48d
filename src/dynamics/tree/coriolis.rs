//! The Coriolis matrix of a tree.
//!
//! [`coriolis_matrix`] returns the Christoffel-consistent factorization: with `J_k` the
//! Jacobian of body `k`, `v_k` its velocity and `I_k` its inertia,
//!
//! `C = sum_k J_k^T (I_k J_dot_k + B_k J_k)`,
//! `B_k = 1/2 (v_k x* I_k - I_k v_k x + (I_k v_k) xbar)`,
//!
//! where `(f xbar) m = m x* f`. This is the factorization of the test reference `SerialChain`
//! and Pinocchio's `computeCoriolisMatrix`; its entries are the Christoffel symbols of the
//! first kind of `H`, `C_ij = sum_k 1/2 (dH_ij/dq_k + dH_ik/dq_j - dH_jk/dq_i) qd_k`, so
//! `H_dot - 2 C` is skew-symmetric and `C qd + G` is the bias. Armature is constant and
//! contributes nothing to `C`.
//!

use nalgebra::{DMatrix, Vector6};

use super::crba::composite_inertias;
use super::kinematics::update_xforms;
use super::local::cross_mm;
use super::{check_matrix, check_sizes, TreeData, TreeModel};
use crate::dynamics::spatial::{cross_force, cross_force_bar, cross_motion};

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
