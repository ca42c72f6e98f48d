//! The iteration cost the tuners minimise, accumulated step by step (docs/learning.md):
//! `Q = integral of sum_j (c1_j e_j^2 + c2_j e_dot_j^2) dt`, with the control effort
//! `integral of sum_j tau_j^2 dt` beside it. MuJoCo-free: a user's own loop feeds it.

use super::{Observer, StepRecord};
use crate::control::Sample;

/// Accumulates the iteration cost and the effort; keeps nothing per step.
#[derive(Debug, Clone)]
pub struct IterationCost {
    c1: Vec<f64>,
    c2: Vec<f64>,
    dt: f64,
    /// The tracking cost so far.
    pub q: f64,
    /// Integral of the applied torque squared, summed over the joints [N^2 m^2 s].
    pub effort: f64,
}

impl IterationCost {
    /// Weights of the position and velocity errors per joint; `dt` the control period [s].
    pub fn new(c1: &[f64], c2: &[f64], dt: f64) -> Self {
        IterationCost {
            c1: c1.to_vec(),
            c2: c2.to_vec(),
            dt,
            q: 0.0,
            effort: 0.0,
        }
    }

    /// Adds one control period of a sample and the torque applied over it.
    pub fn add(&mut self, x: &Sample, tau: &[f64]) {
        self.add_step(
            x.q.as_slice(),
            x.q_ref.as_slice(),
            x.qd.as_slice(),
            x.qd_ref.as_slice(),
            tau,
        );
    }

    /// [`IterationCost::add`] on slices.
    pub(crate) fn add_step(
        &mut self,
        q: &[f64],
        q_ref: &[f64],
        qd: &[f64],
        qd_ref: &[f64],
        tau: &[f64],
    ) {
        let mut acc = 0.0;
        for j in 0..q.len() {
            let e = q[j] - q_ref[j];
            let ed = qd[j] - qd_ref[j];
            acc += self.c1[j] * e * e + self.c2[j] * ed * ed;
        }
        self.q += acc * self.dt;
        let t2: f64 = tau.iter().map(|t| t * t).sum();
        self.effort += t2 * self.dt;
    }
}

/// The cost of a simulated run: the closed loop feeds it every step.
impl Observer for IterationCost {
    fn record(&mut self, r: &StepRecord) {
        self.add_step(r.q, r.q_ref, r.qd, r.qd_ref, r.tau);
    }

    fn wants_lyapunov(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cost_integrates_weighted_squared_errors_and_the_effort() {
        let mut c = IterationCost::new(&[2.0, 1.0], &[0.5, 0.0], 0.01);
        let mut x = Sample::zeros(2);
        x.q[0] = 0.1;
        x.qd[0] = -0.2;
        x.q_ref[1] = 0.3;
        c.add(&x, &[3.0, 4.0]);
        c.add(&x, &[3.0, 4.0]);
        let per_step = 2.0 * 0.01 + 0.5 * 0.04 + 0.09;
        assert!((c.q - 2.0 * per_step * 0.01).abs() < 1e-15, "{}", c.q);
        assert!((c.effort - 2.0 * 25.0 * 0.01).abs() < 1e-12, "{}", c.effort);
    }
}
