//! The composite-rigid-body algorithm: the joint-space inertia matrix `H(q)`.

use nalgebra::DMatrix;

use super::kinematics::update_xforms;
use super::{check_matrix, check_sizes, TreeData, TreeModel};

/// Composite inertias of every subtree, in the subtree root's frame, into `data.ic`.
pub(super) fn composite_inertias(model: &TreeModel, data: &mut TreeData) {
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
