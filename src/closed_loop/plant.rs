//! The plant interface the closed loop drives (MuJoCo-free).

use crate::util::error::Result;

/// Joint positions and velocities.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
}

/// A plant driven by joint torques, stepped one control period at a time (zero-order hold).
pub trait Plant {
    fn dof(&self) -> usize;
    fn joint_names(&self) -> &[String];
    /// Control period [s].
    fn control_period(&self) -> f64;
    /// Simulated time [s].
    fn time(&self) -> f64;
    /// Resets to a state at t = 0 and restarts every random stream from the seed.
    fn reset(&mut self, q0: &[f64], qd0: &[f64]) -> Result<()>;
    /// The true state.
    fn true_state(&self) -> State;
    /// What the controller's sensors read (the true state plus any declared noise).
    fn measure(&mut self) -> State {
        let mut t = self.true_state();
        let mut m = t.clone();
        self.sense(&mut t, &mut m);
        m
    }
    /// Writes the true state and the measurement into `truth` and `measured` (sized to the
    /// arm), without allocating; advances the sensor-noise stream like `measure`.
    fn sense(&mut self, truth: &mut State, measured: &mut State);
    /// Holds `tau` for one control period; writes the torque actually applied (after the
    /// torque limits) into `applied`. Fails with `Error::Diverged` on a non-finite state or a
    /// MuJoCo instability warning.
    fn apply(&mut self, tau: &[f64], applied: &mut [f64]) -> Result<()>;
    /// Non-fatal simulator warnings raised since the last reset, with their times [s].
    fn take_warnings(&mut self) -> Vec<(f64, String)> {
        Vec::new()
    }
}
