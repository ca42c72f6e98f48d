//! The learner: a scenario, its tuner and its learning plants, iteration by iteration.

use serde::Serialize;

use crate::config::learning::GainPosition;
use crate::config::learning::StopRule;
use crate::config::learning::Stopped;
use crate::control::FeedbackGains;
use crate::scenario::Scenario;
use crate::scenario::{combined_print, input_prints, InputPrint};
use crate::sim::Plant;
use crate::tune::{BoxSearch, ExtremumSeeking, LearnScheme, Scheme, SpsaConfig, Tuner};
use crate::util::error::{Error, Result};
use crate::util::fsguard::MAX_ITERATIONS;
use crate::util::validate::{show, Kind, Sign};

use super::cost::run_plant;
use super::{
    stop_rule_holds, CostSettings, EffortPrice, Evaluation, LearnRow, LearningConfig, PlantScore,
};

/// A learning plant: its sweep index, plant seed and drawn values (`learning.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LearnPlant {
    pub sample: u64,
    pub seed: u64,
    pub values: Vec<f64>,
}

/// A learning run in progress.
pub struct Learner {
    pub(super) sc: Scenario,
    pub(super) cfg: LearningConfig,
    pub(super) ctrl: usize,
    pub(super) es: Box<dyn Tuner>,
    pub(super) scheme: LearnScheme,
    /// The box of the gains.
    pub(super) lo: Vec<f64>,
    pub(super) hi: Vec<f64>,
    pub(super) rows: Vec<LearnRow>,
    pub(super) fingerprint: String,
    pub(super) inputs: Vec<InputPrint>,
    /// The starting gains, flat.
    pub(super) nominal: Vec<f64>,
    /// With `plants` > 1, the learning plants (the scenario's own plant is then unused).
    pub(super) pool: Vec<Scenario>,
    pub(super) drawn: Vec<LearnPlant>,
    pub(super) threads: Option<rayon::ThreadPool>,
    pub(super) price: Option<EffortPrice>,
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
    pub(crate) fn with_budget(sc: Scenario, budget: Option<u64>) -> Result<Self> {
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
        crate::util::fsguard::cap_threads(threads)?;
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
    pub(crate) fn stop_rule(&self) -> StopRule {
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

    pub(super) fn cost_settings(&self) -> CostSettings {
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
