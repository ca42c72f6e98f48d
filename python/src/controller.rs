//! A Python controller in the closed loop, and the watch that lets Ctrl-C stop a built-in
//! one. Both keep the Python exception that stopped a run, so that it is raised again (a
//! KeyboardInterrupt as itself, anything else as the `__cause__` of a ControllerError).

use std::sync::{Arc, Mutex};

use cobot_track::control::external::show_time;
use cobot_track::control::{Controller, FeedbackGains, Sample};
use cobot_track::{Error, Result};
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

/// How often a run polls for Ctrl-C [control steps].
const SIGNAL_EVERY: u64 = 256;

/// Where a run leaves the Python exception that stopped it.
pub type Slot = Arc<Mutex<Option<PyErr>>>;

fn keep(slot: &Slot, e: PyErr) {
    if let Ok(mut s) = slot.lock() {
        s.get_or_insert(e);
    }
}

/// A user's controller: a callable `torque(t, q, qd, q_ref, qd_ref, qdd_ref) -> tau`, or an
/// object with such a `torque` method and, optionally, `reset()` (called before each run).
pub struct PyController {
    name: String,
    torque: Py<PyAny>,
    reset: Option<Py<PyAny>>,
    n: usize,
    slot: Slot,
    steps: u64,
}

impl PyController {
    /// Takes `obj` apart; a TypeError if it is neither a callable nor has `torque`.
    pub fn new(obj: &Bound<'_, PyAny>, n: usize, name: &str, slot: Slot) -> PyResult<Self> {
        let py = obj.py();
        // An attribute that is missing is None; one whose lookup raised (a property) raises.
        let attr = |name: &str| -> PyResult<Option<Bound<'_, PyAny>>> {
            match obj.getattr(name) {
                Ok(v) => Ok(Some(v)),
                Err(e) if e.is_instance_of::<pyo3::exceptions::PyAttributeError>(py) => Ok(None),
                Err(e) => Err(e),
            }
        };
        let method = attr("torque")?.filter(|m| m.is_callable());
        let (torque, reset) = match method {
            Some(m) => {
                let reset = attr("reset")?;
                if let Some(r) = reset.as_ref().filter(|r| !r.is_callable() && !r.is_none()) {
                    let ty = r.get_type().name()?.to_string();
                    return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                        "controller: its reset is a {ty}, not a method; give reset(self) or none"
                    )));
                }
                (
                    m.unbind(),
                    reset.filter(|r| !r.is_none()).map(Bound::unbind),
                )
            }
            None if obj.is_callable() => (obj.clone().unbind(), None),
            None => {
                let ty = obj.get_type().name()?.to_string();
                return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                    "controller: a {ty} object is neither callable nor has a torque() method; give \
                     a function torque(t, q, qd, q_ref, qd_ref, qdd_ref) -> tau, or an object with \
                     torque(...) (and optionally reset())"
                )));
            }
        };
        Ok(PyController {
            name: name.to_string(),
            torque,
            reset,
            n,
            slot,
            steps: 0,
        })
    }

    fn fail(&self, message: String) -> Error {
        Error::Controller {
            name: self.name.clone(),
            message,
        }
    }

    /// The exception as the run's error: its type and message, and the time.
    fn raised(&self, py: Python<'_>, e: PyErr, t: f64) -> Error {
        let ty = e
            .get_type(py)
            .name()
            .map(|n| n.to_string())
            .unwrap_or_else(|_| "exception".into());
        let msg = e.value(py).to_string();
        keep(&self.slot, e);
        let t = show_time(t);
        // PyO3's words when the controller touched the Scenario whose run() holds it.
        let hint =
            if ty == "RuntimeError" && msg.starts_with("Already") && msg.ends_with("borrowed") {
                " (the controller used the Scenario that is running it, which run() holds: read \
             sc.nominal, sc.n, sc.reference(...) and the like into variables before sc.run)"
            } else {
                ""
            };
        self.fail(format!("raised {ty} at t = {t} s: {msg}{hint}"))
    }

    fn call(&mut self, py: Python<'_>, x: &Sample, tau: &mut [f64]) -> Result<()> {
        self.steps += 1;
        if self.steps.is_multiple_of(SIGNAL_EVERY) {
            if let Err(e) = py.check_signals() {
                return Err(self.raised(py, e, x.t));
            }
        }
        let arr = |v: &nalgebra::DVector<f64>| PyArray1::from_slice(py, v.as_slice());
        let args = PyTuple::new(
            py,
            [
                x.t.into_pyobject(py)
                    .map(|v| v.into_any())
                    .expect("a float"),
                arr(&x.q).into_any(),
                arr(&x.qd).into_any(),
                arr(&x.q_ref).into_any(),
                arr(&x.qd_ref).into_any(),
                arr(&x.qdd_ref).into_any(),
            ],
        )
        .expect("a tuple");
        let out = match self.torque.call1(py, args) {
            Ok(v) => v.into_bound(py),
            Err(e) => return Err(self.raised(py, e, x.t)),
        };
        let t = show_time(x.t);
        let n = self.n;
        if let Ok(a) = out.extract::<PyReadonlyArray1<f64>>() {
            let v = a.as_array();
            if v.len() != n {
                return Err(self.wrong_length(v.len(), &t));
            }
            tau.iter_mut().zip(v.iter()).for_each(|(o, v)| *o = *v);
        } else if out
            .getattr("dtype")
            .and_then(|d| d.getattr("kind"))
            .and_then(|k| k.extract::<String>())
            .is_ok_and(|k| k == "c")
        {
            return Err(self.fail(format!(
                "returned complex torques at t = {t} s; torque(...) must return {n} real numbers"
            )));
        } else if let Ok(v) = out.extract::<Vec<f64>>() {
            if v.len() != n {
                return Err(self.wrong_length(v.len(), &t));
            }
            tau.copy_from_slice(&v);
        } else {
            let ty = out
                .get_type()
                .name()
                .map(|s| s.to_string())
                .unwrap_or_default();
            return Err(self.fail(format!(
                "returned a {ty} at t = {t} s; torque(...) must return {n} numbers (a 1-D numpy \
                 array or a list), one per joint"
            )));
        }
        if let Some(j) = tau.iter().position(|v| !v.is_finite()) {
            return Err(self.fail(format!(
                "returned a torque that is not finite at t = {t} s: joint {} = {}",
                j + 1,
                tau[j]
            )));
        }
        Ok(())
    }

    fn wrong_length(&self, got: usize, t: &str) -> Error {
        self.fail(format!(
            "returned {got} torques at t = {t} s; the arm has {} joints",
            self.n
        ))
    }
}

impl Controller for PyController {
    fn torque(&mut self, x: &Sample, tau: &mut [f64]) {
        if self.try_torque(x, tau).is_err() {
            tau.iter_mut().for_each(|t| *t = f64::NAN);
        }
    }

    fn try_torque(&mut self, x: &Sample, tau: &mut [f64]) -> Result<()> {
        Python::with_gil(|py| self.call(py, x, tau))
    }

    fn start(&mut self, _period: f64) -> Result<()> {
        self.steps = 0;
        let Some(r) = &self.reset else {
            return Ok(());
        };
        Python::with_gil(|py| match r.call0(py) {
            Ok(_) => Ok(()),
            Err(e) => Err(self.raised(py, e, 0.0)),
        })
    }

    fn gains(&self) -> FeedbackGains {
        FeedbackGains {
            kp: Vec::new(),
            kd: Vec::new(),
        }
    }

    fn set_gains(&mut self, _g: FeedbackGains) -> Result<()> {
        Err(self.fail("a Python controller has no gains the tool can set".into()))
    }
}

/// A built-in controller, watched for Ctrl-C every few hundred steps.
pub struct Watched<'a> {
    pub inner: &'a mut dyn Controller,
    pub slot: Slot,
    pub steps: u64,
}

impl Controller for Watched<'_> {
    fn torque(&mut self, x: &Sample, tau: &mut [f64]) {
        self.inner.torque(x, tau)
    }

    fn try_torque(&mut self, x: &Sample, tau: &mut [f64]) -> Result<()> {
        self.steps += 1;
        if self.steps.is_multiple_of(SIGNAL_EVERY) {
            if let Err(e) = Python::with_gil(|py| py.check_signals()) {
                keep(&self.slot, e);
                return Err(Error::msg("interrupted"));
            }
        }
        self.inner.try_torque(x, tau)
    }

    fn lyapunov(&mut self, x: &Sample) -> Option<f64> {
        self.inner.lyapunov(x)
    }

    fn start(&mut self, period: f64) -> Result<()> {
        self.inner.start(period)
    }

    fn finish(&mut self) -> Result<()> {
        self.inner.finish()
    }

    fn gains(&self) -> FeedbackGains {
        self.inner.gains()
    }

    fn set_gains(&mut self, g: FeedbackGains) -> Result<()> {
        self.inner.set_gains(g)
    }
}

/// The error of a run as a Python exception: the exception a Python controller raised (a
/// KeyboardInterrupt or other BaseException as itself, an Exception as the cause of a
/// ControllerError), or the library's error.
pub fn run_error(py: Python<'_>, slot: &Slot, e: Error) -> PyErr {
    let kept = slot.lock().ok().and_then(|mut s| s.take());
    let Some(orig) = kept else {
        return crate::errors::to_py(py, e);
    };
    let is_exception = orig.is_instance_of::<pyo3::exceptions::PyException>(py);
    if !is_exception {
        return orig;
    }
    let err = crate::errors::to_py(py, e);
    err.set_cause(py, Some(orig));
    err
}
