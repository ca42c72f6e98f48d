//! Iteration-by-iteration gain learning on a scenario (the paper's PDRF): each iteration
//! resets the plant, tracks the reference for the scenario's duration (t_f) with the gains
//! held, and feeds the cost to the extremum seeker.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::closed_loop::{simulate, Observer, StepRecord};
use crate::config::learning::GainPosition;
use crate::config::learning::Parametrization;
use crate::config::learning::Risk;
use crate::config::learning::StopRule;
use crate::config::learning::Stopped;
use crate::control::FeedbackGains;
use crate::scenario::Scenario;
use crate::scenario::{combined_print, describe_change, input_prints, InputPrint};
use crate::sim::Plant;
use crate::tune::{
    BoxSearch, EsState, ExtremumSeeking, LearnScheme, Scheme, SpsaConfig, Tuner, TunerReport,
};
use crate::util::error::{Error, Result};
use crate::util::fsguard::MAX_ITERATIONS;
use crate::util::validate::{show, Kind, Sign};

pub use crate::config::learning::GainsFile;
pub use crate::config::learning::LearningConfig;

/// Accumulates the iteration cost; keeps nothing per step.
pub struct CostObserver {
    c1: Vec<f64>,
    c2: Vec<f64>,
    dt: f64,
    pub q: f64,
    /// Integral of the applied torque squared, summed over the joints [N^2 m^2 s].
    pub effort: f64,
}

impl CostObserver {
    pub fn new(c1: &[f64], c2: &[f64], dt: f64) -> Self {
        CostObserver {
            c1: c1.to_vec(),
            c2: c2.to_vec(),
            dt,
            q: 0.0,
            effort: 0.0,
        }
    }
}

impl Observer for CostObserver {
    fn record(&mut self, r: &StepRecord) {
        let mut acc = 0.0;
        for j in 0..r.q.len() {
            let e = r.q[j] - r.q_ref[j];
            let ed = r.qd[j] - r.qd_ref[j];
            acc += self.c1[j] * e * e + self.c2[j] * ed * ed;
        }
        self.q += acc * self.dt;
        let t2: f64 = r.tau.iter().map(|t| t * t).sum();
        self.effort += t2 * self.dt;
    }

    fn wants_lyapunov(&self) -> bool {
        false
    }
}

/// JSON has no infinities or NaN; a checkpoint must carry them exactly (an iteration that
/// diverged before any finite cost scores infinity). Non-finite values travel as strings.
mod any_f64 {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_str(&v.to_string())
        }
    }

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Repr {
        Num(f64),
        Text(String),
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        match Repr::deserialize(d)? {
            Repr::Num(v) => Ok(v),
            Repr::Text(t) => t.parse().map_err(serde::de::Error::custom),
        }
    }
}

/// One row of `learning.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnRow {
    pub iteration: u64,
    /// Cost of the iteration (the penalty when it diverged; infinite when it diverged before
    /// any iteration had a finite cost).
    #[serde(with = "any_f64")]
    pub cost: f64,
    pub diverged: bool,
    /// Gains used in the iteration (estimate plus dither), flat kp1, kd1, kp2, kd2, ...
    pub gains: Vec<f64>,
    /// ES internals after the update: the cost signal, its high-passed value, theta.
    #[serde(with = "any_f64")]
    pub signal: f64,
    #[serde(with = "any_f64")]
    pub highpass: f64,
    pub theta: Vec<f64>,
    /// The tuner's gradient estimate of this update, one per gain (empty in checkpoints
    /// written before it was recorded).
    #[serde(default)]
    pub gradient: Vec<f64>,
    /// Tracking cost Q and effort (integral of tau^2) of the iteration, means over the
    /// plants; `None` when it diverged.
    #[serde(default)]
    pub tracking: Option<f64>,
    #[serde(default)]
    pub effort: Option<f64>,
}

/// Everything needed to continue a learning run exactly where it stopped.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checkpoint {
    /// Fingerprint of the scenario's settings and of the content of every file it reads
    /// ([`crate::scenario::input_prints`]); resuming after any of them changed is refused.
    pub fingerprint: String,
    pub state: EsState,
    pub rows: Vec<LearnRow>,
    /// The scheme that wrote it (absent in checkpoints written before it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scheme: Option<LearnScheme>,
    /// The parts of the fingerprint, to say which input changed.
    #[serde(default)]
    pub inputs: Vec<InputPrint>,
    /// The cost's settings, to say which of them changed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settings: Option<CostSettings>,
}

/// What defines the cost a checkpoint was learning: the price of effort, the plants and
/// how they combine.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CostSettings {
    pub effort_weight: f64,
    pub plants: u64,
    pub risk: Risk,
}

/// One plant's tracking cost Q and effort E of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlantScore {
    pub q: f64,
    pub effort: f64,
}

/// Gains scored on the learning plants.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// Per plant, `None` where the run diverged.
    pub plants: Vec<Option<PlantScore>>,
    /// The combined cost (`None` if any plant diverged).
    pub cost: Option<f64>,
    /// Means over the plants (`None` if any plant diverged).
    pub tracking: Option<f64>,
    pub effort: Option<f64>,
}

/// A learning plant: its sweep index, plant seed and drawn values (`learning.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LearnPlant {
    pub sample: u64,
    pub seed: u64,
    pub values: Vec<f64>,
}

/// The start gains' run that prices effort: plant k costs
/// `Q_k + lambda max(E_k - E0_k, 0)` with `lambda = rho Q_0 / E_0` (means over the plants).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EffortPrice {
    pub q0: f64,
    pub e0: f64,
    pub lambda: f64,
    /// Each plant's start-gain effort `E0_k`, the effort the motion costs anyway.
    pub baseline: Vec<f64>,
}

/// `learning.json`: how the tuner was set up (scheme, automatic frequencies and their
/// separation, SPSA's sequences) and where the learning stands.
#[derive(Debug, Clone, Serialize)]
pub struct LearningReport {
    pub scenario: String,
    pub iterations: u64,
    pub first_cost: Option<f64>,
    pub last_cost: Option<f64>,
    pub best_cost: Option<f64>,
    pub tuner: TunerReport,
    pub effort_weight: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub effort_price: Option<EffortPrice>,
    pub risk: Risk,
    /// The plants scored (empty: the scenario's own plant).
    pub plants: Vec<LearnPlant>,
    /// The stopping rule (`active`: it stops learning; otherwise it only judges the run).
    pub stop: StopRule,
    pub stop_active: bool,
    pub stopped: Stopped,
    pub converged: bool,
    pub position: Vec<GainPosition>,
}

/// A learning run in progress.
pub struct Learner {
    sc: Scenario,
    cfg: LearningConfig,
    ctrl: usize,
    es: Box<dyn Tuner>,
    scheme: LearnScheme,
    /// The box of the gains.
    lo: Vec<f64>,
    hi: Vec<f64>,
    rows: Vec<LearnRow>,
    fingerprint: String,
    inputs: Vec<InputPrint>,
    /// The starting gains, flat.
    nominal: Vec<f64>,
    /// With `plants` > 1, the learning plants (the scenario's own plant is then unused).
    pool: Vec<Scenario>,
    drawn: Vec<LearnPlant>,
    threads: Option<rayon::ThreadPool>,
    price: Option<EffortPrice>,
}

/// Runs `gains` once on `sc`'s controller `ctrl`: Q and E, `None` if it diverged.
fn run_plant(
    sc: &mut Scenario,
    ctrl: usize,
    cfg: &LearningConfig,
    gains: &FeedbackGains,
) -> Result<Option<PlantScore>> {
    let (_, c) = &mut sc.controllers[ctrl];
    c.set_gains(gains.clone())?;
    let mut obs = CostObserver::new(&cfg.c1, &cfg.c2, sc.plant.control_period());
    let out = simulate(
        &mut sc.plant,
        c.as_mut(),
        sc.reference.as_ref(),
        &sc.options,
        &mut obs,
    )?;
    Ok(out.diverged.is_none().then_some(PlantScore {
        q: obs.q,
        effort: obs.effort,
    }))
}

/// Builds the `k` learning plants of a scenario from its `[sweep]`.
fn learning_plants(sc: &Scenario, k: u64) -> Result<(Vec<Scenario>, Vec<LearnPlant>)> {
    let Some(sweep) = &sc.config.sweep else {
        return Err(Error::Config(format!(
            "learning.plants = {k}: draws plants from the scenario's [sweep] ranges, and it has none"
        )));
    };
    sweep.check(&sc.config.plant)?;
    // Every range at both ends before the first iteration, as `sweep` does before sample 0:
    // a plant that cannot be built is refused now, not after hours of learning.
    sweep
        .check_ends(&sc.config, &sc.dir)
        .map_err(|e| Error::Config(format!("learning.plants = {k}: checking [sweep]: {e}")))?;
    let mut pool = Vec::new();
    let mut drawn = Vec::new();
    for i in 0..k {
        let index = crate::util::seeds::learn_plant(i);
        let (c, values) = crate::sweep::sample_config(&sc.config, sweep, index)?;
        let seed = c.plant.seed;
        pool.push(c.build(&sc.dir).map_err(|e| {
            Error::Config(format!("learning plant {} (values {values:?}): {e}", i + 1))
        })?);
        drawn.push(LearnPlant {
            sample: index as u64,
            seed,
            values,
        });
    }
    Ok((pool, drawn))
}

impl Learner {
    /// Builds the learner from a scenario with a `[learning]` table.
    pub fn new(sc: Scenario) -> Result<Self> {
        Self::with_budget(sc, None)
    }

    /// [`Self::new`] for a run of `budget` iterations instead of `learning.iterations` (the
    /// command line's `--iterations`): CMA-ES's population and Bayesian optimisation's
    /// initial design are checked against it. Everything else, SPSA's schedule and the
    /// resume fingerprint included, follows the scenario.
    pub fn with_budget(sc: Scenario, budget: Option<u64>) -> Result<Self> {
        let cfg = sc
            .config
            .learning
            .clone()
            .ok_or_else(|| Error::Config("the scenario has no [learning] table".into()))?;
        let n = sc.plant.dof();
        let ctrl = sc
            .controllers
            .iter()
            .position(|(name, _)| name == &cfg.controller)
            .ok_or_else(|| {
                Error::Config(format!(
                    "learning.controller = '{}': no controller of that name in the scenario",
                    cfg.controller
                ))
            })?;
        // Any built-in feedback law: its Kp, Kd are the tuned vector.
        use crate::control::ControllerConfig as C;
        if !matches!(
            sc.config.controllers[ctrl],
            C::Pd { .. } | C::Pdr { .. } | C::ComputedTorque { .. }
        ) {
            return Err(Error::Config(format!(
                "learning.controller = '{}': gains are learned for a controller of type \"pd\", \"pdr\" or \"computed_torque\"",
                cfg.controller
            )));
        }
        for (k, v) in [("learning.c1", &cfg.c1), ("learning.c2", &cfg.c2)] {
            // Joints count from 1, as everywhere else.
            crate::util::validate::vector(k, v, Some(n), Sign::NonNegative, Kind::Config)?;
        }
        cfg.check_extensions()?;
        if cfg.iterations == 0 {
            return Err(Error::Config(
                "learning.iterations = 0: must be at least 1".into(),
            ));
        }
        if cfg.iterations > MAX_ITERATIONS {
            return Err(Error::Config(format!(
                "learning.iterations = {}: at most {MAX_ITERATIONS}",
                cfg.iterations
            )));
        }
        let nominal = sc.controllers[ctrl].1.gains().to_flat();
        let names: Vec<String> = (1..=n)
            .flat_map(|j| [format!("kp{j}"), format!("kd{j}")])
            .collect();
        let scheme = cfg.resolved_scheme(nominal.len())?;
        let (lo, hi) = cfg.gain_box(&nominal, &names)?;
        let es = build_tuner(
            &cfg,
            scheme,
            &nominal,
            &names,
            (&lo, &hi),
            (sc.config.plant.seed, budget.unwrap_or(cfg.iterations)),
        )?;
        let inputs = input_prints(&sc.config, &sc.dir)?;
        let fingerprint = combined_print(&inputs);
        let (pool, drawn) = if cfg.plants > 1 {
            learning_plants(&sc, cfg.plants)?
        } else {
            (Vec::new(), Vec::new())
        };
        Ok(Learner {
            sc,
            cfg,
            ctrl,
            es,
            scheme,
            lo,
            hi,
            rows: Vec::new(),
            fingerprint,
            inputs,
            nominal,
            pool,
            drawn,
            threads: None,
            price: None,
        })
    }

    /// Scores the plants on `threads` worker threads (default: rayon's global pool). The
    /// results do not depend on it: each plant runs alone and they combine in plant order.
    pub fn set_threads(&mut self, threads: usize) -> Result<()> {
        crate::util::fsguard::cap_count(
            "--threads",
            threads as u64,
            crate::util::fsguard::MAX_THREADS,
        )?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| Error::msg(format!("starting the worker threads: {e}")))?;
        self.threads = Some(pool);
        Ok(())
    }

    /// The learning plants drawn from `[sweep]` (empty: the scenario's own plant).
    pub fn plants(&self) -> &[LearnPlant] {
        &self.drawn
    }

    /// Scores `gains` on every learning plant: Q and E per plant, the combined cost
    /// `risk(Q_k + lambda E_k)` and the means.
    pub fn evaluate_parts(&mut self, gains: &FeedbackGains) -> Result<Evaluation> {
        let (ctrl, cfg) = (self.ctrl, &self.cfg);
        let plants: Vec<Option<PlantScore>> = if self.pool.is_empty() {
            vec![run_plant(&mut self.sc, ctrl, cfg, gains)?]
        } else {
            use rayon::prelude::*;
            let pool = &mut self.pool;
            let run = |pool: &mut Vec<Scenario>| {
                pool.par_iter_mut()
                    .map(|sc| run_plant(sc, ctrl, cfg, gains))
                    .collect::<Result<Vec<_>>>()
            };
            match &self.threads {
                Some(t) => t.install(|| run(pool))?,
                None => run(pool)?,
            }
        };
        let all: Option<Vec<PlantScore>> = plants.iter().copied().collect();
        let (cost, tracking, effort) = match &all {
            None => (None, None, None),
            Some(v) => {
                let costs: Vec<f64> = v
                    .iter()
                    .enumerate()
                    .map(|(k, s)| match &self.price {
                        Some(p) => s.q + p.lambda * (s.effort - p.baseline[k]).max(0.0),
                        None => s.q,
                    })
                    .collect();
                let n = v.len() as f64;
                (
                    Some(self.cfg.risk.combine(&costs)),
                    Some(v.iter().map(|s| s.q).sum::<f64>() / n),
                    Some(v.iter().map(|s| s.effort).sum::<f64>() / n),
                )
            }
        };
        Ok(Evaluation {
            plants,
            cost,
            tracking,
            effort,
        })
    }

    /// With a price of effort, runs the start gains once on the learning plants:
    /// `lambda = rho Q_0 / E_0` from their mean tracking cost and effort.
    fn price_effort(&mut self) -> Result<()> {
        let rho = self.cfg.effort_weight;
        if rho == 0.0 || self.price.is_some() {
            return Ok(());
        }
        let ev = self.evaluate_parts(&FeedbackGains::from_flat(&self.nominal))?;
        let baseline: Vec<f64> = ev.plants.iter().flatten().map(|s| s.effort).collect();
        let (Some(q0), Some(e0)) = (ev.tracking, ev.effort) else {
            return Err(Error::Config(format!(
                "learning.effort_weight = {}: the start gains diverge, and effort is priced by their run (Q_0 / E_0)",
                show(rho)
            )));
        };
        if !(e0 > 0.0 && e0.is_finite() && q0.is_finite()) {
            return Err(Error::Config(format!(
                "learning.effort_weight = {}: the start gains' run has effort {} and Q {}; effort is priced by Q_0 / E_0, which needs E_0 > 0",
                show(rho),
                show(e0),
                show(q0)
            )));
        }
        self.price = Some(EffortPrice {
            q0,
            e0,
            lambda: rho * q0 / e0,
            baseline,
        });
        Ok(())
    }

    /// The price of effort, once learning has started (`None` with `effort_weight = 0`).
    pub fn effort_price(&self) -> Option<&EffortPrice> {
        self.price.as_ref()
    }

    /// The rule that stops learning (the scenario's `stop`) or judges it (the default).
    pub fn stop_rule(&self) -> StopRule {
        self.cfg.stop.unwrap_or_default()
    }

    /// Whether the stopping rule holds on the costs so far.
    pub fn converged(&self) -> bool {
        let costs: Vec<f64> = self.rows.iter().map(|r| r.cost).collect();
        stop_rule_holds(&costs, &self.stop_rule())
    }

    /// Whether learning should stop before its budget: a `stop` rule is set and holds.
    pub fn should_stop(&self) -> bool {
        self.cfg.stop.is_some() && self.converged()
    }

    /// Why learning ended (or would end now).
    pub fn stopped(&self) -> Stopped {
        if self.should_stop() {
            Stopped::Converged
        } else {
            Stopped::Budget
        }
    }

    /// Where each gain of the current estimate sits in its box, in log space.
    pub fn positions(&self) -> Vec<GainPosition> {
        let est = self.es.estimate();
        est.iter()
            .enumerate()
            .map(|(i, k)| {
                let name = format!("{}{}", if i % 2 == 0 { "kp" } else { "kd" }, i / 2 + 1);
                GainPosition::of(&name, *k, self.lo[i], self.hi[i])
            })
            .collect()
    }

    fn cost_settings(&self) -> CostSettings {
        CostSettings {
            effort_weight: self.cfg.effort_weight,
            plants: self.cfg.plants,
            risk: self.cfg.risk,
        }
    }

    pub fn scenario(&self) -> &Scenario {
        &self.sc
    }

    pub fn config(&self) -> &LearningConfig {
        &self.cfg
    }

    pub fn tuner(&self) -> &dyn Tuner {
        self.es.as_ref()
    }

    /// The scheme learning uses.
    pub fn scheme(&self) -> LearnScheme {
        self.scheme
    }

    /// The box of the gains, flat kp1, kd1, ...
    pub fn gain_box(&self) -> (&[f64], &[f64]) {
        (&self.lo, &self.hi)
    }

    /// Iterations done.
    pub fn done(&self) -> u64 {
        self.es.state().iteration
    }

    pub fn rows(&self) -> &[LearnRow] {
        &self.rows
    }

    /// Runs the closed loop once with `gains` on every learning plant and returns the
    /// combined cost (with the price of effort once learning has set it), `None` if a run
    /// diverged.
    pub fn evaluate(&mut self, gains: &FeedbackGains) -> Result<Option<f64>> {
        Ok(self.evaluate_parts(gains)?.cost)
    }

    /// One learning iteration.
    pub fn step(&mut self) -> Result<&LearnRow> {
        self.price_effort()?;
        if self.cfg.vary_seed {
            let it = self.es.state().iteration as usize;
            let seed = crate::util::seeds::sample_seed(self.sc.config.plant.seed, it);
            self.sc.plant.reseed(seed);
            for p in &mut self.pool {
                let seed = crate::util::seeds::sample_seed(p.config.plant.seed, it);
                p.plant.reseed(seed);
            }
        }
        let gains = self.es.probe();
        let ev = self.evaluate_parts(&FeedbackGains::from_flat(&gains))?;
        let it = self.es.state().iteration;
        let s = self.es.update(ev.cost);
        self.rows.push(LearnRow {
            iteration: it + 1,
            cost: s.cost,
            diverged: ev.cost.is_none(),
            gains,
            signal: s.signal,
            highpass: s.highpass,
            theta: self.es.state().theta.clone(),
            gradient: s.gradient,
            tracking: ev.tracking,
            effort: ev.effort,
        });
        Ok(self.rows.last().expect("just pushed"))
    }

    pub fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            fingerprint: self.fingerprint.clone(),
            state: self.es.state().clone(),
            rows: self.rows.clone(),
            inputs: self.inputs.clone(),
            settings: Some(self.cost_settings()),
            scheme: Some(self.scheme),
        }
    }

    /// Continues from a checkpoint of the same scenario, with the same inputs, after
    /// checking every field of it ([`Self::check_checkpoint`]).
    pub fn restore(&mut self, cp: Checkpoint) -> Result<()> {
        let theirs = cp
            .scheme
            .or_else(|| cp.state.search.as_ref().map(|s| s.scheme()));
        if let Some(t) = theirs.filter(|t| *t != self.scheme) {
            return Err(Error::Config(format!(
                "the checkpoint was written by scheme = \"{}\", and the scenario now uses \"{}\": another tuner's state cannot be continued (pass --force to start over)",
                t.name(),
                self.scheme.name()
            )));
        }
        if let Some(old) = &cp.settings {
            let now = self.cost_settings();
            let change = |k: &str, a: String, b: String| {
                Err(Error::Config(format!(
                    "the checkpoint was learned with learning.{k} = {a}, the scenario now has {b}: its costs are of another objective (pass --force to start over)"
                )))
            };
            if old.effort_weight.to_bits() != now.effort_weight.to_bits() {
                return change(
                    "effort_weight",
                    old.effort_weight.to_string(),
                    now.effort_weight.to_string(),
                );
            }
            if old.plants != now.plants {
                return change("plants", old.plants.to_string(), now.plants.to_string());
            }
            if old.risk != now.risk {
                return change("risk", format!("{:?}", old.risk), format!("{:?}", now.risk));
            }
        }
        if cp.fingerprint != self.fingerprint {
            return Err(Error::Config(format!(
                "the checkpoint does not match the scenario: {} (pass --force to start over)",
                describe_change(&cp.inputs, &self.inputs)
            )));
        }
        self.check_checkpoint(&cp)?;
        self.es.restore(cp.state)?;
        self.rows = cp.rows;
        Ok(())
    }

    /// The range of theta of gain `i`: the tuner keeps the estimate inside the gain bounds.
    fn theta_range(&self, i: usize) -> (f64, f64) {
        let additive = matches!(self.scheme, LearnScheme::Es | LearnScheme::Spsa)
            && self.cfg.es.parametrization == Parametrization::Additive;
        if additive {
            (self.lo[i] - self.nominal[i], self.hi[i] - self.nominal[i])
        } else {
            (
                (self.lo[i] / self.nominal[i]).ln(),
                (self.hi[i] / self.nominal[i]).ln(),
            )
        }
    }

    /// Checks a checkpoint as strictly as a scenario: the iteration count within its cap
    /// and equal to the rows; theta, the best gains and every row's gains of the tuned size
    /// and inside their bounds; the costs non-negative and consistent with the rows.
    pub fn check_checkpoint(&self, cp: &Checkpoint) -> Result<()> {
        let st = &cp.state;
        let n = self.nominal.len();
        let bad = |m: String| Err(Error::Config(format!("the checkpoint's {m}")));
        if st.iteration > MAX_ITERATIONS {
            return bad(format!(
                "state.iteration = {}: at most {MAX_ITERATIONS}",
                st.iteration
            ));
        }
        if cp.rows.len() as u64 != st.iteration {
            return bad(format!(
                "state.iteration = {} but it holds {} rows",
                st.iteration,
                cp.rows.len()
            ));
        }
        let lo_hi: Vec<(f64, f64)> = (0..n).map(|i| self.theta_range(i)).collect();
        let gain_bounds: Vec<(f64, f64)> = (0..n).map(|i| (self.lo[i], self.hi[i])).collect();
        check_within("state.theta", &st.theta, &lo_hi).or_else(bad)?;
        if let Some(g) = &st.best_gains {
            check_within("state.best_gains", g, &gain_bounds).or_else(bad)?;
        }
        for (k, v) in [
            ("state.mean", st.mean),
            ("state.first_cost", st.first_cost),
            ("state.best_cost", st.best_cost),
        ] {
            if let Some(v) = v {
                let ok = v.is_finite() && (k == "state.mean" || v >= 0.0);
                if !ok {
                    return bad(format!(
                        "{k} = {}: must be a finite number{}",
                        show(v),
                        if k == "state.mean" { "" } else { " >= 0" }
                    ));
                }
            }
        }
        if st.best_cost.is_some() != st.best_gains.is_some() {
            return bad(
                "state.best_cost and state.best_gains: one is set without the other".into(),
            );
        }
        for (k, r) in cp.rows.iter().enumerate() {
            check_row(k, r, &gain_bounds, &lo_hi).or_else(bad)?;
        }
        self.check_consistency(cp).or_else(bad)
    }

    /// The state must be what the rows lead to: theta the last row's, the first cost the
    /// first finite one, the best cost the lowest of the healthy iterations.
    fn check_consistency(&self, cp: &Checkpoint) -> std::result::Result<(), String> {
        let st = &cp.state;
        if let Some(last) = cp.rows.last() {
            if last
                .theta
                .iter()
                .zip(&st.theta)
                .any(|(a, b)| a.to_bits() != b.to_bits())
            {
                return Err("state.theta differs from the last row's theta".into());
            }
        }
        let first = cp.rows.iter().map(|r| r.cost).find(|c| c.is_finite());
        if first != st.first_cost {
            return Err("state.first_cost differs from the first finite cost of the rows".into());
        }
        // The best cost is the cheapest healthy iteration's. (A healthy iteration whose
        // cost was not finite is recorded with the penalty, which is never the best.)
        let healthy: Vec<f64> = cp
            .rows
            .iter()
            .filter(|r| !r.diverged)
            .map(|r| r.cost)
            .collect();
        let consistent = match st.best_cost {
            Some(b) => healthy.contains(&b) && healthy.iter().all(|c| b <= *c),
            None => first.is_none(),
        };
        if !consistent {
            return Err("state.best_cost is not the lowest cost of the rows".into());
        }
        Ok(())
    }

    /// The gains file for what has been learned so far.
    pub fn gains_file(&self) -> GainsFile {
        let st = self.es.state();
        let best = st.best_gains.clone().unwrap_or_else(|| self.es.estimate());
        GainsFile {
            joints: self.sc.nominal.joint_names(),
            scenario: self.sc.config.name.clone(),
            iterations: st.iteration,
            first_cost: st.first_cost.unwrap_or(f64::NAN),
            last_cost: self.rows.last().map(|r| r.cost).unwrap_or(f64::NAN),
            final_gains: FeedbackGains::from_flat(&self.es.estimate()),
            best: FeedbackGains::from_flat(&best),
            best_cost: st.best_cost.unwrap_or(f64::NAN),
            stopped: Some(self.stopped()),
            converged: Some(self.converged()),
            effort_weight: Some(self.cfg.effort_weight),
            plants: Some(self.cfg.plants),
            position: self.positions(),
        }
    }

    /// `learning.json`.
    pub fn report(&self) -> LearningReport {
        let st = self.es.state();
        LearningReport {
            scenario: self.sc.config.name.clone(),
            iterations: st.iteration,
            first_cost: st.first_cost,
            last_cost: self.rows.last().map(|r| r.cost).filter(|c| c.is_finite()),
            best_cost: st.best_cost,
            tuner: self.es.report(),
            effort_weight: self.cfg.effort_weight,
            effort_price: self.price.clone(),
            risk: self.cfg.risk,
            plants: self.drawn.clone(),
            stop: self.stop_rule(),
            stop_active: self.cfg.stop.is_some(),
            stopped: self.stopped(),
            converged: self.converged(),
            position: self.positions(),
        }
    }

    /// `learning.csv`.
    pub fn csv(&self) -> String {
        let n = self.sc.plant.dof();
        let mut cols = vec!["iteration".to_string(), "cost".into(), "diverged".into()];
        for j in 1..=n {
            cols.push(format!("kp{j}"));
            cols.push(format!("kd{j}"));
        }
        cols.push("es_signal".into());
        cols.push("es_highpass".into());
        for j in 1..=n {
            cols.push(format!("theta_kp{j}"));
            cols.push(format!("theta_kd{j}"));
        }
        cols.push("tracking".into());
        cols.push("effort".into());
        for j in 1..=n {
            cols.push(format!("grad_kp{j}"));
            cols.push(format!("grad_kd{j}"));
        }
        let opt = |v: Option<f64>| v.map_or_else(String::new, |x| x.to_string());
        let mut out = cols.join(",") + "\n";
        for r in &self.rows {
            let mut row = vec![
                r.iteration.to_string(),
                r.cost.to_string(),
                (r.diverged as u8).to_string(),
            ];
            row.extend(r.gains.iter().map(|v| v.to_string()));
            row.push(r.signal.to_string());
            row.push(r.highpass.to_string());
            row.extend(r.theta.iter().map(|v| v.to_string()));
            row.push(opt(r.tracking));
            row.push(opt(r.effort));
            row.extend(r.gradient.iter().map(|v| v.to_string()));
            out.push_str(&row.join(","));
            out.push('\n');
        }
        out
    }
}

/// The tuner of `scheme` over the start gains `nominal` in the box `[lo, hi]`; `seed` (the
/// plant's) seeds SPSA, CMA-ES and Bayesian optimisation unless their settings name one;
/// `budget` (the iterations of this run) bounds CMA-ES's population and Bayesian
/// optimisation's initial design.
pub fn build_tuner(
    cfg: &LearningConfig,
    scheme: LearnScheme,
    nominal: &[f64],
    names: &[String],
    (lo, hi): (&[f64], &[f64]),
    (seed, budget): (u64, u64),
) -> Result<Box<dyn Tuner>> {
    let bx = (lo.to_vec(), hi.to_vec());
    Ok(match scheme {
        LearnScheme::Es | LearnScheme::Spsa => {
            let mut es_cfg = cfg.es.clone();
            es_cfg.min = bx.0;
            es_cfg.max = bx.1;
            if scheme == LearnScheme::Spsa {
                es_cfg.scheme = Scheme::Spsa;
                // The scenario's defaults: A a tenth of the gradient estimates, the plant's seed.
                let sp = es_cfg.spsa.get_or_insert_with(SpsaConfig::default);
                sp.stability.get_or_insert(cfg.iterations as f64 / 20.0);
                sp.seed.get_or_insert(seed);
            }
            Box::new(ExtremumSeeking::new(es_cfg, nominal.to_vec(), names)?)
        }
        LearnScheme::Cmaes => Box::new(BoxSearch::cmaes(
            &cfg.cmaes.clone().unwrap_or_default(),
            names,
            nominal.to_vec(),
            bx,
            budget,
            seed,
        )?),
        LearnScheme::Bo => Box::new(BoxSearch::bo(
            &cfg.bo.clone().unwrap_or_default(),
            names,
            nominal.to_vec(),
            bx,
            budget,
            seed,
        )?),
    })
}

/// Median of a non-empty slice (the mean of the middle two for an even length).
fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let m = s.len() / 2;
    if s.len() % 2 == 1 {
        s[m]
    } else {
        0.5 * (s[m - 1] + s[m])
    }
}

/// The stopping rule on a cost history: with `s_t` the median of the last `W` costs up to
/// iteration `t`, the relative change `|s_t - s_(t-1)| / |s_(t-1)|` has stayed below
/// `rel_tol` for the last `W` iterations (so at least `2 W` costs are needed). A
/// non-finite cost in the windows never counts as converged.
pub fn stop_rule_holds(costs: &[f64], rule: &StopRule) -> bool {
    let w = rule.window as usize;
    if w == 0 || costs.len() < 2 * w {
        return false;
    }
    let n = costs.len();
    let smoothed = |t: usize| median(&costs[t + 1 - w..=t]);
    let mut prev = smoothed(n - 1 - w);
    for t in n - w..n {
        let s = smoothed(t);
        let rel = (s - prev).abs() / prev.abs();
        if !(rel.is_finite() && rel < rule.rel_tol) {
            return false;
        }
        prev = s;
    }
    true
}

/// Checks a vector of the tuned size whose entries lie within their bounds.
fn check_within(key: &str, v: &[f64], bounds: &[(f64, f64)]) -> std::result::Result<(), String> {
    if v.len() != bounds.len() {
        return Err(format!(
            "{key} has {} entries but {} gains are tuned",
            v.len(),
            bounds.len()
        ));
    }
    // Room for rounding at the bounds.
    let slack = |x: f64| 1e-9 * x.abs().max(1.0);
    for (i, (x, (lo, hi))) in v.iter().zip(bounds).enumerate() {
        if !(x.is_finite() && *x >= lo - slack(*lo) && *x <= hi + slack(*hi)) {
            return Err(format!(
                "{key}, entry {} = {}: must be a finite number in [{}, {}]",
                i + 1,
                show(*x),
                show(*lo),
                show(*hi)
            ));
        }
    }
    Ok(())
}

/// Checks row `k` of a checkpoint.
fn check_row(
    k: usize,
    r: &LearnRow,
    gains: &[(f64, f64)],
    theta: &[(f64, f64)],
) -> std::result::Result<(), String> {
    let key = format!("rows[{k}]");
    if r.iteration != k as u64 + 1 {
        return Err(format!(
            "{key}.iteration = {}: must be {}",
            r.iteration,
            k + 1
        ));
    }
    // Infinite when no finite cost existed yet to scale a penalty by.
    if r.cost.is_nan() || r.cost < 0.0 {
        return Err(format!(
            "{key}.cost = {}: must be a number >= 0",
            show(r.cost)
        ));
    }
    if r.highpass.is_infinite() || r.signal.is_infinite() {
        return Err(format!("{key}: the tuner's signals must not be infinite"));
    }
    check_within(&format!("{key}.gains"), &r.gains, gains)?;
    check_within(&format!("{key}.theta"), &r.theta, theta)?;
    if !(r.gradient.is_empty() || r.gradient.len() == gains.len())
        || r.gradient.iter().any(|g| !g.is_finite())
    {
        return Err(format!(
            "{key}.gradient: must hold {} finite numbers (or none, in older checkpoints)",
            gains.len()
        ));
    }
    for (k, v) in [("tracking", r.tracking), ("effort", r.effort)] {
        if v.is_some_and(|x| !(x.is_finite() && x >= 0.0)) {
            return Err(format!("{key}.{k}: must be a finite number >= 0"));
        }
    }
    Ok(())
}

/// Where `learn --out DIR` keeps its checkpoint: `DIR.checkpoint.json`, beside the folder.
pub fn checkpoint_path(out: &Path) -> PathBuf {
    // `file_name` ignores a trailing slash: `res/` keeps its checkpoint beside it too.
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    out.with_file_name(format!("{name}.checkpoint.json"))
}

/// Writes a checkpoint atomically, sealed with an integrity hash over its content
/// ([`crate::util::fsguard::seal`]).
pub fn write_checkpoint(path: &Path, cp: &Checkpoint) -> Result<()> {
    let v = serde_json::to_value(cp).map_err(|e| Error::Config(e.to_string()))?;
    crate::util::output::write_atomic(path, crate::util::fsguard::seal(v).as_bytes())
}

/// Reads a checkpoint (a regular file of at most [`crate::util::fsguard::MAX_STATE_BYTES`]): one
/// edited since the tool wrote it, or without an integrity hash, is refused; its fields are
/// then checked against the learner by [`Learner::restore`].
pub fn read_checkpoint(path: &Path) -> Result<Checkpoint> {
    let text = crate::util::fsguard::read_input_text(
        path,
        "checkpoint",
        crate::util::fsguard::MAX_STATE_BYTES,
    )?;
    let v =
        crate::util::fsguard::unseal(path, &text, "learning checkpoint").map_err(Error::Config)?;
    parse_checkpoint(path, &v.to_string())
}

/// Parses the text of a checkpoint; `path` names it in messages.
pub fn parse_checkpoint(path: &Path, text: &str) -> Result<Checkpoint> {
    serde_json::from_str(text).map_err(|e| {
        Error::Config(format!(
            "{}: not a checkpoint: {}",
            path.display(),
            crate::util::fsguard::clip(&e.to_string(), 200)
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stop_rule_holds_on_a_settled_cost_and_not_on_a_falling_one() {
        let rule = StopRule {
            window: 4,
            rel_tol: 1e-3,
        };
        // Falls geometrically, then settles at 1 with a dither-like wobble the median (of
        // an even window: the mean of the middle two) removes.
        let settled: Vec<f64> = (0..60)
            .map(|i| {
                if i < 30 {
                    2f64.powi(30 - i)
                } else {
                    1.0 + if i % 2 == 0 { 0.05 } else { -0.05 }
                }
            })
            .collect();
        assert!(stop_rule_holds(&settled, &rule));
        assert!(!stop_rule_holds(&settled[..35], &rule), "still falling");
        // Falling by 1 % per iteration never settles.
        let falling: Vec<f64> = (0..200).map(|i| 0.99f64.powi(i)).collect();
        assert!(!stop_rule_holds(&falling, &rule));
        // Too short a history, and infinite costs, never count.
        assert!(!stop_rule_holds(&[1.0; 7], &rule));
        assert!(stop_rule_holds(&[1.0; 8], &rule));
        let mut inf = vec![1.0; 20];
        inf[17] = f64::INFINITY;
        inf[18] = f64::INFINITY;
        inf[19] = f64::INFINITY;
        assert!(!stop_rule_holds(&inf, &rule));
    }

    #[test]
    fn cvar_is_the_mean_of_the_worst_share() {
        let c = [1.0, 4.0, 2.0, 3.0];
        assert_eq!(Risk::default().combine(&c), 2.5);
        let cvar = |a| Risk::Cvar(crate::config::learning::Cvar { cvar: a });
        assert_eq!(cvar(0.25).combine(&c), 4.0);
        assert_eq!(cvar(0.5).combine(&c), 3.5);
        assert_eq!(cvar(0.3).combine(&c), 3.5, "ceil(0.3 * 4) = 2 plants");
        assert_eq!(cvar(1.0).combine(&c), 2.5);
        assert_eq!(cvar(0.2).combine(&[7.0]), 7.0);
    }
}
