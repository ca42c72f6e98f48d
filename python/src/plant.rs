//! The scenario's perturbed MuJoCo plant, for users who write their own loop.

use cobot_track::scenario::Scenario;
use cobot_track::sim::{Plant as _, State};
use numpy::PyArray1;
use pyo3::prelude::*;

use crate::errors::{raise, IntoPy};
use crate::model::{array1, vector};

/// `(t, q, qd)`: a time and a measured state, as numpy arrays.
type Measured<'py> = (f64, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// A plant of a scenario: its own, or one drawn from its `[sweep]`. Each `step(tau)` holds
/// `tau` for one control period (zero-order hold, torque limits, disturbances, noise, as in
/// a run) and returns the measured state at the next control instant.
#[pyclass(module = "cobot_track", name = "Plant", unsendable)]
pub struct PyPlant {
    sc: Scenario,
    truth: State,
    measured: State,
    applied: Vec<f64>,
    /// Control steps since the reset: the time is `k * control_period`, as in a run.
    k: u64,
    /// The sweep sample this plant was drawn from (None: the scenario's own).
    #[pyo3(get)]
    sample: Option<usize>,
}

impl PyPlant {
    pub fn new(sc: Scenario, sample: Option<usize>) -> Self {
        let n = sc.plant.dof();
        let zero = State {
            q: vec![0.0; n],
            qd: vec![0.0; n],
        };
        PyPlant {
            sc,
            truth: zero.clone(),
            measured: zero,
            applied: vec![0.0; n],
            k: 0,
            sample,
        }
    }

    fn t(&self) -> f64 {
        self.k as f64 * self.sc.plant.control_period()
    }

    /// Resets to the scenario's initial state.
    pub fn reset_default(&mut self, py: Python<'_>) -> PyResult<()> {
        let (q0, qd0) = (self.sc.options.q0.clone(), self.sc.options.qd0.clone());
        self.sc.plant.reset(&q0, &qd0).py(py)?;
        self.k = 0;
        self.sc.plant.sense(&mut self.truth, &mut self.measured);
        Ok(())
    }

    /// `(t, concat(q, qd, q_ref, qd_ref, e), sum e^2 + w sum e_dot^2)` now.
    fn observation(&self, w: f64) -> (f64, Vec<f64>, f64) {
        let n = self.sc.plant.dof();
        let t = self.t();
        let mut obs = vec![0.0; 5 * n];
        let (q, qd) = (&self.measured.q, &self.measured.qd);
        obs[..n].copy_from_slice(q);
        obs[n..2 * n].copy_from_slice(qd);
        let (mut qr, mut qdr, mut qddr) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        self.sc.reference.eval(t, &mut qr, &mut qdr, &mut qddr);
        obs[2 * n..3 * n].copy_from_slice(&qr);
        obs[3 * n..4 * n].copy_from_slice(&qdr);
        let mut cost = 0.0;
        for j in 0..n {
            let (e, ed) = (q[j] - qr[j], qd[j] - qdr[j]);
            obs[4 * n + j] = e;
            cost += e * e + w * ed * ed;
        }
        (t, obs, cost)
    }

    fn now<'py>(&self, py: Python<'py>) -> Measured<'py> {
        (
            self.t(),
            array1(py, &self.measured.q),
            array1(py, &self.measured.qd),
        )
    }
}

#[pymethods]
impl PyPlant {
    /// Number of joints N.
    #[getter]
    fn n(&self) -> usize {
        self.sc.plant.dof()
    }

    /// Control period [s].
    #[getter]
    fn control_period(&self) -> f64 {
        self.sc.plant.control_period()
    }

    /// Time [s]: control steps since the reset times the control period, as in a run.
    #[getter]
    fn time(&self) -> f64 {
        self.t()
    }

    /// Control steps of the scenario's duration.
    #[getter]
    fn steps(&self) -> usize {
        self.sc.steps()
    }

    /// The torque limit of each joint (inf where none) [N m or N].
    #[getter]
    fn torque_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, self.sc.plant.torque_limits())
    }

    /// The torque applied over the last step (after the torque limits).
    #[getter]
    fn applied<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, &self.applied)
    }

    /// Resets to the scenario's initial state (or `q0`, `qd0`) at t = 0, restarting every
    /// random stream from its seed; returns the measured `(t, q, qd)`.
    #[pyo3(signature = (q0=None, qd0=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        q0: Option<&Bound<'py, PyAny>>,
        qd0: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Measured<'py>> {
        let n = self.n();
        let q0 = match q0 {
            Some(v) => vector(py, v, n, "q0")?,
            None => self.sc.options.q0.clone(),
        };
        let qd0 = match qd0 {
            Some(v) => vector(py, v, n, "qd0")?,
            None => self.sc.options.qd0.clone(),
        };
        self.sc.plant.reset(&q0, &qd0).py(py)?;
        self.k = 0;
        self.applied.iter_mut().for_each(|a| *a = 0.0);
        self.sc.plant.sense(&mut self.truth, &mut self.measured);
        Ok(self.now(py))
    }

    /// Holds `tau` (N,) for one control period; returns the measured `(t, q, qd)` after it.
    /// Raises DivergedError when the simulation diverges.
    fn step<'py>(&mut self, py: Python<'py>, tau: &Bound<'py, PyAny>) -> PyResult<Measured<'py>> {
        let tau = vector(py, tau, self.n(), "tau")?;
        self.sc.plant.apply(&tau, &mut self.applied).py(py)?;
        self.k += 1;
        self.sc.plant.sense(&mut self.truth, &mut self.measured);
        Ok(self.now(py))
    }

    /// For environments: holds `tau` for one control period and returns `(t, obs, reward,
    /// beyond)` in one call: `obs = concat(q, qd, q_ref, qd_ref, e)` of the measured state
    /// and the reference at the new time, `reward = -dt * sum_i (e_i^2 + w_v e_dot_i^2)`,
    /// `beyond`: a joint passed the scenario's angle limit. Raises DivergedError.
    fn step_observed<'py>(
        &mut self,
        py: Python<'py>,
        tau: &Bound<'py, PyAny>,
        velocity_weight: f64,
    ) -> PyResult<(f64, Bound<'py, PyArray1<f64>>, f64, bool)> {
        if !(velocity_weight.is_finite() && velocity_weight >= 0.0) {
            return Err(raise(
                py,
                "ConfigError",
                format!(
                    "step_observed: velocity_weight = {velocity_weight}: must be a number >= 0"
                ),
            ));
        }
        let tau = vector(py, tau, self.n(), "tau")?;
        self.sc.plant.apply(&tau, &mut self.applied).py(py)?;
        self.k += 1;
        self.sc.plant.sense(&mut self.truth, &mut self.measured);
        let (t, obs, cost) = self.observation(velocity_weight);
        let limit = self.sc.options.angle_limit;
        let beyond = self.truth.q.iter().any(|q| q.abs() > limit);
        let dt = self.sc.plant.control_period();
        Ok((t, array1(py, &obs), -dt * cost, beyond))
    }

    /// For environments: `(t, obs)` now, as `step_observed` gives it.
    fn observe<'py>(&self, py: Python<'py>) -> (f64, Bound<'py, PyArray1<f64>>) {
        let (t, obs, _) = self.observation(0.0);
        (t, array1(py, &obs))
    }

    /// The true (noise-free) state `(q, qd)` now.
    fn true_state<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        (array1(py, &self.truth.q), array1(py, &self.truth.qd))
    }

    /// The reference `(q_ref, qd_ref, qdd_ref)` at time `t`.
    fn reference<'py>(&self, py: Python<'py>, t: f64) -> crate::scenario::Refs<'py> {
        crate::scenario::reference_at(py, &self.sc, t)
    }

    fn __repr__(&self) -> String {
        match self.sample {
            Some(i) => format!(
                "<cobot_track.Plant: sweep sample {i}, t = {} s>",
                self.time()
            ),
            None => format!(
                "<cobot_track.Plant: the scenario's own, t = {} s>",
                self.time()
            ),
        }
    }
}
