//! The bound `d >= |Xi|` of the robust law (paper Eqs. 19-20) and the paper's ultimate bound
//! (Eqs. 31-47), as docs/control.md#derived-bound and #ultimate-bound derive them.
//!
//! - [`DerivedBound`]: a per-joint bound that provably covers the declared uncertainty. The
//!   rigid-body torque is linear in each body's mass (at a fixed centre of mass) and in its
//!   rotational inertia, and linear in the joint damping and armature, so the error torque
//!   of any plant in the declared box of parameters is a linear function of the parameters'
//!   deviations; its largest magnitude over the box is `|f(centre)| + sum half-width |coef|`.
//! - [`RobustBound`]: what PDR's robust term uses, coefficients or the derived bound.
//! - [`ultimate_bound`]: rho1, rho2, rho3, iota and the predicted ultimate bound on
//!   `phi = (e, e_dot)`.

use std::sync::Arc;

use nalgebra::{DVector, Matrix3, SymmetricEigen};
use rand::Rng;

use super::laws::UncertaintyBound;
use super::FeedbackGains;
use crate::config::controller::DerivedRecord;
use crate::dynamics::{Dynamics, Nominal, TreeModel, UrdfModel};
use crate::util::error::{Error, Result};

/// `H(q) a + Gamma(q; qd, v) + G(q)`: the rigid-body torque with the Christoffel
/// factorization of C. The bias `b(q, w) = Gamma(q; w, w) + G(q)` is quadratic in `w`, so
/// `Gamma(q; qd, v) = (b(q, qd + v) - b(q, qd - v)) / 4` (polarization). Damping excluded.
pub fn christoffel_torque<D: Dynamics + ?Sized>(
    d: &D,
    q: &DVector<f64>,
    qd: &DVector<f64>,
    v: &DVector<f64>,
    a: &DVector<f64>,
) -> DVector<f64> {
    let plus = d.bias(q, &(qd + v));
    let minus = d.bias(q, &(qd - v));
    d.mass_matrix(q) * a + (plus - minus) * 0.25 + d.gravity(q)
}

/// What one uncertain parameter multiplies.
enum Coefficient {
    /// The Christoffel torque of a model holding one body's mass or rotational inertia only.
    Part(TreeModel),
    /// `dD_j qd_j` on joint j.
    Damping(usize),
    /// `dA_j a_j` on joint j.
    Armature(usize),
}

/// One parameter deviation `p` in `[centre - half, centre + half]`.
struct Param {
    centre: f64,
    half: f64,
    coef: Coefficient,
}

/// The per-joint bound of docs/control.md#derived-bound:
///
/// `d_i = |sum_k c_k f_k,i| + sum_k h_k |f_k,i| + friction_i + disturbance_i + |tau^_i - tau^chr_i|`
///
/// at `(q, qd, v = qd_r, a = qdd_r)`, `c_k`, `h_k` the centre and half-width of parameter k's
/// deviation from the nominal value and `f_k` what it multiplies. The last term is the
/// difference between the nominal model torque the controller uses and its Christoffel form
/// (zero when the nominal C is the Christoffel one).
pub struct DerivedBound {
    nominal: Arc<Nominal>,
    params: Vec<Param>,
    /// Friction loss plus disturbance bound per joint [N m].
    constant: Vec<f64>,
    record: DerivedRecord,
}

fn check_range(what: &str, r: [f64; 2]) -> Result<()> {
    if !(r[0].is_finite() && r[1].is_finite() && r[0] <= r[1]) {
        return Err(Error::Config(format!(
            "bound = \"derived\": {what} range [{}, {}] is not a finite interval",
            r[0], r[1]
        )));
    }
    Ok(())
}

/// The chain with every inertial, damping and armature value zeroed but one body's mass
/// (`mass = true`) or rotational inertia.
fn part_model(chain: &UrdfModel, body: usize, mass: bool) -> Result<TreeModel> {
    let mut c = chain.clone();
    for (i, b) in c.bodies.iter_mut().enumerate() {
        if i != body || !mass {
            b.mass = 0.0;
        }
        if i != body || mass {
            b.inertia = Matrix3::zeros();
        }
        b.damping = 0.0;
        b.armature = 0.0;
        b.friction = 0.0;
    }
    TreeModel::from_urdf_model(&c, &[])
}

fn push_range(
    params: &mut Vec<Param>,
    range: [f64; 2],
    nominal: f64,
    coef: impl FnOnce() -> Result<Coefficient>,
) -> Result<()> {
    let centre = 0.5 * (range[0] + range[1]) - nominal;
    let half = 0.5 * (range[1] - range[0]);
    if centre != 0.0 || half != 0.0 {
        params.push(Param {
            centre,
            half,
            coef: coef()?,
        });
    }
    Ok(())
}

impl DerivedBound {
    /// Builds the bound for the nominal chain (`nominal` is the controller's model of the
    /// same arm) and the derived ranges.
    pub fn new(chain: &UrdfModel, nominal: Arc<Nominal>, record: &DerivedRecord) -> Result<Self> {
        let n = chain.bodies.len();
        let mut params = Vec::new();
        for b in &record.bodies {
            if b.index >= n {
                return Err(Error::Config(format!(
                    "bound = \"derived\": body '{}' has index {} but the arm has {n} bodies",
                    b.body, b.index
                )));
            }
            check_range(&format!("body '{}' mass_scale", b.body), b.mass_scale)?;
            check_range(&format!("body '{}' inertia_scale", b.body), b.inertia_scale)?;
            push_range(&mut params, b.mass_scale, 1.0, || {
                Ok(Coefficient::Part(part_model(chain, b.index, true)?))
            })?;
            push_range(&mut params, b.inertia_scale, 1.0, || {
                Ok(Coefficient::Part(part_model(chain, b.index, false)?))
            })?;
        }
        let mut constant = vec![0.0; n];
        if record.joints.len() != n {
            return Err(Error::Config(format!(
                "bound = \"derived\": {} joint entries for an arm of {n} joints",
                record.joints.len()
            )));
        }
        for (j, (r, body)) in record.joints.iter().zip(&chain.bodies).enumerate() {
            let what = format!("joint {} ({})", j + 1, r.joint);
            check_range(&format!("{what} damping"), r.damping)?;
            check_range(&format!("{what} armature"), r.armature)?;
            for (k, v) in [
                ("frictionloss", r.frictionloss),
                ("disturbance", r.disturbance),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(Error::Config(format!(
                        "bound = \"derived\": {what} {k} = {v}: must be finite and >= 0"
                    )));
                }
            }
            push_range(&mut params, r.damping, body.damping, || {
                Ok(Coefficient::Damping(j))
            })?;
            push_range(&mut params, r.armature, body.armature, || {
                Ok(Coefficient::Armature(j))
            })?;
            constant[j] = r.frictionloss + r.disturbance;
        }
        Ok(DerivedBound {
            nominal,
            params,
            constant,
            record: record.clone(),
        })
    }

    /// The ranges the bound was derived from.
    pub fn record(&self) -> &DerivedRecord {
        &self.record
    }

    /// True when nothing is uncertain: the bound is zero everywhere.
    pub(crate) fn is_zero(&self) -> bool {
        self.params.is_empty() && self.constant.iter().all(|c| *c == 0.0)
    }

    /// `d_i` at `(q, qd)` with the law's reference velocity `v = qd_r` and acceleration
    /// `a = qdd_r`, into `out`.
    pub fn eval_into(&self, q: &[f64], qd: &[f64], v: &[f64], a: &[f64], out: &mut [f64]) {
        let vec = DVector::from_column_slice;
        let (q, qd, v, a) = (vec(q), vec(qd), vec(v), vec(a));
        let n = q.len();
        let mut centre = DVector::<f64>::zeros(n);
        let mut spread = DVector::<f64>::zeros(n);
        for p in &self.params {
            let f = match &p.coef {
                Coefficient::Part(m) => christoffel_torque(m, &q, &qd, &v, &a),
                Coefficient::Damping(j) => unit(n, *j, qd[*j]),
                Coefficient::Armature(j) => unit(n, *j, a[*j]),
            };
            centre += &f * p.centre;
            spread += f.abs() * p.half;
        }
        let nom = self.nominal.as_ref();
        let own = nom.model_torque(&q, &qd, &v, &a) - nom.damping() * &qd;
        let convention = own - christoffel_torque(nom, &q, &qd, &v, &a);
        for i in 0..n {
            out[i] = centre[i].abs() + spread[i] + self.constant[i] + convention[i].abs();
        }
    }
}

fn unit(n: usize, j: usize, x: f64) -> DVector<f64> {
    let mut u = DVector::zeros(n);
    u[j] = x;
    u
}

/// The bound the robust term of PDR uses.
#[derive(Clone)]
pub enum RobustBound {
    /// `d_i = d0_i + d1_i ‖qd‖ + d2_i ‖qd‖^2`.
    Coefficients(UncertaintyBound),
    /// Derived from the plant's declared perturbations.
    Derived(Arc<DerivedBound>),
}

impl From<UncertaintyBound> for RobustBound {
    fn from(b: UncertaintyBound) -> Self {
        RobustBound::Coefficients(b)
    }
}

impl RobustBound {
    /// `d` at `(q, qd)` with the law's `qd_r`, `qdd_r`, into `out` (one entry per joint).
    pub fn eval_into(&self, q: &[f64], qd: &[f64], qd_r: &[f64], qdd_r: &[f64], out: &mut [f64]) {
        match self {
            RobustBound::Coefficients(b) => {
                // The same norm as the measured state's `DVector::norm` (bit for bit).
                let norm = nalgebra::DVectorView::from_slice(qd, qd.len()).norm();
                for (i, o) in out.iter_mut().enumerate() {
                    *o = b.eval(i, norm);
                }
            }
            RobustBound::Derived(b) => b.eval_into(q, qd, qd_r, qdd_r, out),
        }
    }
}

/// The constants of the paper's stability argument (docs/control.md#ultimate-bound).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct UltimateBound {
    /// Eigenvalue range of H over the workspace [kg m^2].
    pub mu_min: f64,
    pub mu_max: f64,
    /// `rho1 ‖phi‖^2 <= V <= rho2 ‖phi‖^2`.
    pub rho1: f64,
    pub rho2: f64,
    /// `min_i min(kd_i, lambda_i kp_i)`.
    pub rho3: f64,
    /// `sum_i 1 / (4 kappa_i)`: `V_dot <= iota - rho3 ‖phi‖^2` while `|Xi_i| <= d_i`.
    pub iota: f64,
    /// `R = sqrt(iota / rho3)`: `V_dot < 0` outside `‖phi‖ <= R`.
    pub radius: f64,
    /// `sqrt(rho2 / rho1) R`, the predicted ultimate bound on `‖phi‖`.
    pub bound: f64,
}

/// Eigenvalues of the per-joint form `[[mu l^2 + k, mu l], [mu l, mu]]`, smallest first.
fn joint_form_eigen(mu: f64, l: f64, k: f64) -> (f64, f64) {
    let (a, b, c) = (mu * l * l + k, mu * l, mu);
    let m = 0.5 * (a + c);
    let r = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    (m - r, m + r)
}

/// rho1, rho2, rho3, iota and the predicted ultimate bound for diagonal gains, slopes
/// `lambda`, robust gains `kappa` and the eigenvalue range `mu = (mu_min, mu_max)` of H.
pub fn ultimate_bound(
    g: &FeedbackGains,
    lambda: &[f64],
    kappa: &[f64],
    mu: (f64, f64),
) -> Result<UltimateBound> {
    let n = lambda.len();
    g.check("gains", n)?;
    super::check_positive_vec("s", lambda, n)?;
    super::check_positive_vec("kappa", kappa, n)?;
    if !(mu.0.is_finite() && mu.0 > 0.0 && mu.1 >= mu.0 && mu.1.is_finite()) {
        return Err(Error::Model(format!(
            "the eigenvalue range of H [{}, {}] is not a positive interval",
            mu.0, mu.1
        )));
    }
    let (mut rho1, mut rho2, mut rho3, mut iota) = (f64::INFINITY, 0.0_f64, f64::INFINITY, 0.0);
    for i in 0..n {
        let k = g.kp[i] + lambda[i] * g.kd[i];
        rho1 = rho1.min(0.5 * joint_form_eigen(mu.0, lambda[i], k).0);
        rho2 = rho2.max(0.5 * joint_form_eigen(mu.1, lambda[i], k).1);
        rho3 = rho3.min(g.kd[i].min(lambda[i] * g.kp[i]));
        iota += 0.25 / kappa[i];
    }
    let radius = (iota / rho3).sqrt();
    Ok(UltimateBound {
        mu_min: mu.0,
        mu_max: mu.1,
        rho1,
        rho2,
        rho3,
        iota,
        radius,
        bound: (rho2 / rho1).sqrt() * radius,
    })
}

/// Smallest and largest eigenvalue of `H(q)` over `samples` configurations drawn uniformly
/// from the boxes `ranges` (one per joint) with a fixed stream, plus the box's centre.
pub(crate) fn inertia_eigen_range<D: Dynamics + ?Sized>(
    d: &D,
    ranges: &[(f64, f64)],
    samples: usize,
) -> (f64, f64) {
    let mut r = crate::util::seeds::rng(0, crate::util::seeds::STREAM_INERTIA_SAMPLES);
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for k in 0..=samples {
        let q = DVector::from_iterator(
            ranges.len(),
            ranges.iter().map(|(a, b)| {
                let u = if k == 0 { 0.5 } else { r.gen::<f64>() };
                a + (b - a) * u
            }),
        );
        let e = SymmetricEigen::new(d.mass_matrix(&q)).eigenvalues;
        lo = lo.min(e.min());
        hi = hi.max(e.max());
    }
    (lo, hi)
}

/// How far `|xi_i|` may exceed `d_i` before a step counts as a violation [N m]: rounding in
/// `Xi = tau^ - tau_plant - Xi_ext`, a difference of torques computed two ways, reaches
/// 1e-15 N m where nothing is uncertain (`d_i` = 0 on a joint no declared range reaches).
pub(crate) const VIOLATION_TOLERANCE: f64 = 1e-9;

/// Per joint and overall (any joint) fraction of steps where `|xi_i| > d_i` (by more than
/// [`VIOLATION_TOLERANCE`]); `xi`, `d` row-major, `n` entries per step.
pub(crate) fn violation_fractions(xi: &[f64], d: &[f64], n: usize) -> (Vec<f64>, f64) {
    let steps = xi.len() / n.max(1);
    let mut per = vec![0usize; n];
    let mut any = 0usize;
    for (x, b) in xi.chunks_exact(n).zip(d.chunks_exact(n)) {
        let mut hit = false;
        for i in 0..n {
            if x[i].abs() > b[i] + VIOLATION_TOLERANCE {
                per[i] += 1;
                hit = true;
            }
        }
        any += hit as usize;
    }
    let frac = |c: usize| {
        if steps == 0 {
            0.0
        } else {
            c as f64 / steps as f64
        }
    };
    (per.into_iter().map(frac).collect(), frac(any))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains(kp: f64, kd: f64) -> FeedbackGains {
        FeedbackGains {
            kp: vec![kp; 2],
            kd: vec![kd; 2],
        }
    }

    #[test]
    fn ultimate_bound_matches_a_hand_computed_case() {
        // kp = 10, kd = 5, lambda = 5, kappa = 0.5, mu in [0.5, 2]: k = 10 + 25 = 35.
        // mu = 0.5: [[47.5, 2.5], [2.5, 0.5]], eigen 24 -+ sqrt(23.5^2 + 6.25).
        // mu = 2: [[85, 10], [10, 2]], eigen 43.5 +- sqrt(41.5^2 + 100).
        let u = ultimate_bound(&gains(10.0, 5.0), &[5.0, 5.0], &[0.5, 0.5], (0.5, 2.0)).unwrap();
        let rho1 = 0.5 * (24.0 - (23.5f64.powi(2) + 6.25).sqrt());
        let rho2 = 0.5 * (43.5 + (41.5f64.powi(2) + 100.0).sqrt());
        assert!((u.rho1 - rho1).abs() < 1e-12, "{u:?}");
        assert!((u.rho2 - rho2).abs() < 1e-12, "{u:?}");
        assert_eq!(u.rho3, 5.0);
        assert_eq!(u.iota, 1.0);
        assert!((u.radius - (0.2f64).sqrt()).abs() < 1e-15);
        assert!((u.bound - (rho2 / rho1).sqrt() * 0.2f64.sqrt()).abs() < 1e-12);
        // Quadrupling kappa halves the bound.
        let v = ultimate_bound(&gains(10.0, 5.0), &[5.0, 5.0], &[2.0, 2.0], (0.5, 2.0)).unwrap();
        assert!((v.bound - 0.5 * u.bound).abs() < 1e-12);
    }

    #[test]
    fn ultimate_bound_refuses_a_negative_kappa() {
        let e = ultimate_bound(&gains(10.0, 5.0), &[5.0, 5.0], &[-1.0, 1.0], (0.5, 2.0))
            .unwrap_err()
            .to_string();
        assert!(e.contains("kappa"), "{e}");
    }

    #[test]
    fn violation_fractions_count_each_joint_and_any() {
        let xi = [1.0, 0.0, 0.5, -2.0, 0.1, 0.1, 0.0, 0.0];
        let d = [0.9, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0];
        let (per, any) = violation_fractions(&xi, &d, 2);
        assert_eq!(per, vec![0.25, 0.25]);
        assert_eq!(any, 0.5);
    }

    #[test]
    fn rounding_above_a_zero_bound_is_no_violation() {
        // Where nothing is uncertain d = 0 and Xi is rounding (1e-15 N m): not a violation;
        // a micro-newton-metre is.
        let (per, any) = violation_fractions(&[6e-15, 1e-6], &[0.0, 0.0], 2);
        assert_eq!(per, vec![0.0, 1.0]);
        assert_eq!(any, 1.0);
    }
}
