//! Tracking controllers. Each holds the nominal dynamics read-only (the plant-for-control,
//! kept apart from the simulated plant) and maps the measured state and the reference to
//! joint torques.
//!
//! Notation (docs/control.md#notation-and-units; paper Eqs. 13, 22): `e = q - q_ref`,
//! `e_dot = qd - qd_ref`, `S = diag(lambda_i) > 0` (the slope matrix; `s = [...]` in files),
//! `qd_r = qd_ref - S e`, `qdd_r = qdd_ref - S e_dot`, `s = e_dot + S e`.

pub mod bound;
mod build;
#[cfg(unix)]
pub mod external;
mod laws;

pub use crate::config::controller::{
    BoundConfig, BoundSpec, ControllerConfig, FeedbackGains, WhichGains,
};
pub use bound::{DerivedBound, RobustBound};
pub use build::DerivedInputs;
pub use laws::{ComputedTorque, Pd, Pdr, UncertaintyBound};

use nalgebra::DVector;

use crate::util::error::Result;
use crate::util::validate::{vector, Kind, Sign};

/// One control instant: the measured state and the reference.
#[derive(Debug, Clone)]
pub struct Sample {
    pub t: f64,
    pub q: DVector<f64>,
    pub qd: DVector<f64>,
    pub q_ref: DVector<f64>,
    pub qd_ref: DVector<f64>,
    pub qdd_ref: DVector<f64>,
}

impl Sample {
    pub fn zeros(n: usize) -> Self {
        let z = DVector::zeros(n);
        Sample {
            t: 0.0,
            q: z.clone(),
            qd: z.clone(),
            q_ref: z.clone(),
            qd_ref: z.clone(),
            qdd_ref: z,
        }
    }

    /// Tracking error `e = q - q_ref`.
    pub fn e(&self) -> DVector<f64> {
        &self.q - &self.q_ref
    }

    /// Velocity error `e_dot = qd - qd_ref`.
    pub fn e_dot(&self) -> DVector<f64> {
        &self.qd - &self.qd_ref
    }
}

impl FeedbackGains {
    /// Checks lengths and positivity; `key` names the gains in messages.
    pub fn check(&self, key: &str, n: usize) -> Result<()> {
        for (name, v) in [("kp", &self.kp), ("kd", &self.kd)] {
            check_positive_vec(&format!("{key}.{name}"), v, n)?;
        }
        Ok(())
    }
}

/// Checks a vector of `n` finite, strictly positive entries (gains are positive definite).
pub(crate) fn check_positive_vec(key: &str, v: &[f64], n: usize) -> Result<()> {
    vector(key, v, Some(n), Sign::Positive, Kind::Config)
}

/// A tracking controller.
pub trait Controller: Send {
    /// Joint torques for this sample, written into `tau` (one entry per joint). Called
    /// every control period: implementations allocate nothing.
    fn torque(&mut self, x: &Sample, tau: &mut [f64]);
    /// [`Controller::torque`] for a controller that can fail (a process that dies, a Python
    /// callback that raises, a torque of the wrong length or not finite): the closed loop
    /// calls this one, and an error ends the run.
    fn try_torque(&mut self, x: &Sample, tau: &mut [f64]) -> Result<()> {
        self.torque(x, tau);
        Ok(())
    }
    /// Called once before a run's first step, with the control period [s]: a controller
    /// with state of its own (a process, a Python object) starts or resets it here.
    fn start(&mut self, _period: f64) -> Result<()> {
        Ok(())
    }
    /// Called once after a run's last step, also after an early stop (divergence); an
    /// error fails the run.
    fn finish(&mut self) -> Result<()> {
        Ok(())
    }
    /// The Lyapunov function `V = 1/2 s^T H s + 1/2 e^T (Kp + S Kd) e` (paper Eq. 30), for
    /// the controllers that define `s`.
    fn lyapunov(&mut self, _x: &Sample) -> Option<f64> {
        None
    }
    /// Current feedback gains.
    fn gains(&self) -> FeedbackGains;
    /// Replaces the feedback gains (checked positive definite).
    fn set_gains(&mut self, g: FeedbackGains) -> Result<()>;
}
