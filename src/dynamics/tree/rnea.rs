//! The recursive Newton-Euler algorithm: inverse dynamics, the bias `C qd + G` and gravity.

use super::kinematics::update_packed_xforms;
use super::packed::{self, R6, S6};
use super::{check_sizes, TreeData, TreeModel};
use crate::dynamics::wide::{multiversion, Lanes};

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
    pub(super) fn rnea_pass / rnea_pass_baseline(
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
