//! The joint transforms of a tree, cached per configuration, and the bodies' world poses.

use super::packed::{self, PXform};
use super::{check_sizes, Link, TreeData, TreeModel};
use crate::dynamics::urdf::JointKind;
use crate::dynamics::wide::{multiversion, Lanes};

/// Parent-to-body transform of `link` at joint position `qi`, packed.
#[inline(always)]
pub(super) fn joint_xform<L: Lanes>(link: &Link, qi: f64) -> PXform {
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
pub(super) fn update_xforms(model: &TreeModel, data: &mut TreeData, q: &[f64]) {
    update_packed_xforms(model, data, q);
    if !data.xup_unpacked {
        for (x, p) in data.xup.iter_mut().zip(&data.pxup) {
            *x = p.unpacked();
        }
        data.xup_unpacked = true;
    }
}

/// The packed transforms at `q` alone (the per-step recursions use no others).
pub(super) fn update_packed_xforms(model: &TreeModel, data: &mut TreeData, q: &[f64]) {
    if stale_xforms(model, data, q) {
        joint_xforms(model, data, q);
    }
}

/// Whether the workspace's packed transforms are not this model's at `q` (compared bit for
/// bit); if so, records `q` and the model as theirs: the caller computes them next.
#[inline(always)]
pub(super) fn stale_xforms(model: &TreeModel, data: &mut TreeData, q: &[f64]) -> bool {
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
    pub(super) fn joint_xforms / joint_xforms_baseline(model: &TreeModel, data: &mut TreeData, q: &[f64]) {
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
