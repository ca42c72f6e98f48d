//! The passivity-based recursion: the model torque of the control laws, and the kinetic form.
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
//!
//! The model torque adds `D qd` in the same pass; [`kinetic_form`] is the forward half of the
//! same recursion with one velocity, for the Lyapunov functions.

use super::kinematics::{joint_xform, stale_xforms, update_packed_xforms};
use super::packed::{self, R6, S6};
use super::{check_sizes, TreeData, TreeModel};
use crate::dynamics::urdf::JointKind;
use crate::dynamics::wide::{multiversion, Lanes};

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
    pub(super) fn passivity_pass / passivity_pass_baseline(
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
    pub(super) fn kinetic_pass / kinetic_pass_baseline(model: &TreeModel, data: &mut TreeData, s: &[f64]) -> f64 {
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
