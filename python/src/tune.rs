//! A scenario's `[learning]` problem for tuners written in Python (cmaes, optuna,
//! scikit-optimize, ...): the start gains, the learning box, and the cost `learn` computes.

use cobot_track::control::FeedbackGains;
use cobot_track::learning::{EffortPrice, Learner};
use numpy::PyArray1;
use pyo3::prelude::*;

use crate::errors::{raise, IntoPy};
use crate::model::{array1, vector};

/// The gains of the scenario's learning controller as a parameter vector
/// `x = (kp1, kd1, kp2, kd2, ...)`, with the cost of one learning episode.
///
/// `cost(x)` runs the closed loop with those gains on the learning plants (the scenario's
/// own, or `learning.plants` drawn from `[sweep]`) and returns the cost exactly as
/// `cobot-track learn` computes it for them: the tracking cost Q of `learning.c1, c2`, plus
/// the price of effort when `learning.effort_weight > 0` (priced by one run of the start
/// gains, as learn does), combined over the plants by `learning.risk`. The noise seed is the
/// scenario's (learn's `vary_seed` reseeding per iteration is not applied). A run that
/// diverges gives NaN; an x that is not a valid gain vector (wrong length, not finite, not
/// positive) raises ValueError (ConfigError). x outside `[lower, upper]` is evaluated all
/// the same: the box is the tuner's to respect.
#[pyclass(module = "cobot_track", name = "TuningProblem", unsendable)]
pub struct TuningProblem {
    learner: Learner,
    x0: Vec<f64>,
    price: Option<EffortPrice>,
    /// Cost calls so far.
    #[pyo3(get)]
    episodes: u64,
}

impl TuningProblem {
    pub fn new(py: Python<'_>, learner: Learner) -> PyResult<Self> {
        let ctrl = &learner.config().controller;
        let sc = learner.scenario();
        let k = sc.controller_index(ctrl).expect("the learner checked it");
        let x0 = sc.controllers[k].1.gains().to_flat();
        let _ = py;
        Ok(TuningProblem {
            learner,
            x0,
            price: None,
            episodes: 0,
        })
    }

    /// learn's price of effort: the start gains' mean Q and E over the plants.
    fn price(&mut self, py: Python<'_>) -> PyResult<Option<EffortPrice>> {
        let rho = self.learner.config().effort_weight;
        if rho == 0.0 {
            return Ok(None);
        }
        if self.price.is_none() {
            let ev = self
                .learner
                .evaluate_parts(&FeedbackGains::from_flat(&self.x0))
                .py(py)?;
            let baseline: Vec<f64> = ev.plants.iter().flatten().map(|s| s.effort).collect();
            let (Some(q0), Some(e0)) = (ev.tracking, ev.effort) else {
                return Err(raise(
                    py,
                    "ConfigError",
                    format!("learning.effort_weight = {rho}: the start gains diverge, and effort is priced by their run (Q_0 / E_0)"),
                ));
            };
            if !(e0 > 0.0 && e0.is_finite() && q0.is_finite()) {
                return Err(raise(
                    py,
                    "ConfigError",
                    format!("learning.effort_weight = {rho}: the start gains' run has effort {e0}; effort is priced by Q_0 / E_0, which needs E_0 > 0"),
                ));
            }
            self.price = Some(EffortPrice {
                q0,
                e0,
                lambda: rho * q0 / e0,
                baseline,
            });
        }
        Ok(self.price.clone())
    }
}

#[pymethods]
impl TuningProblem {
    /// Parameter names, `kp1, kd1, kp2, kd2, ...`.
    #[getter]
    fn names(&self) -> Vec<String> {
        (1..=self.x0.len() / 2)
            .flat_map(|j| [format!("kp{j}"), format!("kd{j}")])
            .collect()
    }

    /// The start gains (the learning controller's), in the order of `names`.
    #[getter]
    fn x0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, &self.x0)
    }

    /// Lower bounds of the learning box, as the learning resolves it (`[learning] min`,
    /// `[learning.es] min`, or a tenth of the start gains).
    #[getter]
    fn lower<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, self.learner.gain_box().0)
    }

    /// Upper bounds of the learning box, as the learning resolves it (`[learning] max`,
    /// `[learning.es] max`, or ten times the start gains).
    #[getter]
    fn upper<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, self.learner.gain_box().1)
    }

    /// The learning controller's name.
    #[getter]
    fn controller(&self) -> String {
        self.learner.config().controller.clone()
    }

    /// One learning episode's cost for gains `x` (NaN if a run diverged).
    fn cost(&mut self, py: Python<'_>, x: &Bound<'_, PyAny>) -> PyResult<f64> {
        let x = vector(py, x, self.x0.len(), "x").map_err(|_| {
            raise(
                py,
                "ConfigError",
                format!(
                    "x: expected {} finite numbers {:?}",
                    self.x0.len(),
                    self.names()
                ),
            )
        })?;
        py.check_signals()?;
        let price = self.price(py)?;
        self.episodes += 1;
        let ev = self
            .learner
            .evaluate_parts(&FeedbackGains::from_flat(&x))
            .py(py)?;
        let Some(scores) = ev.plants.iter().copied().collect::<Option<Vec<_>>>() else {
            return Ok(f64::NAN);
        };
        let cost = match price {
            None => ev.cost.unwrap_or(f64::NAN),
            Some(p) => {
                let costs: Vec<f64> = scores
                    .iter()
                    .enumerate()
                    .map(|(k, s)| s.q + p.lambda * (s.effort - p.baseline[k]).max(0.0))
                    .collect();
                self.learner.config().risk.combine(&costs)
            }
        };
        Ok(cost)
    }

    fn __repr__(&self) -> String {
        format!(
            "<cobot_track.TuningProblem: {} gains of {}, {} episodes>",
            self.x0.len(),
            self.controller(),
            self.episodes
        )
    }
}

/// Settings of [`tune_controller`].
pub struct TuneArgs<'a, 'py> {
    pub factory: &'a Bound<'py, PyAny>,
    pub x0: Vec<f64>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub iterations: u64,
    pub es: Option<String>,
    /// `es`, `spsa`, `cmaes` or `bo` (default: SPSA through `es`'s settings).
    pub scheme: Option<String>,
    /// `[learning.cmaes]` or `[learning.bo]` settings as a JSON object.
    pub settings: Option<String>,
    pub names: Option<Vec<String>>,
}

/// The `[learning.es]` settings for a Python controller's parameters: the user's (a JSON
/// object of the same keys), or SPSA on the additive parameters by default; the box is
/// always `[lower, upper]`. SPSA's defaults are learn's.
fn es_config(
    py: Python<'_>,
    a: &TuneArgs,
    seed: u64,
) -> PyResult<cobot_track::config::learning::EsConfig> {
    // tune(scheme="es") is the sinusoidal dither, "spsa" (and no scheme) SPSA.
    let named = match a.scheme.as_deref() {
        Some("es") => Some("sinusoid"),
        Some(_) => Some("spsa"),
        None => None,
    };
    let mut v: serde_json::Value = match &a.es {
        Some(text) => serde_json::from_str(text)
            .map_err(|e| raise(py, "ConfigError", format!("tune(es=...): {e}")))?,
        None => serde_json::json!({
            "scheme": named.unwrap_or("spsa"), "parametrization": "additive", "cost_signal": "log",
        }),
    };
    if let (Some(name), Some(obj)) = (named, v.as_object_mut()) {
        let given = obj
            .get("scheme")
            .and_then(|s| s.as_str())
            .unwrap_or("sinusoid");
        if obj.contains_key("scheme") && given != name {
            return Err(raise(
                py,
                "ConfigError",
                format!("tune(es=...): scheme = {given:?} contradicts tune(scheme=...), which asks for {name:?}"),
            ));
        }
        obj.insert("scheme".into(), serde_json::json!(name));
    }
    let Some(obj) = v.as_object_mut() else {
        return Err(raise(
            py,
            "ConfigError",
            "tune(es=...): give a dict of [learning.es] settings".into(),
        ));
    };
    obj.insert("min".into(), serde_json::json!(a.lower));
    obj.insert("max".into(), serde_json::json!(a.upper));
    let mut cfg: cobot_track::config::learning::EsConfig = serde_json::from_value(v)
        .map_err(|e| raise(py, "ConfigError", format!("tune(es=...): {e}")))?;
    // The box as numbers, where the tuner reads it (as a scenario file's are).
    cfg.settle_bounds();
    if cfg.scheme == cobot_track::tune::Scheme::Spsa {
        let sp = cfg
            .spsa
            .get_or_insert_with(cobot_track::tune::SpsaConfig::default);
        sp.stability.get_or_insert(a.iterations as f64 / 20.0);
        sp.seed.get_or_insert(seed);
    }
    Ok(cfg)
}

/// The tuner of `a.scheme` over the Python controller's parameters: extremum seeking or
/// SPSA from `es`'s settings, CMA-ES or Bayesian optimisation from `settings` in the unit
/// cube of the log box (which needs `0 < lower`). `es` and `settings` each belong to their
/// schemes only.
fn build_tuner(
    py: Python<'_>,
    a: &TuneArgs,
    names: &[String],
    seed: u64,
) -> PyResult<Box<dyn cobot_track::tune::Tuner>> {
    use cobot_track::tune::{BoxSearch, ExtremumSeeking};
    let scheme = a.scheme.as_deref().unwrap_or("spsa");
    let search = matches!(scheme, "cmaes" | "bo");
    let misplaced = if search && a.es.is_some() {
        Some("es=... holds [learning.es] settings, for scheme es or spsa; give settings=...")
    } else if !search && a.settings.is_some() {
        Some("settings=... holds [learning.cmaes] or [learning.bo] settings; use es=... for es or spsa")
    } else {
        None
    };
    if let Some(m) = misplaced {
        return Err(raise(
            py,
            "ConfigError",
            format!("tune(scheme={scheme:?}): {m}"),
        ));
    }
    let settings = |what: &str| -> PyResult<serde_json::Value> {
        let v: serde_json::Value = match &a.settings {
            Some(text) => serde_json::from_str(text).map_err(|e| {
                let m = format!(
                    "tune(settings=...): {what}: {e} (NaN and infinities are not settings)"
                );
                raise(py, "ConfigError", m)
            })?,
            None => serde_json::json!({}),
        };
        if !v.is_object() {
            let m = format!("tune(settings=...): give a dict of {what} settings");
            return Err(raise(py, "ConfigError", m));
        }
        Ok(v)
    };
    let bad = |e: serde_json::Error| raise(py, "ConfigError", format!("tune(settings=...): {e}"));
    if search && !a.lower.iter().all(|v| v.is_finite() && *v > 0.0) {
        return Err(raise(
            py,
            "ConfigError",
            format!("tune(scheme={scheme:?}): searches the log box, so every lower bound must be finite and > 0 (got {:?})", a.lower),
        ));
    }
    let bx = (a.lower.clone(), a.upper.clone());
    Ok(match scheme {
        "es" | "spsa" => {
            let cfg = es_config(py, a, seed)?;
            Box::new(ExtremumSeeking::new(cfg, a.x0.clone(), names).py(py)?)
        }
        "cmaes" => {
            let cfg: cobot_track::tune::CmaesConfig =
                serde_json::from_value(settings("[learning.cmaes]")?).map_err(bad)?;
            Box::new(BoxSearch::cmaes(&cfg, names, a.x0.clone(), bx, a.iterations, seed).py(py)?)
        }
        "bo" => {
            let cfg: cobot_track::tune::BoConfig =
                serde_json::from_value(settings("[learning.bo]")?).map_err(bad)?;
            Box::new(BoxSearch::bo(&cfg, names, a.x0.clone(), bx, a.iterations, seed).py(py)?)
        }
        other => {
            return Err(raise(
                py,
                "ConfigError",
                format!("tune(scheme={other:?}): unknown scheme; give one of \"es\", \"spsa\", \"cmaes\", \"bo\""),
            ))
        }
    })
}

/// The controller of one tuning episode: what `factory(x)` returned, a Python controller
/// (a callable or an object with `torque`), or a command (a list of strings) run as an
/// external lock-step controller (docs/protocol.md) in the scenario's folder.
fn episode_controller(
    py: Python<'_>,
    sc: &cobot_track::scenario::Scenario,
    obj: &Bound<'_, PyAny>,
    slot: crate::controller::Slot,
) -> PyResult<Box<dyn cobot_track::control::Controller>> {
    use cobot_track::control::ControllerConfig;
    if obj.is_instance_of::<pyo3::types::PyList>() {
        let command: Vec<String> = obj.extract().map_err(|_| {
            raise(py, "ConfigError", "tune(): factory(x) returned a list that is not a command (program and arguments, all strings)".into())
        })?;
        let cfg = ControllerConfig::External {
            name: "tuned".into(),
            command,
            timeout: None,
            start_timeout: None,
        };
        return cfg
            .build(sc.nominal.clone(), "tune(factory)", &sc.dir)
            .py(py);
    }
    let n = cobot_track::sim::Plant::dof(&sc.plant);
    Ok(Box::new(crate::controller::PyController::new(
        obj, n, "tuned", slot,
    )?))
}

/// Tunes the parameter vector of a Python controller with any of the tool's tuners
/// (`es`, `spsa`, `cmaes`, `bo`): every iteration builds `factory(x)` at the tuner's probe
/// x, runs it once on the scenario's plant and scores the run with the learning cost
/// `Q = integral of e^T C1 e + e_dot^T C2 e_dot dt` (`c1`, `c2`: the scenario's
/// `[learning]` weights, or ones); a diverged run is penalised as in learn.
pub fn tune_controller(
    py: Python<'_>,
    sc: &mut cobot_track::scenario::Scenario,
    a: TuneArgs,
) -> PyResult<PyObject> {
    use cobot_track::sim::Plant as _;
    let k = a.x0.len();
    if k == 0 || a.lower.len() != k || a.upper.len() != k {
        return Err(raise(
            py,
            "ConfigError",
            format!(
                "tune(): x0, lower and upper need the same, non-zero length (got {}, {}, {})",
                k,
                a.lower.len(),
                a.upper.len()
            ),
        ));
    }
    for i in 0..k {
        let (l, h, x) = (a.lower[i], a.upper[i], a.x0[i]);
        let msg = if !(l.is_finite() && h.is_finite() && l < h) {
            format!(
                "tune(): lower[{i}] = {l}, upper[{i}] = {h}: the box needs finite lower < upper"
            )
        } else if !(x.is_finite() && l <= x && x <= h) {
            format!("tune(): x0[{i}] = {x} lies outside [lower, upper] = [{l}, {h}]")
        } else {
            continue;
        };
        return Err(raise(py, "ConfigError", msg));
    }
    let names = a
        .names
        .clone()
        .unwrap_or_else(|| (1..=k).map(|i| format!("p{i}")).collect());
    if names.len() != k {
        return Err(raise(
            py,
            "ConfigError",
            format!("tune(names=...): give {k} names"),
        ));
    }
    let n = sc.plant.dof();
    let (c1, c2) = match &sc.config.learning {
        Some(l) => (l.c1.clone(), l.c2.clone()),
        None => (vec![1.0; n], vec![1.0; n]),
    };
    let mut es = build_tuner(py, &a, &names, sc.config.plant.seed)?;
    let history = pyo3::types::PyList::empty(py);
    let (mut best_cost, mut best_x) = (f64::INFINITY, a.x0.clone());
    for it in 0..a.iterations {
        py.check_signals()?;
        let x = es.probe();
        let obj = a.factory.call1((array1(py, &x),))?;
        let slot = std::sync::Arc::new(std::sync::Mutex::new(None));
        let mut ctrl = episode_controller(py, sc, &obj, slot.clone())?;
        let mut obs = cobot_track::learning::CostObserver::new(&c1, &c2, sc.plant.control_period());
        let out = cobot_track::closed_loop::simulate(
            &mut sc.plant,
            ctrl.as_mut(),
            sc.reference.as_ref(),
            &sc.options,
            &mut obs,
        )
        .map_err(|e| crate::controller::run_error(py, &slot, e))?;
        let cost = out.diverged.is_none().then_some(obs.q);
        if let Some(c) = cost.filter(|c| *c < best_cost) {
            best_cost = c;
            best_x = x.clone();
        }
        es.update(cost);
        let row = pyo3::types::PyDict::new(py);
        row.set_item("iteration", it + 1)?;
        row.set_item("x", array1(py, &x))?;
        row.set_item("cost", cost.unwrap_or(f64::NAN))?;
        history.append(row)?;
    }
    let res = pyo3::types::PyDict::new(py);
    res.set_item("names", names)?;
    res.set_item("x", array1(py, &es.estimate()))?;
    res.set_item("best_x", array1(py, &best_x))?;
    res.set_item("best_cost", best_cost)?;
    res.set_item("history", history)?;
    Ok(res.into_any().unbind())
}

/// `tune(iterations=N)` as a count: 1 to the CLI's cap on learning iterations (a negative or
/// zero count is a `ConfigError`, not Python's `OverflowError`).
pub fn iteration_count(py: Python<'_>, n: i64) -> PyResult<u64> {
    let max = cobot_track::util::fsguard::MAX_ITERATIONS;
    match u64::try_from(n) {
        Ok(k) if (1..=max).contains(&k) => Ok(k),
        _ => Err(raise(
            py,
            "ConfigError",
            format!("tune(iterations={n}): give 1 to {max} iterations"),
        )),
    }
}
