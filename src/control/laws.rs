//! The control laws.

use std::sync::Arc;

use super::bound::RobustBound;
use super::{Controller, FeedbackGains, Sample};
use crate::dynamics::wide::multiversion;
use crate::dynamics::{Dynamics, ModelTorqueArgs, Nominal, NominalData};
use crate::util::error::Result;

/// Traditional PD, the paper's baseline:
///
/// `tau = -Kp e - Kd e_dot  (+ G^(q) with gravity compensation)`
///
/// The paper's comparison runs it without gravity compensation.
pub struct Pd {
    gains: FeedbackGains,
    gravity: Option<Arc<Nominal>>,
    ws: Option<NominalData>,
}

impl Pd {
    /// `nominal` is used only for gravity compensation.
    pub fn new(gains: FeedbackGains, gravity_compensation: Option<Arc<Nominal>>) -> Result<Self> {
        let n = gains.kp.len();
        gains.check("pd", n)?;
        let ws = gravity_compensation.as_ref().map(|d| d.make_data());
        Ok(Pd {
            gains,
            gravity: gravity_compensation,
            ws,
        })
    }
}

impl Controller for Pd {
    fn torque(&mut self, x: &Sample, tau: &mut [f64]) {
        let pd = |i: usize| {
            let (e, ed) = (x.q[i] - x.q_ref[i], x.qd[i] - x.qd_ref[i]);
            -self.gains.kp[i] * e - self.gains.kd[i] * ed
        };
        match (&self.gravity, &mut self.ws) {
            (Some(d), Some(ws)) => {
                d.gravity_into(ws, x.q.as_slice(), tau);
                for (i, t) in tau.iter_mut().enumerate() {
                    *t += pd(i);
                }
            }
            _ => {
                for (i, t) in tau.iter_mut().enumerate() {
                    *t = pd(i);
                }
            }
        }
    }

    fn gains(&self) -> FeedbackGains {
        self.gains.clone()
    }

    fn set_gains(&mut self, g: FeedbackGains) -> Result<()> {
        g.check("pd", self.gains.kp.len())?;
        self.gains = g;
        Ok(())
    }
}

/// Uncertainty bound of each joint, `d_i(q, qd, t) = d0_i + d1_i |qd| + d2_i |qd|^2 >= |Xi_i|`
/// (paper Eqs. 19-20, which use one scalar d for all joints: equal entries), `|qd|` the
/// Euclidean norm.
#[derive(Debug, Clone, PartialEq)]
pub struct UncertaintyBound {
    pub d0: Vec<f64>,
    pub d1: Vec<f64>,
    pub d2: Vec<f64>,
}

impl UncertaintyBound {
    /// The same bound on each of `n` joints.
    pub fn uniform(n: usize, d0: f64, d1: f64, d2: f64) -> Self {
        UncertaintyBound {
            d0: vec![d0; n],
            d1: vec![d1; n],
            d2: vec![d2; n],
        }
    }

    /// `d_i` at the velocity `qd`.
    pub fn eval(&self, i: usize, qd_norm: f64) -> f64 {
        let v = qd_norm;
        self.d0[i] + self.d1[i] * v + self.d2[i] * v * v
    }
}

/// The paper's robust PD (PDR), Eq. 22:
///
/// `tau_i = [H^(q) qdd_r + C^(q, qd) qd_r + G^(q) + D^ qd]_i - kp_i e_i - kd_i e_dot_i - kappa_i s_i d_i^2`
///
/// with `qd_r = qd_ref - S e`, `qdd_r = qdd_ref - S e_dot`, `s = e_dot + S e` and the scalar bound
/// `d = d(q, qd, t)`; `S = diag(lambda)` is the slope matrix. With learned gains (extremum
/// seeking) the same law is the paper's PDRF. See docs/control.md#robust-pd-pdr.
pub struct Pdr {
    nominal: Arc<Nominal>,
    gains: FeedbackGains,
    /// Diagonal of the slope matrix S of the sliding variable [1/s].
    lambda: Vec<f64>,
    /// Robust gain of each joint.
    kappa: Vec<f64>,
    bound: RobustBound,
    ws: NominalData,
    /// Reference velocity, acceleration and sliding variable, reused every step.
    qd_r: Vec<f64>,
    qdd_r: Vec<f64>,
    s: Vec<f64>,
    /// The bound d_i at this step.
    d: Vec<f64>,
}

impl Pdr {
    pub fn new(
        nominal: Arc<Nominal>,
        gains: FeedbackGains,
        lambda: Vec<f64>,
        kappa: Vec<f64>,
        bound: impl Into<RobustBound>,
    ) -> Result<Self> {
        let n = nominal.dof();
        gains.check("pdr", n)?;
        super::check_positive_vec("pdr.s", &lambda, n)?;
        super::check_positive_vec("pdr.kappa", &kappa, n)?;
        let ws = nominal.make_data();
        Ok(Pdr {
            nominal,
            gains,
            lambda,
            kappa,
            bound: bound.into(),
            ws,
            qd_r: vec![0.0; n],
            qdd_r: vec![0.0; n],
            s: vec![0.0; n],
            d: vec![0.0; n],
        })
    }

    /// `qd_r = qd_ref - S e`, `qdd_r = qdd_ref - S e_dot`, `s = e_dot + S e`.
    fn reference_and_sliding(&mut self, x: &Sample) {
        sliding(
            x,
            &self.lambda,
            &mut self.qd_r,
            &mut self.qdd_r,
            &mut self.s,
        );
    }
}

multiversion! {
    /// [`Pdr::reference_and_sliding`] on slices of one length.
    fn sliding / sliding_baseline(
        x: &Sample,
        lambda: &[f64],
        qd_r: &mut [f64],
        qdd_r: &mut [f64],
        s: &mut [f64],
    ) {
        let n = s.len();
        let (q, qr, qd, qdr, qddr) = (
            &x.q.as_slice()[..n],
            &x.q_ref.as_slice()[..n],
            &x.qd.as_slice()[..n],
            &x.qd_ref.as_slice()[..n],
            &x.qdd_ref.as_slice()[..n],
        );
        let (lambda, qd_r, qdd_r) = (&lambda[..n], &mut qd_r[..n], &mut qdd_r[..n]);
        for i in 0..n {
            let (e, ed) = (q[i] - qr[i], qd[i] - qdr[i]);
            qd_r[i] = qdr[i] - lambda[i] * e;
            qdd_r[i] = qddr[i] - lambda[i] * ed;
            s[i] = ed + lambda[i] * e;
        }
    }
}

multiversion! {
    /// PDR's feedback and robust terms taken from the model torque in `tau`:
    /// `tau_i -= kp_i e_i + kd_i e_dot_i + kappa_i s_i d_i^2`.
    fn pdr_feedback / pdr_feedback_baseline(
        x: &Sample,
        gains: &FeedbackGains,
        kappa: &[f64],
        s: &[f64],
        d: &[f64],
        tau: &mut [f64],
    ) {
        let n = tau.len();
        let (q, qr, qd, qdr) = (
            &x.q.as_slice()[..n],
            &x.q_ref.as_slice()[..n],
            &x.qd.as_slice()[..n],
            &x.qd_ref.as_slice()[..n],
        );
        let (kp, kd, kappa, s, d) = (
            &gains.kp.as_slice()[..n],
            &gains.kd.as_slice()[..n],
            &kappa[..n],
            &s[..n],
            &d[..n],
        );
        for i in 0..n {
            let (e, ed) = (q[i] - qr[i], qd[i] - qdr[i]);
            let di = d[i];
            tau[i] -= kp[i] * e + kd[i] * ed + kappa[i] * s[i] * di * di;
        }
    }
}

impl Controller for Pdr {
    fn torque(&mut self, x: &Sample, tau: &mut [f64]) {
        self.reference_and_sliding(x);
        self.bound.eval_into(
            x.q.as_slice(),
            x.qd.as_slice(),
            &self.qd_r,
            &self.qdd_r,
            &mut self.d,
        );
        let args = ModelTorqueArgs {
            q: x.q.as_slice(),
            qd: x.qd.as_slice(),
            v: &self.qd_r,
            a: &self.qdd_r,
        };
        self.nominal.model_torque_into(&mut self.ws, args, tau);
        pdr_feedback(x, &self.gains, &self.kappa, &self.s, &self.d, tau);
    }

    fn lyapunov(&mut self, x: &Sample) -> Option<f64> {
        self.reference_and_sliding(x);
        let kin = 0.5
            * self
                .nominal
                .inertia_form_into(&mut self.ws, x.q.as_slice(), &self.s);
        let pot: f64 = (0..self.s.len())
            .map(|i| {
                let e = x.q[i] - x.q_ref[i];
                0.5 * (self.gains.kp[i] + self.lambda[i] * self.gains.kd[i]) * e * e
            })
            .sum();
        Some(kin + pot)
    }

    fn gains(&self) -> FeedbackGains {
        self.gains.clone()
    }

    fn set_gains(&mut self, g: FeedbackGains) -> Result<()> {
        g.check("pdr", self.nominal.dof())?;
        self.gains = g;
        Ok(())
    }
}

/// Computed torque (paper Eq. 11, 14-15 without the robust term), the model-based baseline:
///
/// `tau = H^(q) (qdd_ref - Kd e_dot - Kp e) + C^(q, qd) qd + G^(q) + D^ qd`
pub struct ComputedTorque {
    nominal: Arc<Nominal>,
    gains: FeedbackGains,
    ws: NominalData,
    /// The commanded acceleration `qdd_ref - Kd e_dot - Kp e`, reused every step.
    acc: Vec<f64>,
}

impl ComputedTorque {
    pub fn new(nominal: Arc<Nominal>, gains: FeedbackGains) -> Result<Self> {
        let n = nominal.dof();
        gains.check("computed_torque", n)?;
        let ws = nominal.make_data();
        Ok(ComputedTorque {
            nominal,
            gains,
            ws,
            acc: vec![0.0; n],
        })
    }
}

impl Controller for ComputedTorque {
    fn torque(&mut self, x: &Sample, tau: &mut [f64]) {
        for i in 0..self.acc.len() {
            let (e, ed) = (x.q[i] - x.q_ref[i], x.qd[i] - x.qd_ref[i]);
            self.acc[i] = x.qdd_ref[i] - self.gains.kd[i] * ed - self.gains.kp[i] * e;
        }
        let args = ModelTorqueArgs {
            q: x.q.as_slice(),
            qd: x.qd.as_slice(),
            v: x.qd.as_slice(),
            a: &self.acc,
        };
        self.nominal.model_torque_into(&mut self.ws, args, tau);
    }

    fn gains(&self) -> FeedbackGains {
        self.gains.clone()
    }

    fn set_gains(&mut self, g: FeedbackGains) -> Result<()> {
        g.check("computed_torque", self.nominal.dof())?;
        self.gains = g;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::{TwoLink, TwoLinkParams};
    use nalgebra::DVector;

    fn torque_of(c: &mut dyn Controller, x: &Sample) -> DVector<f64> {
        let mut tau = vec![0.0; x.q.len()];
        c.torque(x, &mut tau);
        DVector::from_vec(tau)
    }

    fn nominal() -> Arc<Nominal> {
        Arc::new(Nominal::TwoLink(TwoLink::new(TwoLinkParams::paper())))
    }

    fn sample() -> Sample {
        let mut x = Sample::zeros(2);
        x.q = DVector::from_vec(vec![0.3, -0.2]);
        x.qd = DVector::from_vec(vec![0.5, 0.1]);
        x.q_ref = DVector::from_vec(vec![0.25, -0.1]);
        x.qd_ref = DVector::from_vec(vec![0.4, 0.3]);
        x.qdd_ref = DVector::from_vec(vec![-0.2, 0.6]);
        x
    }

    fn gains() -> FeedbackGains {
        FeedbackGains {
            kp: vec![10.0, 20.0],
            kd: vec![5.0, 3.0],
        }
    }

    #[test]
    fn pd_is_minus_kp_e_minus_kd_edot() {
        let mut c = Pd::new(gains(), None).unwrap();
        let t = torque_of(&mut c, &sample());
        assert!((t[0] - (-10.0 * 0.05 - 5.0 * 0.1)).abs() < 1e-15);
        assert!((t[1] - (-20.0 * -0.1 - 3.0 * -0.2)).abs() < 1e-15);
    }

    #[test]
    fn pdr_closed_loop_identity() {
        // On the nominal model, PDR makes H s_dot + C s = -Kp e - Kd e_dot - kappa s d^2:
        // check the law term by term at one state.
        let n = nominal();
        let bound = UncertaintyBound::uniform(2, 1.0, 0.5, 0.0);
        let mut c = Pdr::new(n.clone(), gains(), vec![5.0, 4.0], vec![0.7; 2], bound).unwrap();
        let x = sample();
        let tau = torque_of(&mut c, &x);
        let e = x.e();
        let ed = x.e_dot();
        let s = DVector::from_vec(vec![ed[0] + 5.0 * e[0], ed[1] + 4.0 * e[1]]);
        let qd_r = &x.qd_ref - DVector::from_vec(vec![5.0 * e[0], 4.0 * e[1]]);
        let qdd_r = &x.qdd_ref - DVector::from_vec(vec![5.0 * ed[0], 4.0 * ed[1]]);
        let d = 1.0 + 0.5 * x.qd.norm();
        let want = n.mass_matrix(&x.q) * qdd_r
            + n.coriolis_matrix(&x.q, &x.qd) * qd_r
            + n.gravity(&x.q)
            + n.damping() * &x.qd
            - DVector::from_vec(vec![10.0 * e[0] + 5.0 * ed[0], 20.0 * e[1] + 3.0 * ed[1]])
            - s * (0.7 * d * d);
        assert!((tau - want).amax() < 1e-12);
        assert!(c.lyapunov(&x).unwrap() > 0.0);
    }

    #[test]
    fn computed_torque_cancels_the_nominal_dynamics() {
        let n = nominal();
        let mut c = ComputedTorque::new(n.clone(), gains()).unwrap();
        let x = sample();
        let tau = torque_of(&mut c, &x);
        // Resulting acceleration on the nominal model: qdd = qdd_ref - Kd e_dot - Kp e.
        let qdd = n
            .mass_matrix(&x.q)
            .lu()
            .solve(&(tau - n.bias(&x.q, &x.qd) - n.damping() * &x.qd))
            .unwrap();
        let e = x.e();
        let ed = x.e_dot();
        assert!((qdd[0] - (x.qdd_ref[0] - 5.0 * ed[0] - 10.0 * e[0])).abs() < 1e-12);
        assert!((qdd[1] - (x.qdd_ref[1] - 3.0 * ed[1] - 20.0 * e[1])).abs() < 1e-12);
    }

    #[test]
    fn gains_must_be_positive_definite() {
        let bad = FeedbackGains {
            kp: vec![10.0, -1.0],
            kd: vec![5.0, 5.0],
        };
        let e = Pd::new(bad, None).err().unwrap();
        assert!(e.to_string().contains("pd.kp, joint 2 = -1"), "{e}");
        let nan = FeedbackGains {
            kp: vec![10.0, 1.0],
            kd: vec![f64::NAN, 5.0],
        };
        assert!(ComputedTorque::new(nominal(), nan).is_err());
        let short = FeedbackGains {
            kp: vec![10.0],
            kd: vec![5.0],
        };
        assert!(ComputedTorque::new(nominal(), short).is_err());
    }

    #[test]
    fn flat_gain_order_round_trips() {
        let g = gains();
        assert_eq!(g.to_flat(), vec![10.0, 5.0, 20.0, 3.0]);
        assert_eq!(FeedbackGains::from_flat(&g.to_flat()), g);
    }
}
