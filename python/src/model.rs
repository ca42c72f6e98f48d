//! The nominal model, what the controllers know: `H(q) qdd + C(q, qd) qd + G(q) + D qd = tau`.

use std::sync::{Arc, Mutex};

use cobot_track::dynamics::{Dynamics, ModelTorqueArgs, Nominal, NominalData};
use nalgebra::{DMatrix, DVector};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::prelude::*;

use crate::errors::raise;

/// A vector argument of `n` finite numbers (a numpy array or any sequence).
pub fn vector(py: Python<'_>, v: &Bound<'_, PyAny>, n: usize, what: &str) -> PyResult<Vec<f64>> {
    let out: Vec<f64> = if let Ok(a) = v.extract::<PyReadonlyArray1<f64>>() {
        a.as_array().iter().copied().collect()
    } else if let Ok(x) = v.extract::<Vec<f64>>() {
        x
    } else {
        let ty = v.get_type().name()?.to_string();
        return Err(raise(
            py,
            "StateError",
            format!("{what}: expected {n} numbers (a 1-D array or a list), got a {ty}"),
        ));
    };
    if out.len() != n {
        return Err(raise(
            py,
            "StateError",
            format!(
                "{what}: expected {n} numbers (one per joint), got {}",
                out.len()
            ),
        ));
    }
    if let Some(i) = out.iter().position(|x| !x.is_finite()) {
        return Err(raise(
            py,
            "StateError",
            format!("{what}[{i}] = {}: must be finite", out[i]),
        ));
    }
    Ok(out)
}

pub fn array1<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

pub fn array2<'py>(py: Python<'py>, m: &DMatrix<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]).into_pyarray(py)
}

/// The nominal model of a scenario (URDF or MJCF, reduced to the controlled joints):
/// numpy in, numpy out. Every vector has one entry per joint, in the order of `joints`.
#[pyclass(module = "cobot_track", name = "Model", frozen)]
pub struct Model {
    pub dynamics: Arc<Nominal>,
    ws: Mutex<NominalData>,
}

impl Model {
    pub fn new(dynamics: Arc<Nominal>) -> Self {
        let ws = Mutex::new(dynamics.make_data());
        Model { dynamics, ws }
    }

    fn v(&self, py: Python<'_>, x: &Bound<'_, PyAny>, what: &str) -> PyResult<DVector<f64>> {
        Ok(DVector::from_vec(vector(py, x, self.dynamics.dof(), what)?))
    }
}

#[pymethods]
impl Model {
    /// Number of joints N.
    #[getter]
    fn n(&self) -> usize {
        self.dynamics.dof()
    }

    /// Joint names, in the order of every vector.
    #[getter]
    fn joints(&self) -> Vec<String> {
        self.dynamics.joint_names()
    }

    /// The nominal viscous damping D, its diagonal (N,) [N m s/rad or N s/m].
    #[getter]
    fn damping<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let mut v = vec![0.0; self.dynamics.dof()];
        self.dynamics.damping_into(&mut v);
        array1(py, &v)
    }

    /// H(q), the joint-space inertia matrix (N, N), symmetric positive definite.
    fn mass_matrix<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = self.v(py, q, "q")?;
        Ok(array2(py, &self.dynamics.mass_matrix(&q)))
    }

    /// C(q, qd), the Coriolis matrix (N, N), with H_dot - 2 C skew-symmetric.
    fn coriolis<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (q, qd) = (self.v(py, q, "q")?, self.v(py, qd, "qd")?);
        Ok(array2(py, &self.dynamics.coriolis_matrix(&q, &qd)))
    }

    /// G(q), the gravity torques (N,), exactly as the built-in PD+g computes them.
    fn gravity<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.v(py, q, "q")?;
        let mut out = vec![0.0; q.len()];
        let mut ws = self.ws.lock().expect("the model's workspace");
        self.dynamics.gravity_into(&mut ws, q.as_slice(), &mut out);
        Ok(array1(py, &out))
    }

    /// The bias C(q, qd) qd + G(q) (N,), without damping (MuJoCo's qfrc_bias).
    fn bias<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (q, qd) = (self.v(py, q, "q")?, self.v(py, qd, "qd")?);
        Ok(array1(py, self.dynamics.bias(&q, &qd).as_slice()))
    }

    /// The one-pass model torque H(q) a + C(q, qd) v + G(q) + D qd (N,), exactly as the
    /// built-in PDR (v = qd_r, a = qdd_r) and computed torque (v = qd) compute it.
    fn model_torque<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        v: &Bound<'py, PyAny>,
        a: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.dynamics.dof();
        let (q, qd) = (vector(py, q, n, "q")?, vector(py, qd, n, "qd")?);
        let (v, a) = (vector(py, v, n, "v")?, vector(py, a, n, "a")?);
        let mut out = vec![0.0; n];
        let mut ws = self.ws.lock().expect("the model's workspace");
        let args = ModelTorqueArgs {
            q: &q,
            qd: &qd,
            v: &v,
            a: &a,
        };
        self.dynamics.model_torque_into(&mut ws, args, &mut out);
        Ok(array1(py, &out))
    }

    fn __repr__(&self) -> String {
        format!(
            "<cobot_track.Model: {} joints {:?}>",
            self.n(),
            self.joints()
        )
    }
}
