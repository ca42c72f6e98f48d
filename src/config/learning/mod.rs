//! `[learning]` of a scenario file (extremum-seeking settings) and the gains file that
//! learning writes (`gains.toml`). Declarations only.

mod bounds;
mod es;
mod gains_file;
mod tuners;

use serde::{Deserialize, Serialize};

pub(crate) use bounds::{GainBound, GainBounds};
pub(crate) use es::{AutoWord, CostSignal, DitherFrequencies, Parametrization};
pub use es::{EsConfig, Scheme, SpsaConfig};
pub(crate) use gains_file::GainPosition;
pub use gains_file::{BoundSide, GainsFile, Stopped};
pub use tuners::{recommended_scheme, BoConfig, CmaesConfig, LearnScheme};

use crate::config::locate;
use crate::util::error::Result;
use crate::util::fsguard::MAX_ITERATIONS;
use crate::util::validate;

/// `[learning]` of a scenario.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearningConfig {
    /// Name of the scenario's `pdr` controller whose Kp, Kd are learned; its gains are the
    /// nominal (starting) gains.
    pub controller: String,
    pub iterations: u64,
    /// Write a checkpoint every this many iterations (0: only on interruption).
    #[serde(default = "default_checkpoint")]
    pub checkpoint_every: u64,
    /// Give each iteration its own realisation of the plant's random streams (noise
    /// disturbances, sensor noise): iteration I uses a seed derived from the plant seed and I.
    /// Off (the default), every iteration sees the same realisation.
    #[serde(default)]
    pub vary_seed: bool,
    /// Cost weights: `Q = integral of e^T C1 e + e_dot^T C2 e_dot dt`, diagonals.
    pub c1: Vec<f64>,
    pub c2: Vec<f64>,
    /// Price of effort `rho` (dimensionless): each plant's cost is
    /// `Q + rho (Q_0 / E_0) E`, with `E` the integral of the applied torque squared and
    /// `Q_0`, `E_0` the tracking cost and effort of the start gains (docs/learning.md).
    /// 0 (the default): the paper's cost, unchanged.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub effort_weight: f64,
    /// Stopping rule besides the budget; absent: learning runs the whole budget.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop: Option<StopRule>,
    /// Number of plants each iteration's gains are scored on: 1 (the default) is the
    /// scenario's plant; more are drawn from the scenario's `[sweep]` ranges.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub plants: u64,
    /// How the plants' costs combine: `"mean"` (the default) or `{ cvar = alpha }`.
    #[serde(default, skip_serializing_if = "Risk::is_mean")]
    pub risk: Risk,
    /// The tuner: `es` (sinusoidal extremum seeking, the paper's), `spsa`, `cmaes` or `bo`.
    /// Absent: the tuner `[learning.es]` sets up (its `scheme = "spsa"`, or the sinusoid's
    /// amplitudes), and without one the recommended scheme for the number of gains
    /// ([`recommended_scheme`]). `es` with `[learning.es] scheme = "spsa"` is SPSA (extremum
    /// seeking with the simultaneous-perturbation estimator, the older spelling).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scheme: Option<LearnScheme>,
    /// The box of the gains, flat kp1, kd1, kp2, kd2, ... (or `[learning.es] min`, `max`;
    /// default: a tenth to ten times the start gains). Each entry is a number or a factor of
    /// the start gain (`"x0.1"`); one factor (`min = "x0.1"`) is for every gain. The resolved
    /// scenario records the absolute numbers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min: Option<GainBounds>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max: Option<GainBounds>,
    /// CMA-ES settings (`scheme = "cmaes"` only; defaults when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cmaes: Option<CmaesConfig>,
    /// Bayesian-optimisation settings (`scheme = "bo"` only; defaults when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bo: Option<BoConfig>,
    /// Extremum-seeking and SPSA settings.
    #[serde(default, skip_serializing_if = "EsConfig::is_unset")]
    pub es: EsConfig,
}

fn default_checkpoint() -> u64 {
    50
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn one() -> u64 {
    1
}

fn is_one(v: &u64) -> bool {
    *v == 1
}

/// Most plants a learning iteration may score its gains on.
pub(crate) const MAX_LEARN_PLANTS: u64 = 256;

/// `[learning] stop = { window = W, rel_tol = x }`: stop when the relative change of the
/// moving median of the cost over `W` iterations stays below `rel_tol` for `W` iterations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StopRule {
    #[serde(default = "default_window")]
    pub window: u64,
    #[serde(default = "default_rel_tol")]
    pub rel_tol: f64,
}

fn default_window() -> u64 {
    25
}

fn default_rel_tol() -> f64 {
    1e-3
}

impl Default for StopRule {
    /// The rule by which a run without `stop` is judged (not stopped): W = 25, 1e-3.
    fn default() -> Self {
        StopRule {
            window: default_window(),
            rel_tol: default_rel_tol(),
        }
    }
}

/// The word `mean` in `risk = "mean"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MeanWord {
    Mean,
}

/// The table `{ cvar = alpha }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cvar {
    pub cvar: f64,
}

/// How the costs of several plants combine into one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Risk {
    /// The mean over the plants.
    Mean(MeanWord),
    /// CVaR_alpha: the mean of the worst `ceil(alpha K)` of the K plants' costs.
    Cvar(Cvar),
}

impl<'de> Deserialize<'de> for Risk {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error as _;
        let v = toml::Value::deserialize(d)?;
        if v.is_table() {
            // The table form: its own error (a missing `cvar`, an unknown key) says more.
            return v.try_into().map(Risk::Cvar).map_err(D::Error::custom);
        }
        locate::one_of(v, "\"mean\" or a table { cvar = alpha }", |v| {
            v.clone().try_into().map(Risk::Mean).map_err(|_| v)
        })
        .map_err(D::Error::custom)
    }
}

impl Default for Risk {
    fn default() -> Self {
        Risk::Mean(MeanWord::Mean)
    }
}

impl Risk {
    fn is_mean(&self) -> bool {
        matches!(self, Risk::Mean(_))
    }

    /// Combines per-plant costs (in plant order, so the result is the same whatever
    /// evaluated them).
    pub fn combine(&self, costs: &[f64]) -> f64 {
        match self {
            Risk::Mean(_) => costs.iter().sum::<f64>() / costs.len() as f64,
            Risk::Cvar(Cvar { cvar }) => {
                let mut v = costs.to_vec();
                v.sort_by(|a, b| b.total_cmp(a));
                let m = ((cvar * v.len() as f64).ceil() as usize).clamp(1, v.len());
                v[..m].iter().sum::<f64>() / m as f64
            }
        }
    }
}

impl LearningConfig {
    /// Checks the keys of effort, stopping and robust learning.
    pub(crate) fn check_extensions(&self) -> Result<()> {
        let rho = self.effort_weight;
        if !(rho.is_finite() && rho >= 0.0) {
            return Err(validate::config(format!(
                "learning.effort_weight = {}: must be a finite number >= 0",
                validate::show(rho)
            )));
        }
        if let Some(s) = &self.stop {
            if s.window == 0 || s.window > MAX_ITERATIONS {
                return Err(validate::config(format!(
                    "learning.stop.window = {}: must be in 1..={MAX_ITERATIONS}",
                    s.window
                )));
            }
            if !(s.rel_tol.is_finite() && s.rel_tol > 0.0 && s.rel_tol < 1.0) {
                return Err(validate::config(format!(
                    "learning.stop.rel_tol = {}: must be in (0, 1)",
                    s.rel_tol
                )));
            }
        }
        if self.plants == 0 || self.plants > MAX_LEARN_PLANTS {
            return Err(validate::config(format!(
                "learning.plants = {}: must be in 1..={MAX_LEARN_PLANTS}",
                self.plants
            )));
        }
        if let Risk::Cvar(Cvar { cvar }) = self.risk {
            if !(cvar > 0.0 && cvar <= 1.0) {
                return Err(validate::config(format!(
                    "learning.risk = {{ cvar = {cvar} }}: alpha must be in (0, 1]"
                )));
            }
        }
        Ok(())
    }
}
