//! Scenarios and run results.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use cobot_track::config::scenario::ScenarioConfig;
use cobot_track::dynamics::Dynamics as _;
use cobot_track::learning::Learner;
use cobot_track::scenario::{ControllerRun, Scenario};
use cobot_track::sim::inventory::inventory;
use cobot_track::sim::Plant as _;
use cobot_track::util::output::Staging;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::controller::{run_error, PyController, Slot, Watched};
use crate::errors::{raise, IntoPy};
use crate::model::{array1, Model};

/// Where a scenario came from, to build it again (plants of its sweep, tuning problems).
#[derive(Clone)]
pub enum Source {
    File(PathBuf),
    Text { text: String, dir: PathBuf },
}

impl Source {
    pub fn config(&self) -> cobot_track::Result<(ScenarioConfig, PathBuf)> {
        match self {
            Source::File(p) => ScenarioConfig::load(p),
            Source::Text { text, dir } => {
                let c = ScenarioConfig::parse(Path::new("<string>"), text)?;
                Ok((c, dir.clone()))
            }
        }
    }

    fn label(&self) -> String {
        match self {
            Source::File(p) => p.display().to_string(),
            Source::Text { .. } => "<string>".into(),
        }
    }

    pub fn build(&self) -> cobot_track::Result<Scenario> {
        let (mut c, dir) = self.config()?;
        if c.name.is_empty() {
            c.name = "scenario".into();
        }
        let label = self.label();
        c.build(&dir)
            .map_err(|e| e.map_config(|m| format!("{label}: {m}")))
    }
}

/// `(q_ref, qd_ref, qdd_ref)` at one time.
pub type Refs<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
);

pub fn reference_at<'py>(py: Python<'py>, sc: &Scenario, t: f64) -> Refs<'py> {
    let n = sc.plant.dof();
    let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    sc.reference.eval(t, &mut q, &mut qd, &mut qdd);
    (array1(py, &q), array1(py, &qd), array1(py, &qdd))
}

fn json_to_py(py: Python<'_>, v: &serde_json::Value) -> PyResult<PyObject> {
    let text = serde_json::to_string(v).map_err(|e| raise(py, "Error", e.to_string()))?;
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}

/// Rows of a row-major signal as an (steps, N) array.
fn rows<'py>(py: Python<'py>, v: &[f64], n: usize) -> PyResult<PyObject> {
    let a = array1(py, v);
    let steps = v.len().checked_div(n).unwrap_or(0);
    Ok(a.call_method1("reshape", ((steps, n),))?.unbind())
}

/// One controller's run: the arrays have one row per control step.
#[pyclass(module = "cobot_track", name = "RunResult", frozen)]
#[allow(non_snake_case)]
pub struct RunResult {
    pub run: ControllerRun,
    /// The scenario the run was made on (a hash of its resolved form), so that a result is
    /// saved or checked only with that scenario.
    pub origin: u64,
    /// The controller's name.
    #[pyo3(get)]
    name: String,
    /// Time of each control step (steps,) [s].
    #[pyo3(get)]
    t: PyObject,
    /// True joint positions and velocities (steps, N).
    #[pyo3(get)]
    q: PyObject,
    #[pyo3(get)]
    qd: PyObject,
    /// The reference and its derivatives (steps, N).
    #[pyo3(get)]
    q_ref: PyObject,
    #[pyo3(get)]
    qd_ref: PyObject,
    #[pyo3(get)]
    qdd_ref: PyObject,
    /// The torque applied over each step (after the torque limits) (steps, N).
    #[pyo3(get)]
    tau: PyObject,
    /// The torque the controller asked for (steps, N).
    #[pyo3(get)]
    tau_cmd: PyObject,
    /// Tracking error e = q - q_ref (steps, N).
    #[pyo3(get)]
    e: PyObject,
    /// The Lyapunov function of paper Eq. 30 (steps,), for PDR / PDRF; None otherwise.
    #[pyo3(get)]
    V: PyObject,
    /// This controller's entry of metrics.json (a dict).
    #[pyo3(get)]
    metrics: PyObject,
    /// None, or {"time": s, "reason": "..."} when the run stopped early.
    #[pyo3(get)]
    diverged: PyObject,
}

/// What identifies a scenario's runs: a hash of its resolved form (the resolved TOML, which
/// names its models, plant, perturbations, reference and controllers).
fn origin(sc: &Scenario) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    sc.resolved_toml().unwrap_or_default().hash(&mut h);
    sc.config.name.hash(&mut h);
    h.finish()
}

/// Refuses results made on another scenario (their numbers would be filed under this one's
/// name, resolved scenario and inventory).
fn same_scenario(
    py: Python<'_>,
    sc: &Scenario,
    what: &str,
    results: &[Py<RunResult>],
) -> PyResult<()> {
    let here = origin(sc);
    for r in results {
        let r = r.get();
        if r.origin != here {
            return Err(raise(
                py,
                "ConfigError",
                format!(
                    "{what}(): result {:?} was made on another scenario than {:?}; save or check \
                     a result with the scenario that ran it",
                    r.name, sc.config.name
                ),
            ));
        }
    }
    Ok(())
}

impl RunResult {
    fn new(py: Python<'_>, sc: &Scenario, run: ControllerRun) -> PyResult<Self> {
        let log = &run.log;
        let n = log.n;
        let e: Vec<f64> = log.q.iter().zip(&log.q_ref).map(|(a, b)| a - b).collect();
        let mut qdd = Vec::with_capacity(log.q.len());
        let (mut a, mut b, mut c) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for &t in &log.t {
            sc.reference.eval(t, &mut a, &mut b, &mut c);
            qdd.extend_from_slice(&c);
        }
        let v = if log.lyapunov.iter().any(Option::is_some) {
            let v: Vec<f64> = log.lyapunov.iter().map(|x| x.unwrap_or(f64::NAN)).collect();
            array1(py, &v).into_any().unbind()
        } else {
            py.None()
        };
        let doc = cobot_track::present::tables::metrics_document(sc, std::slice::from_ref(&run));
        let metrics = json_to_py(py, &doc["controllers"][&run.name])?;
        let diverged = match &run.diverged {
            Some(d) => {
                let dct = PyDict::new(py);
                dct.set_item("time", d.time)?;
                dct.set_item("reason", &d.reason)?;
                dct.into_any().unbind()
            }
            None => py.None(),
        };
        Ok(RunResult {
            origin: origin(sc),
            name: run.name.clone(),
            t: array1(py, &log.t).into_any().unbind(),
            q: rows(py, &log.q, n)?,
            qd: rows(py, &log.qd, n)?,
            q_ref: rows(py, &log.q_ref, n)?,
            qd_ref: rows(py, &log.qd_ref, n)?,
            qdd_ref: rows(py, &qdd, n)?,
            tau: rows(py, &log.tau, n)?,
            tau_cmd: rows(py, &log.tau_cmd, n)?,
            e: rows(py, &e, n)?,
            V: v,
            metrics,
            diverged,
            run,
        })
    }
}

#[pymethods]
impl RunResult {
    /// Number of control steps logged.
    fn __len__(&self) -> usize {
        self.run.log.len()
    }

    /// The run's CSV, exactly as `cobot-track run` writes `<name>.csv`.
    fn to_csv(&self) -> String {
        self.run.log.to_csv()
    }

    fn __repr__(&self) -> String {
        let how = match &self.run.diverged {
            Some(d) => format!("diverged at t = {} s", d.time),
            None => "completed".into(),
        };
        format!(
            "<cobot_track.RunResult {}: {} steps, {how}>",
            self.name,
            self.run.log.len()
        )
    }
}

/// A scenario: an arm, its nominal model, a perturbed MuJoCo plant, a reference and the
/// controllers it declares. Load one with `cobot_track.load(path)` or `loads(text)`.
#[pyclass(module = "cobot_track", name = "Scenario", unsendable)]
pub struct PyScenario {
    pub sc: Scenario,
    pub source: Source,
}

/// Checks a name a result is written under (it names files).
fn check_label(py: Python<'_>, name: &str) -> PyResult<()> {
    let ok = !name.is_empty()
        && name.len() <= 64
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if ok {
        Ok(())
    } else {
        Err(raise(
            py,
            "ConfigError",
            format!(
                "name = {name:?}: use 1 to 64 letters, digits, '_' or '-' (it names output files)"
            ),
        ))
    }
}

impl PyScenario {
    pub fn open(py: Python<'_>, source: Source) -> PyResult<Self> {
        let sc = source.build().py(py)?;
        Ok(PyScenario { sc, source })
    }

    fn run_builtin(&mut self, py: Python<'_>, name: &str) -> PyResult<RunResult> {
        let Some(k) = self.sc.controller_index(name) else {
            return Err(raise(
                py,
                "ConfigError",
                format!(
                    "no controller named {name:?} in the scenario; it has {:?}",
                    self.controllers()
                ),
            ));
        };
        let slot: Slot = Arc::new(Mutex::new(None));
        let (label, mut ctrl) = self.sc.controllers.remove(k);
        let mut watched = Watched {
            inner: ctrl.as_mut(),
            slot: slot.clone(),
            steps: 0,
        };
        let run = self.sc.run_with(&label, &mut watched);
        self.sc.controllers.insert(k, (label, ctrl));
        let run = run.map_err(|e| run_error(py, &slot, e))?;
        RunResult::new(py, &self.sc, run)
    }

    fn run_python(
        &mut self,
        py: Python<'_>,
        obj: &Bound<'_, PyAny>,
        name: &str,
    ) -> PyResult<RunResult> {
        check_label(py, name)?;
        let slot: Slot = Arc::new(Mutex::new(None));
        let mut ctrl = PyController::new(obj, self.sc.plant.dof(), name, slot.clone())?;
        let run = self
            .sc
            .run_with(name, &mut ctrl)
            .map_err(|e| run_error(py, &slot, e))?;
        RunResult::new(py, &self.sc, run)
    }
}

#[pymethods]
impl PyScenario {
    /// The scenario's name.
    #[getter]
    fn name(&self) -> String {
        self.sc.config.name.clone()
    }

    /// The names of the controllers the scenario declares, in its order.
    #[getter]
    fn controllers(&self) -> Vec<String> {
        self.sc.controllers.iter().map(|(n, _)| n.clone()).collect()
    }

    /// The controlled joints' names, in the order of every vector.
    #[getter]
    fn joints(&self) -> Vec<String> {
        self.sc.nominal.joint_names()
    }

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

    /// Duration of a run [s].
    #[getter]
    fn duration(&self) -> f64 {
        self.sc.options.duration
    }

    /// Control steps of a run.
    #[getter]
    fn steps(&self) -> usize {
        self.sc.steps()
    }

    /// A joint position beyond this magnitude counts as divergence [rad or m].
    #[getter]
    fn angle_limit(&self) -> f64 {
        self.sc.options.angle_limit
    }

    /// The initial state (q0, qd0).
    #[getter]
    fn initial<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        (
            array1(py, &self.sc.options.q0),
            array1(py, &self.sc.options.qd0),
        )
    }

    /// The torque limit of each joint (inf where none) [N m or N].
    #[getter]
    fn torque_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, self.sc.plant.torque_limits())
    }

    /// The folder relative paths of the scenario resolve against.
    #[getter]
    fn dir(&self) -> String {
        self.sc.dir.display().to_string()
    }

    /// The nominal model: what the controllers know.
    #[getter]
    fn nominal(&self) -> Model {
        Model::new(self.sc.nominal.clone())
    }

    /// Controller `name`'s resolved settings (gains a bandwidth rule gave included), a dict.
    fn controller_settings(&self, py: Python<'_>, name: &str) -> PyResult<PyObject> {
        let Some(k) = self.sc.controller_index(name) else {
            return Err(raise(
                py,
                "ConfigError",
                format!(
                    "no controller named {name:?}; the scenario has {:?}",
                    self.controllers()
                ),
            ));
        };
        let v = serde_json::to_value(&self.sc.config.controllers[k])
            .map_err(|e| raise(py, "Error", e.to_string()))?;
        json_to_py(py, &v)
    }

    /// The reference `(q_ref, qd_ref, qdd_ref)` at time `t` [s].
    fn reference<'py>(&self, py: Python<'py>, t: f64) -> Refs<'py> {
        reference_at(py, &self.sc, t)
    }

    /// Runs one controller from the initial state: a built-in one by `name`, or yours with
    /// `controller=` (a callable `torque(t, q, qd, q_ref, qd_ref, qdd_ref) -> tau`, or an
    /// object with `torque(...)` and optionally `reset()`), named `name` in the result
    /// (default "python"). Same plant, control period, torque limits, noise, disturbances,
    /// logging, metrics and divergence detection as `cobot-track run`.
    #[pyo3(signature = (name=None, *, controller=None))]
    fn run(
        &mut self,
        py: Python<'_>,
        name: Option<String>,
        controller: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<RunResult> {
        match (name, controller) {
            (Some(n), None) => self.run_builtin(py, &n),
            (n, Some(c)) => self.run_python(py, c, n.as_deref().unwrap_or("python")),
            (None, None) => Err(raise(
                py,
                "ConfigError",
                format!(
                    "run(): give a controller name (one of {:?}) or controller=your_controller",
                    self.controllers()
                ),
            )),
        }
    }

    /// Runs every controller the scenario declares, in its order.
    fn run_all(&mut self, py: Python<'_>) -> PyResult<Vec<RunResult>> {
        self.controllers()
            .iter()
            .map(|n| self.run_builtin(py, n))
            .collect()
    }

    /// Writes `results` as a run folder at `out`, as `cobot-track run` does (metrics.json,
    /// one CSV per controller, the resolved scenario, the inventory, figures, report.md and
    /// report.html); staged and renamed into place, so a failure leaves nothing. An existing
    /// `out` is replaced only with `force=True`. Returns the folder written.
    #[pyo3(signature = (out, results, force=false))]
    fn save(
        &self,
        py: Python<'_>,
        out: PathBuf,
        results: Vec<Py<RunResult>>,
        force: bool,
    ) -> PyResult<String> {
        same_scenario(py, &self.sc, "save", &results)?;
        let runs: Vec<ControllerRun> = results.iter().map(|r| r.get().run.clone()).collect();
        if runs.is_empty() {
            return Err(raise(
                py,
                "ConfigError",
                "save(): give at least one result".into(),
            ));
        }
        for (i, r) in runs.iter().enumerate() {
            if runs[..i].iter().any(|o| o.name == r.name) {
                return Err(raise(
                    py,
                    "ConfigError",
                    format!("save(): two results are named {:?}; name your controller's run with run(name, controller=...)", r.name),
                ));
            }
        }
        let inputs = self.inputs();
        let refs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
        let staging = Staging::create(&out, force, "run", &refs).py(py)?;
        let inv = inventory(&self.sc.chain, &self.sc.plant);
        cobot_track::pipeline::run::write_runs(&self.sc, &runs, &inv, &staging, "").py(py)?;
        let dir = staging.commit().py(py)?;
        Ok(dir.display().to_string())
    }

    /// Compares `results`' metrics with the golden file `baseline/<scenario name>.json` (a
    /// run folder's metrics.json), under `baseline/tolerances.toml` or the defaults, as
    /// `cobot-track check` does. Returns the comparison table; raises CheckFailed (with the
    /// table) when a metric left its tolerance or a divergence status changed.
    fn check(
        &self,
        py: Python<'_>,
        results: Vec<Py<RunResult>>,
        baseline: PathBuf,
    ) -> PyResult<String> {
        same_scenario(py, &self.sc, "check", &results)?;
        let runs: Vec<ControllerRun> = results.iter().map(|r| r.get().run.clone()).collect();
        let now = cobot_track::present::tables::metrics_document(&self.sc, &runs);
        let name = self.sc.config.name.clone();
        let golden_path = baseline.join(format!("{name}.json"));
        let golden = cobot_track::pipeline::check::read_golden(&golden_path, &name).py(py)?;
        let tol = cobot_track::study::golden::Tolerances::load(&baseline).py(py)?;
        let rows = cobot_track::study::golden::compare(&name, &golden, &now, &tol);
        let table = cobot_track::study::golden::table(&rows);
        if rows.iter().any(|r| !r.passed) {
            return Err(raise(py, "CheckFailed", table));
        }
        Ok(table)
    }

    /// The scenario's plant (`sample=None`), or sample `i` of its `[sweep]` (the plant
    /// `cobot-track sweep` runs as sample i), for a loop of your own.
    #[pyo3(signature = (sample=None))]
    fn plant(&self, py: Python<'_>, sample: Option<usize>) -> PyResult<crate::plant::PyPlant> {
        let sc = match sample {
            None => self.source.build().py(py)?,
            Some(i) => {
                let Some(sweep) = &self.sc.config.sweep else {
                    return Err(raise(
                        py,
                        "ConfigError",
                        format!(
                            "plant(sample={i}): the scenario has no [sweep] to draw plants from"
                        ),
                    ));
                };
                sweep.check(&self.sc.config.plant).py(py)?;
                let (c, _) = cobot_track::sweep::sample_config(&self.sc.config, sweep, i).py(py)?;
                c.build(&self.sc.dir).py(py)?
            }
        };
        let mut p = crate::plant::PyPlant::new(sc, sample);
        p.reset_default(py)?;
        Ok(p)
    }

    /// The scenario's `[learning]` problem for a tuner of your choice: see TuningProblem.
    /// `controller` names the learning controller (default: `learning.controller`).
    #[pyo3(signature = (controller=None))]
    fn tuning_problem(
        &self,
        py: Python<'_>,
        controller: Option<String>,
    ) -> PyResult<crate::tune::TuningProblem> {
        let (mut c, dir) = self.source.config().py(py)?;
        if let (Some(name), Some(l)) = (&controller, c.learning.as_mut()) {
            l.controller = name.clone();
        }
        let sc = c.build(&dir).py(py)?;
        let learner = Learner::new(sc).py(py)?;
        crate::tune::TuningProblem::new(py, learner)
    }

    /// Tunes the parameters `x` of your controller with one of the tool's tuners:
    /// `factory(x)` makes the controller (a callable or an object with `torque`) for the
    /// tuner's probe `x`; each iteration runs it once and scores the run with the learning
    /// cost Q of the scenario's `[learning]` weights c1, c2 (ones without `[learning]`).
    /// `scheme` is "es", "spsa", "cmaes" or "bo" (default: SPSA); `es` is a dict of
    /// `[learning.es]` settings for es and spsa (default: SPSA, additive, log cost),
    /// `settings` one of `[learning.cmaes]` or `[learning.bo]` settings for those (they
    /// search the log box, so `lower` > 0); `lower`, `upper` are the box. Returns a dict: `x` (the tuner's estimate), `best_x`,
    /// `best_cost`, `names` and `history` (one dict per iteration: x, cost; NaN if diverged).
    #[pyo3(signature = (factory, x0, lower, upper, *, iterations=50, es=None, names=None, scheme=None, settings=None))]
    #[allow(clippy::too_many_arguments)]
    fn tune(
        &mut self,
        py: Python<'_>,
        factory: &Bound<'_, PyAny>,
        x0: Vec<f64>,
        lower: Vec<f64>,
        upper: Vec<f64>,
        iterations: i64,
        es: Option<&Bound<'_, PyAny>>,
        names: Option<Vec<String>>,
        scheme: Option<String>,
        settings: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyObject> {
        let json = |d: Option<&Bound<'_, PyAny>>| -> PyResult<Option<String>> {
            match d {
                Some(d) => Ok(Some(
                    py.import("json")?
                        .call_method1("dumps", (d,))?
                        .extract::<String>()?,
                )),
                None => Ok(None),
            }
        };
        let (es, settings) = (json(es)?, json(settings)?);
        let iterations = crate::tune::iteration_count(py, iterations)?;
        let args = crate::tune::TuneArgs {
            factory,
            x0,
            lower,
            upper,
            iterations,
            es,
            scheme,
            settings,
            names,
        };
        crate::tune::tune_controller(py, &mut self.sc, args)
    }

    fn __repr__(&self) -> String {
        format!(
            "<cobot_track.Scenario {:?}: {} joints, controllers {:?}>",
            self.name(),
            self.n(),
            self.controllers()
        )
    }
}

impl PyScenario {
    /// The files the scenario reads (an output may not overwrite them).
    fn inputs(&self) -> Vec<PathBuf> {
        let path = match &self.source {
            Source::File(p) => p.clone(),
            Source::Text { dir, .. } => dir.join("<string>"),
        };
        cobot_track::pipeline::scenario_inputs(&path, &self.sc.config, &self.sc.dir)
    }
}

/// Registers the classes of this file.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyScenario>()?;
    m.add_class::<RunResult>()?;
    let _ = PyList::empty(m.py());
    Ok(())
}
