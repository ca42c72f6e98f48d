//! CMA-ES and Bayesian optimisation as gain tuners: the search runs on the unit cube of the
//! log box, `k_i = min_i (max_i / min_i)^(u_i)`, so that every gain moves in relative
//! terms and one step size fits gains of any magnitude.
//!
//! Episode 1 scores the start gains themselves (so the first cost is theirs, as for every
//! scheme in the benchmark); CMA-ES then samples around them, and Bayesian optimisation
//! counts them as the first point of its design. A diverged episode scores
//! `divergence_penalty * Q_1`. The estimate is CMA-ES's mean, or the cheapest point Bayesian
//! optimisation has scored. theta is `ln(k / k_start)` of the estimate.

use serde::{Deserialize, Serialize};

use super::bo::{Bo, BoState};
use super::cmaes::{Cmaes, CmaesState};
use super::{EsState, EsStep, Tuner, TunerReport};
use crate::config::learning::{BoConfig, CmaesConfig, CostSignal, LearnScheme, Parametrization};
use crate::util::error::{Error, Result};
use crate::util::opt::Opt;

/// The scheme-specific part of a checkpoint of CMA-ES or Bayesian optimisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SearchState {
    Cmaes(CmaesState),
    Bo(BoState),
}

impl SearchState {
    pub fn scheme(&self) -> LearnScheme {
        match self {
            SearchState::Cmaes(_) => LearnScheme::Cmaes,
            SearchState::Bo(_) => LearnScheme::Bo,
        }
    }
}

/// How a CMA-ES or Bayesian-optimisation tuner was set up (`learning.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SearchReport {
    /// CMA-ES: candidates per generation. BO: points of the initial design.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub population: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma0: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub initial: Option<usize>,
    pub seed: u64,
    pub divergence_penalty: f64,
    /// The box, flat like the gains.
    pub min: Vec<f64>,
    pub max: Vec<f64>,
}

#[derive(Debug, Clone)]
enum Core {
    Cmaes(Cmaes),
    Bo(Bo),
}

/// CMA-ES or Bayesian optimisation over the log box of the gains.
#[derive(Debug, Clone)]
pub struct BoxSearch {
    names: Vec<String>,
    nominal: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    penalty: f64,
    core: Core,
    report: SearchReport,
    state: EsState,
}

fn check_penalty(key: &str, p: f64) -> Result<()> {
    if p.is_finite() && p >= 1.0 {
        Ok(())
    } else {
        Err(Error::Config(format!(
            "{key}.divergence_penalty = {p}: must be a finite number >= 1"
        )))
    }
}

/// The box of a search over the log of the gains: one `0 < min < max` pair per gain, all
/// finite, and the start gains inside it.
fn check_box(key: &str, nominal: &[f64], lo: &[f64], hi: &[f64]) -> Result<()> {
    let n = nominal.len();
    if n == 0 || lo.len() != n || hi.len() != n {
        return Err(Error::Config(format!(
            "{key}: the box has {} lower and {} upper bounds for {n} start values",
            lo.len(),
            hi.len()
        )));
    }
    for i in 0..n {
        let (l, h, x) = (lo[i], hi[i], nominal[i]);
        if !(l.is_finite() && h.is_finite() && l > 0.0 && l < h) {
            return Err(Error::Config(format!(
                "{key}: bound {} is [{l}, {h}]: the log box needs finite 0 < min < max",
                i + 1
            )));
        }
        if !(x.is_finite() && l <= x && x <= h) {
            return Err(Error::Config(format!(
                "{key}: start value {} = {x} lies outside its bounds [{l}, {h}]",
                i + 1
            )));
        }
    }
    Ok(())
}

impl BoxSearch {
    /// The start gains in the unit cube of the log box.
    fn unit_start(nominal: &[f64], lo: &[f64], hi: &[f64]) -> Vec<f64> {
        (0..nominal.len())
            .map(|i| ((nominal[i] / lo[i]).ln() / (hi[i] / lo[i]).ln()).clamp(0.0, 1.0))
            .collect()
    }

    /// The checks every search's settings share under `key` (the divergence penalty, the
    /// start gains inside their box), then [`Self::unit_start`].
    fn checked_start(
        key: &str,
        penalty: f64,
        nominal: &[f64],
        lo: &[f64],
        hi: &[f64],
    ) -> Result<Vec<f64>> {
        check_penalty(key, penalty)?;
        check_box(key, nominal, lo, hi)?;
        Ok(Self::unit_start(nominal, lo, hi))
    }

    /// The tuner around a search; the box `[lo, hi]` must be checked
    /// ([`crate::config::learning::LearningConfig::gain_box`]).
    fn with_core(
        names: &[String],
        nominal: Vec<f64>,
        (lo, hi): (Vec<f64>, Vec<f64>),
        core: Core,
        report: SearchReport,
    ) -> Self {
        let n = nominal.len();
        let mut s = BoxSearch {
            names: names.to_vec(),
            nominal,
            lo,
            hi,
            penalty: report.divergence_penalty,
            core,
            report,
            state: EsState::fresh(n),
        };
        s.sync();
        s
    }

    /// CMA-ES from the start gains `nominal` inside `[lo, hi]`; `budget` episodes (the
    /// population must fit in it); `seed` unless the settings name one.
    pub fn cmaes(
        cfg: &CmaesConfig,
        names: &[String],
        nominal: Vec<f64>,
        (lo, hi): (Vec<f64>, Vec<f64>),
        budget: u64,
        seed: u64,
    ) -> Result<Self> {
        const K: &str = "learning.cmaes";
        let u0 = Self::checked_start(K, cfg.divergence_penalty, &nominal, &lo, &hi)?;
        let n = u0.len();
        let (zero, one) = (vec![0.0; n], vec![1.0; n]);
        let seed = cfg.seed.unwrap_or(seed);
        let c = Cmaes::new(K, &u0, cfg.sigma0, cfg.population, &zero, &one, seed)?;
        let lambda = c.population() as u64;
        if lambda + 1 > budget {
            return Err(Error::Config(format!(
                "{K}.population = {lambda}: larger than a budget of {budget} iterations allows (the start gains and at least one generation need {})",
                lambda + 1
            )));
        }
        let report = SearchReport {
            population: Some(c.population()),
            sigma0: Some(cfg.sigma0),
            initial: None,
            seed,
            divergence_penalty: cfg.divergence_penalty,
            min: lo.clone(),
            max: hi.clone(),
        };
        Ok(Self::with_core(
            names,
            nominal,
            (lo, hi),
            Core::Cmaes(c),
            report,
        ))
    }

    /// Bayesian optimisation from the start gains `nominal` inside `[lo, hi]`.
    pub fn bo(
        cfg: &BoConfig,
        names: &[String],
        nominal: Vec<f64>,
        (lo, hi): (Vec<f64>, Vec<f64>),
        budget: u64,
        seed: u64,
    ) -> Result<Self> {
        const K: &str = "learning.bo";
        let u0 = Self::checked_start(K, cfg.divergence_penalty, &nominal, &lo, &hi)?;
        let n = u0.len();
        let initial = cfg.initial.unwrap_or(n + 1);
        if initial as u64 > budget {
            return Err(Error::Config(format!(
                "{K}.initial = {initial}: larger than the budget of {budget} iterations"
            )));
        }
        let seed = cfg.seed.unwrap_or(seed);
        let b = Bo::new(K, Some(&u0), initial, &vec![0.0; n], &vec![1.0; n], seed)?;
        let report = SearchReport {
            population: None,
            sigma0: None,
            initial: Some(initial),
            seed,
            divergence_penalty: cfg.divergence_penalty,
            min: lo.clone(),
            max: hi.clone(),
        };
        Ok(Self::with_core(
            names,
            nominal,
            (lo, hi),
            Core::Bo(b),
            report,
        ))
    }

    fn gains(&self, u: &[f64]) -> Vec<f64> {
        (0..u.len())
            .map(|i| {
                let k = self.lo[i] * (self.hi[i] / self.lo[i]).powf(u[i]);
                k.clamp(self.lo[i], self.hi[i])
            })
            .collect()
    }

    fn sync(&mut self) {
        self.state.search = Some(match &self.core {
            Core::Cmaes(c) => SearchState::Cmaes(c.state().clone()),
            Core::Bo(b) => SearchState::Bo(b.state().clone()),
        });
        self.state.theta = self
            .estimate()
            .iter()
            .zip(&self.nominal)
            .map(|(k, k0)| (k / k0).ln())
            .collect();
    }
}

impl Tuner for BoxSearch {
    fn scheme(&self) -> LearnScheme {
        match self.core {
            Core::Cmaes(_) => LearnScheme::Cmaes,
            Core::Bo(_) => LearnScheme::Bo,
        }
    }

    fn probe(&self) -> Vec<f64> {
        if self.state.iteration == 0 {
            return self.nominal.clone();
        }
        match &self.core {
            Core::Cmaes(c) => self.gains(c.ask()),
            Core::Bo(b) => self.gains(&b.ask()),
        }
    }

    fn estimate(&self) -> Vec<f64> {
        match &self.core {
            Core::Cmaes(c) => self.gains(&c.mean()),
            Core::Bo(_) => self
                .state
                .best_gains
                .clone()
                .unwrap_or_else(|| self.nominal.clone()),
        }
    }

    fn update(&mut self, cost: Option<f64>) -> EsStep {
        let probe = self.probe();
        let finite = cost.filter(|q| q.is_finite() && *q >= 0.0);
        let q = match (finite, self.state.first_cost) {
            (Some(q), _) => q,
            (None, Some(q1)) => self.penalty * q1,
            (None, None) => f64::INFINITY,
        };
        if q.is_finite() && self.state.first_cost.is_none() {
            self.state.first_cost = Some(q);
        }
        if finite.is_some() && self.state.best_cost.is_none_or(|b| q < b) {
            self.state.best_cost = Some(q);
            self.state.best_gains = Some(probe);
        }
        // What the search ranks: the penalty, or the largest finite number before any
        // finite cost exists.
        let told = q.min(f64::MAX);
        let first = self.state.iteration == 0;
        match &mut self.core {
            Core::Cmaes(c) if !first => c.tell(told),
            Core::Cmaes(_) => {}
            Core::Bo(b) => b.tell(told),
        }
        self.state.iteration += 1;
        self.sync();
        EsStep {
            cost: q,
            signal: if q.is_finite() {
                q.max(f64::MIN_POSITIVE).ln()
            } else {
                f64::NAN
            },
            highpass: 0.0,
            gradient: vec![0.0; self.nominal.len()],
        }
    }

    fn state(&self) -> &EsState {
        &self.state
    }

    fn restore(&mut self, s: EsState) -> Result<()> {
        let mine = self.scheme();
        let theirs = s.search.as_ref().map(SearchState::scheme);
        if theirs != Some(mine) {
            return Err(Error::Config(format!(
                "the checkpoint was written by scheme = \"{}\", and this learning uses \"{}\": resume with the scheme it was started with, or pass {opt_force} to start over",
                theirs.map_or("es\" or \"spsa", |t| t.name()),
                mine.name(),
                opt_force = Opt::Force
            )));
        }
        if s.theta.len() != self.nominal.len() {
            return Err(Error::Config(format!(
                "checkpoint has {} gains but {} are tuned",
                s.theta.len(),
                self.nominal.len()
            )));
        }
        // Learning costs are tracking costs (or the divergence penalty): never negative.
        let costs = match &s.search {
            Some(SearchState::Cmaes(cs)) => &cs.told,
            Some(SearchState::Bo(bs)) => &bs.costs,
            None => unreachable!("the schemes were compared above"),
        };
        if let Some(c) = costs.iter().find(|c| !(c.is_finite() && **c >= 0.0)) {
            return Err(Error::Config(format!(
                "the checkpoint's {} state holds a cost of {c}: learning costs are finite and >= 0",
                mine.name()
            )));
        }
        match (&mut self.core, s.search.clone()) {
            (Core::Cmaes(c), Some(SearchState::Cmaes(cs))) => c.restore(cs)?,
            (Core::Bo(b), Some(SearchState::Bo(bs))) => b.restore(bs)?,
            _ => unreachable!("the schemes were compared above"),
        }
        self.state = s;
        Ok(())
    }

    fn report(&self) -> TunerReport {
        TunerReport {
            scheme: self.scheme().name().to_string(),
            parametrization: Parametrization::Log,
            cost_signal: CostSignal::Log,
            gains: self.names.clone(),
            max_step: Vec::new(),
            dither: None,
            spsa: None,
            search: Some(self.report.clone()),
        }
    }

    fn describe(&self) -> String {
        let n = self.nominal.len();
        match &self.core {
            Core::Cmaes(c) => format!(
                "CMA-ES on {n} gains in the unit cube of their log box: population {}, sigma0 {}, seed {}; episode 1 scores the start gains",
                c.population(),
                self.report.sigma0.unwrap_or(f64::NAN),
                self.report.seed
            ),
            Core::Bo(_) => format!(
                "Bayesian optimisation (Matern 5/2 GP, expected improvement) on {n} gains in the unit cube of their log box: {} initial points (the start gains first), seed {}",
                self.report.initial.unwrap_or(0),
                self.report.seed
            ),
        }
    }

    fn frequencies_listed(&self) -> bool {
        false
    }
}
