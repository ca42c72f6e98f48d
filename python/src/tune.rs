//! A scenario's `[learning]` problem for tuners written in Python (cmaes, optuna,
//! scikit-optimize, ...): the start gains, the learning box, and the cost `learn` computes.

use cobot_track::control::FeedbackGains;
use cobot_track::learn::{EffortPrice, Learner};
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
    let mut v: serde_json::Value = match &a.es {
        Some(text) => serde_json::from_str(text)
            .map_err(|e| raise(py, "ConfigError", format!("tune(es=...): {e}")))?,
        None => serde_json::json!({
            "scheme": "spsa", "parametrization": "additive", "cost_signal": "log",
        }),
    };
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
    if cfg.scheme == cobot_track::tune::Scheme::Spsa {
        let sp = cfg
            .spsa
            .get_or_insert_with(cobot_track::tune::SpsaConfig::default);
        sp.stability.get_or_insert(a.iterations as f64 / 20.0);
        sp.seed.get_or_insert(seed);
    }
    Ok(cfg)
}

/// Tunes the parameter vector of a Python controller with the built-in extremum seeker
/// (sinusoidal dither or SPSA): every iteration builds `factory(x)` at the tuner's probe x,
/// runs it once on the scenario's plant and scores the run with the learning cost
/// `Q = integral of e^T C1 e + e_dot^T C2 e_dot dt` (`c1`, `c2`: the scenario's
/// `[learning]` weights, or ones); a diverged run is penalised as in learn.
pub fn tune_controller(
    py: Python<'_>,
    sc: &mut cobot_track::scenario::Scenario,
    a: TuneArgs,
) -> PyResult<PyObject> {
    use cobot_track::plant::Plant as _;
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
    let cfg = es_config(py, &a, sc.config.plant.seed)?;
    let mut es = cobot_track::tune::ExtremumSeeking::new(cfg, a.x0.clone(), &names).py(py)?;
    let history = pyo3::types::PyList::empty(py);
    let (mut best_cost, mut best_x) = (f64::INFINITY, a.x0.clone());
    for it in 0..a.iterations {
        py.check_signals()?;
        let x = es.probe();
        let obj = a.factory.call1((array1(py, &x),))?;
        let slot = std::sync::Arc::new(std::sync::Mutex::new(None));
        let mut ctrl = crate::controller::PyController::new(&obj, n, "tuned", slot.clone())?;
        let mut obs = cobot_track::learn::CostObserver::new(&c1, &c2, sc.plant.control_period());
        let out = cobot_track::run::simulate(
            &mut sc.plant,
            &mut ctrl,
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
