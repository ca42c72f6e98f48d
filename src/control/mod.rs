//! Tracking controllers. Each holds the nominal dynamics read-only (the plant-for-control,
//! kept apart from the simulated plant) and maps the measured state and the reference to
//! joint torques.
//!
//! Notation (SPEC section 3): `e = q - q_d`, `e_dot = qd - qd_d`, `S = diag(s_i) > 0`,
//! `qd_r = qd_d - S e`, `qdd_r = qdd_d - S e_dot`, `s = e_dot + S e`.

mod config;
mod laws;

pub use config::{BoundConfig, ControllerConfig, WhichGains};
pub use laws::{ComputedTorque, Pd, Pdr, UncertaintyBound};

use nalgebra::DVector;

use crate::error::{Error, Result};

/// One control instant: the measured state and the reference.
#[derive(Debug, Clone)]
pub struct Sample {
    pub t: f64,
    pub q: DVector<f64>,
    pub qd: DVector<f64>,
    pub q_d: DVector<f64>,
    pub qd_d: DVector<f64>,
    pub qdd_d: DVector<f64>,
}

impl Sample {
    pub fn zeros(n: usize) -> Self {
        let z = DVector::zeros(n);
        Sample {
            t: 0.0,
            q: z.clone(),
            qd: z.clone(),
            q_d: z.clone(),
            qd_d: z.clone(),
            qdd_d: z,
        }
    }

    /// Tracking error `e = q - q_d`.
    pub fn e(&self) -> DVector<f64> {
        &self.q - &self.q_d
    }

    /// Velocity error `e_dot = qd - qd_d`.
    pub fn e_dot(&self) -> DVector<f64> {
        &self.qd - &self.qd_d
    }
}

/// Diagonal feedback gains `Kp = diag(kp)`, `Kd = diag(kd)`, both positive definite.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeedbackGains {
    pub kp: Vec<f64>,
    pub kd: Vec<f64>,
}

impl FeedbackGains {
    /// Checks lengths and positivity; `key` names the gains in messages.
    pub fn check(&self, key: &str, n: usize) -> Result<()> {
        for (name, v) in [("kp", &self.kp), ("kd", &self.kd)] {
            check_positive_vec(&format!("{key}.{name}"), v, n)?;
        }
        Ok(())
    }

    /// The gains as one flat vector (kp1, kd1, kp2, kd2, ...), the order the tuner uses.
    pub fn to_flat(&self) -> Vec<f64> {
        self.kp
            .iter()
            .zip(&self.kd)
            .flat_map(|(p, d)| [*p, *d])
            .collect()
    }

    pub fn from_flat(v: &[f64]) -> Self {
        FeedbackGains {
            kp: v.iter().step_by(2).copied().collect(),
            kd: v.iter().skip(1).step_by(2).copied().collect(),
        }
    }
}

/// Checks a vector of `n` finite, strictly positive entries.
pub(crate) fn check_positive_vec(key: &str, v: &[f64], n: usize) -> Result<()> {
    if v.len() != n {
        return Err(Error::Config(format!(
            "{key} has {} entries but the arm has {n} joints",
            v.len()
        )));
    }
    if let Some(i) = v.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
        return Err(Error::Config(format!(
            "{key}[{i}] = {}: must be a finite number > 0 (gains are positive definite)",
            v[i]
        )));
    }
    Ok(())
}

/// A tracking controller.
pub trait Controller: Send {
    /// Joint torques for this sample.
    fn torque(&mut self, x: &Sample) -> DVector<f64>;
    /// The Lyapunov function `V = 1/2 s^T H s + 1/2 e^T (Kp + S Kd) e` (paper Eq. 30), for
    /// the controllers that define `s`.
    fn lyapunov(&self, _x: &Sample) -> Option<f64> {
        None
    }
    /// Current feedback gains.
    fn gains(&self) -> FeedbackGains;
    /// Replaces the feedback gains (checked positive definite).
    fn set_gains(&mut self, g: FeedbackGains) -> Result<()>;
}
