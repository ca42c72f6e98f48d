//! `[learning]` of a scenario file (extremum-seeking settings) and the gains file that
//! learning writes (`gains.toml`). Declarations only.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::controller::FeedbackGains;
use crate::util::error::{Error, Result};
use crate::util::fsguard::{self, MAX_ITERATIONS, MAX_SMALL_STATE_BYTES};
use crate::util::validate::{self, Kind, Sign};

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

/// One bound of `[learning] min` or `max`: an absolute gain or a factor of the start gain.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum GainBound {
    Value(f64),
    /// `"xF"`: F times the start gain (F a finite number > 0).
    Factor(String),
}

/// `[learning] min` or `max` (or `[learning.es] min`, `max`): one factor for every gain, or
/// one bound per gain.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum GainBounds {
    All(String),
    Each(Vec<GainBound>),
}

/// The forms a gain bound takes, for messages.
const BOUND_FORMS: &str = "a list of numbers (one per gain), a factor \"xF\" of the start gains \
                           (\"x0.1\"), or a list mixing numbers and factors";

impl GainBound {
    fn from_value(v: toml::Value) -> std::result::Result<Self, toml::Value> {
        match v {
            toml::Value::Integer(i) => Ok(GainBound::Value(i as f64)),
            toml::Value::Float(f) => Ok(GainBound::Value(f)),
            toml::Value::String(s) => Ok(GainBound::Factor(s)),
            other => Err(other),
        }
    }
}

impl<'de> Deserialize<'de> for GainBound {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        super::locate::one_of(d, "a number or a factor \"xF\" of the start gain", |v| {
            GainBound::from_value(v)
        })
    }
}

impl<'de> Deserialize<'de> for GainBounds {
    /// A string (one factor for all) or a list of numbers and factors; anything else is
    /// refused naming the forms, not serde's "did not match any variant".
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        use serde::de::Error as _;
        let v = toml::Value::deserialize(d)?;
        let got = super::locate::quoted(&v);
        let fail = |what: String| D::Error::custom(format!("got {what}; give {BOUND_FORMS}"));
        match v {
            toml::Value::String(s) => Ok(GainBounds::All(s)),
            toml::Value::Array(a) => a
                .into_iter()
                .enumerate()
                .map(|(i, x)| {
                    GainBound::from_value(x).map_err(|x| {
                        fail(format!("{} in entry {}", super::locate::quoted(&x), i + 1))
                    })
                })
                .collect::<std::result::Result<Vec<_>, _>>()
                .map(GainBounds::Each),
            _ => Err(fail(got)),
        }
    }
}

impl From<Vec<f64>> for GainBounds {
    fn from(v: Vec<f64>) -> Self {
        GainBounds::Each(v.into_iter().map(GainBound::Value).collect())
    }
}

/// The name of flat gain `i` (kp1, kd1, kp2, ...), as in the learning history.
fn gain_name(i: usize) -> String {
    format!(
        "{}{}",
        if i.is_multiple_of(2) { "kp" } else { "kd" },
        i / 2 + 1
    )
}

/// The factor of `"xF"`: `x` immediately followed by a finite number > 0, nothing around
/// it (no spaces), so that a typo is refused instead of read as something else.
fn factor(key: &str, s: &str) -> Result<f64> {
    let f = s
        .strip_prefix('x')
        .filter(|f| f.starts_with(|c: char| c.is_ascii_digit() || c == '.'))
        .and_then(|f| f.parse::<f64>().ok());
    match f {
        Some(f) if f.is_finite() && f > 0.0 => Ok(f),
        _ => Err(validate::config(format!(
            "{key} = \"{}\": a bound is a number or a factor of the start gain such as \"x0.1\" (x immediately followed by a finite number > 0, no spaces)",
            crate::util::fsguard::clip(s, 40)
        ))),
    }
}

/// `F` times the start gain `k` of gain `i`, refused when it is not finite (an overflow).
fn scaled(key: &str, i: usize, s: &str, k: f64) -> Result<f64> {
    let f = factor(key, s)?;
    let b = k * f;
    if b.is_finite() {
        return Ok(b);
    }
    Err(validate::config(format!(
        "{key}, gain {} = \"{}\": the factor times the start gain {} is not finite; give a smaller factor",
        gain_name(i),
        crate::util::fsguard::clip(s, 40),
        validate::show(k)
    )))
}

impl GainBounds {
    /// The absolute bounds for the start gains `nominal` (flat kp1, kd1, ...); `key` names
    /// the list in messages. A list must hold one entry per gain.
    pub fn values(&self, key: &str, nominal: &[f64]) -> Result<Vec<f64>> {
        match self {
            GainBounds::All(s) => nominal
                .iter()
                .enumerate()
                .map(|(i, k)| scaled(key, i, s, *k))
                .collect(),
            GainBounds::Each(v) => {
                if v.len() != nominal.len() {
                    return Err(validate::config(format!(
                        "{key} has {} entries but there are {} gains (kp and kd of {} joints)",
                        v.len(),
                        nominal.len(),
                        nominal.len() / 2
                    )));
                }
                v.iter()
                    .zip(nominal)
                    .enumerate()
                    .map(|(i, (b, k))| match b {
                        GainBound::Value(x) => Ok(*x),
                        GainBound::Factor(s) => scaled(&format!("{key}[{i}]"), i, s, *k),
                    })
                    .collect()
            }
        }
    }

    /// Whether any bound is a factor of the start gain.
    pub fn is_relative(&self) -> bool {
        match self {
            GainBounds::All(_) => true,
            GainBounds::Each(v) => v.iter().any(|b| matches!(b, GainBound::Factor(_))),
        }
    }
}

/// The tuner of `[learning]` (docs/tuners.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LearnScheme {
    /// Multi-parametric extremum seeking with sinusoidal dithers (the paper's).
    Es,
    /// Simultaneous-perturbation stochastic approximation.
    Spsa,
    /// Covariance matrix adaptation evolution strategy.
    Cmaes,
    /// Bayesian optimisation: a Gaussian process and expected improvement.
    Bo,
}

impl LearnScheme {
    pub const ALL: [LearnScheme; 4] = [
        LearnScheme::Es,
        LearnScheme::Spsa,
        LearnScheme::Cmaes,
        LearnScheme::Bo,
    ];

    /// The name in scenario files and tables.
    pub fn name(self) -> &'static str {
        match self {
            LearnScheme::Es => "es",
            LearnScheme::Spsa => "spsa",
            LearnScheme::Cmaes => "cmaes",
            LearnScheme::Bo => "bo",
        }
    }

    /// Parses a name (`es`, `spsa`, `cmaes`, `bo`), with the list in the error.
    pub fn parse(s: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                Error::Config(format!(
                    "unknown scheme '{}': must be one of es, spsa, cmaes, bo",
                    fsguard::clip(s, 40)
                ))
            })
    }
}

/// Most gains for which Bayesian optimisation is the default: the largest problem of the
/// benchmark (the 7-DOF arm's 14 gains).
pub const BO_DEFAULT_MAX_GAINS: usize = 14;

/// The scheme `[learning]` uses when none is named, by the number of tuned gains: what the
/// tuner benchmark (`cobot-track study tuners`, docs/tuners.md) recommends. Bayesian
/// optimisation reached 5 % of the start cost first on all three arms (4, 12 and 14 gains:
/// median 5, 9 and 9 episodes, against CMA-ES's 14, 45 and 22). Above 14 gains nothing was
/// measured; CMA-ES, second on every arm, takes over there, as its cost per episode does not
/// grow with the episodes.
pub fn recommended_scheme(gains: usize) -> LearnScheme {
    if gains <= BO_DEFAULT_MAX_GAINS {
        LearnScheme::Bo
    } else {
        LearnScheme::Cmaes
    }
}

/// `[learning.cmaes]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CmaesConfig {
    /// Candidates per generation lambda; default `4 + floor(3 ln n)`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub population: Option<usize>,
    /// Initial step size, as a fraction of the box's width in log space.
    #[serde(default = "default_sigma0")]
    pub sigma0: f64,
    /// Seed of the candidates; default the plant seed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Cost of a diverged episode, as a multiple of the first episode's.
    #[serde(default = "default_penalty")]
    pub divergence_penalty: f64,
}

impl Default for CmaesConfig {
    fn default() -> Self {
        CmaesConfig {
            population: None,
            sigma0: default_sigma0(),
            seed: None,
            divergence_penalty: default_penalty(),
        }
    }
}

fn default_sigma0() -> f64 {
    0.25
}

/// `[learning.bo]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoConfig {
    /// Points of the initial design (the start gains and a Latin hypercube) before the
    /// Gaussian process proposes; default `n + 1`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<usize>,
    /// Seed of the design and the candidates; default the plant seed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Cost of a diverged episode, as a multiple of the first episode's.
    #[serde(default = "default_penalty")]
    pub divergence_penalty: f64,
}

impl Default for BoConfig {
    fn default() -> Self {
        BoConfig {
            initial: None,
            seed: None,
            divergence_penalty: default_penalty(),
        }
    }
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
pub const MAX_LEARN_PLANTS: u64 = 256;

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
        super::locate::one_of(v, "\"mean\" or a table { cvar = alpha }", |v| {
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
    pub fn check_extensions(&self) -> Result<()> {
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

impl LearningConfig {
    /// The scheme this learning uses for `gains` tuned gains, after checking that the
    /// settings it is given belong to it.
    pub fn resolved_scheme(&self, gains: usize) -> Result<LearnScheme> {
        use LearnScheme::*;
        let es_says = match self.es.scheme {
            Scheme::Spsa => Some(Spsa),
            Scheme::Sinusoid if !self.es.amplitudes.is_empty() || self.es.frequencies.is_some() => {
                Some(Es)
            }
            Scheme::Sinusoid => None,
        };
        let scheme = match (self.scheme, es_says) {
            // Extremum seeking whose gradient estimator is simultaneous perturbation: the
            // older spelling of SPSA.
            (Some(Es), Some(Spsa)) => Spsa,
            (Some(s @ (Cmaes | Bo)), _) => {
                if let Some(k) = self.es.scheme_setting() {
                    return Err(validate::config(format!(
                        "learning.es.{k}: only with scheme = \"es\" or \"spsa\" (learning.scheme = \"{}\")",
                        s.name()
                    )));
                }
                s
            }
            (Some(s), _) => s,
            (None, Some(s)) => s,
            (None, None) => recommended_scheme(gains),
        };
        for (set, table, own) in [
            (self.cmaes.is_some(), "cmaes", Cmaes),
            (self.bo.is_some(), "bo", Bo),
        ] {
            if set && scheme != own {
                return Err(validate::config(format!(
                    "learning.{table}: only with scheme = \"{table}\" (this learning uses \"{}\")",
                    scheme.name()
                )));
            }
        }
        Ok(scheme)
    }

    /// `[learning] min` and `max` (and `[learning.es] min`, `max`) with every factor of the
    /// start gains `nominal` replaced by its absolute value, for the resolved scenario;
    /// unchanged when the bounds are wrong (the box's checks report them).
    pub fn absolute_bounds(&mut self, nominal: &[f64]) {
        for (key, b) in [
            ("learning.min", &mut self.min),
            ("learning.max", &mut self.max),
        ] {
            if let Some(v) = b.as_ref().filter(|v| v.is_relative()) {
                if let Ok(x) = v.values(key, nominal) {
                    *b = Some(x.into());
                }
            }
        }
        let es = &mut self.es;
        for (key, given, abs) in [
            ("learning.es.min", &mut es.given_min, &mut es.min),
            ("learning.es.max", &mut es.given_max, &mut es.max),
        ] {
            if !abs.is_empty() {
                *given = None;
            } else if let Some(x) = given.as_ref().and_then(|v| v.values(key, nominal).ok()) {
                *abs = x;
                *given = None;
            }
        }
    }

    /// `[learning.es] min`, `max` in absolute numbers: as set by the program or a
    /// resolution, else as the file gives them (numbers or factors); `None` when neither is.
    fn es_box(&self, nominal: &[f64]) -> Result<Option<(Vec<f64>, Vec<f64>)>> {
        // Numbers the program set (or a resolution wrote) take the place of the file's.
        let side = |key: &str, given: &Option<GainBounds>, abs: &Vec<f64>| match given {
            _ if !abs.is_empty() => Ok(Some(abs.clone())),
            Some(g) => g.values(key, nominal).map(Some),
            None => Ok(None),
        };
        let es = &self.es;
        match (
            side("learning.es.min", &es.given_min, &es.min)?,
            side("learning.es.max", &es.given_max, &es.max)?,
        ) {
            (Some(lo), Some(hi)) => Ok(Some((lo, hi))),
            (None, None) => Ok(None),
            _ => Err(validate::config(
                "learning.es.min and learning.es.max: give both or neither",
            )),
        }
    }

    /// The box `[min, max]` of the gains, checked: one entry per gain, finite, `0 < min <
    /// max`, the start gains inside. Given as `[learning] min, max` or `[learning.es] min,
    /// max`; neither: a tenth to ten times the start gains.
    pub fn gain_box(&self, nominal: &[f64], names: &[String]) -> Result<(Vec<f64>, Vec<f64>)> {
        let es_box = self.es_box(nominal)?;
        let (key, lo, hi) =
            match (&self.min, &self.max, es_box) {
                (None, None, Some((lo, hi))) => ("learning.es", lo, hi),
                (None, None, None) => (
                    "learning",
                    nominal.iter().map(|k| k / 10.0).collect(),
                    nominal.iter().map(|k| k * 10.0).collect(),
                ),
                (Some(a), Some(b), None) => (
                    "learning",
                    a.values("learning.min", nominal)?,
                    b.values("learning.max", nominal)?,
                ),
                (Some(_), Some(_), Some(_)) => return Err(validate::config(
                    "learning.min, max and learning.es.min, max: the box is given twice; keep one",
                )),
                (Some(a), None, _) | (None, Some(a), _) => {
                    // A malformed bound is named first: it is the error to fix.
                    let key = if self.min.is_some() {
                        "learning.min"
                    } else {
                        "learning.max"
                    };
                    a.values(key, nominal)?;
                    return Err(validate::config(
                        "learning.min and learning.max: give both or neither",
                    ));
                }
            };
        check_box(key, (&lo, &hi), nominal, names)?;
        Ok((lo, hi))
    }
}

/// Checks a box of absolute bounds: one entry per gain, each finite and > 0, min below max
/// and the start gain inside; numbers print as [`validate::show`] does.
fn check_box(
    key: &str,
    (lo, hi): (&[f64], &[f64]),
    nominal: &[f64],
    names: &[String],
) -> Result<()> {
    let n = nominal.len();
    let name = |i: usize| names.get(i).cloned().unwrap_or_else(|| gain_name(i));
    for (k, v) in [("min", lo), ("max", hi)] {
        if v.len() != n {
            return Err(validate::config(format!(
                "{key}.{k} has {} entries but there are {n} gains (kp and kd of {} joints)",
                v.len(),
                n / 2
            )));
        }
        if let Some(i) = v.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
            return Err(validate::config(format!(
                "{key}.{k}, gain {} = {}: must be a finite number > 0",
                name(i),
                validate::show(v[i])
            )));
        }
    }
    let show = validate::show;
    for i in 0..n {
        if lo[i] >= hi[i] {
            return Err(validate::config(format!(
                "{key}: the box of {} is empty or a point (min = {} >= max = {}): min must be below max",
                name(i), show(lo[i]), show(hi[i])
            )));
        }
        if !(lo[i] <= nominal[i] && nominal[i] <= hi[i]) {
            return Err(validate::config(format!(
                "{key}: the start gain {} = {} lies outside [min, max] = [{}, {}]",
                name(i),
                show(nominal[i]),
                show(lo[i]),
                show(hi[i])
            )));
        }
    }
    Ok(())
}

/// `gains.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainsFile {
    /// Joint names of the arm the gains were learned on.
    pub joints: Vec<String>,
    pub scenario: String,
    pub iterations: u64,
    pub first_cost: f64,
    pub last_cost: f64,
    /// The learned estimate (without dither) after the last iteration.
    #[serde(rename = "final")]
    pub final_gains: FeedbackGains,
    /// The gains of the cheapest iteration.
    pub best: FeedbackGains,
    pub best_cost: f64,
    /// Why learning ended: `converged` (the stopping rule held) or `budget` (the iterations
    /// ran out). Absent in files written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped: Option<Stopped>,
    /// Whether the stopping rule (the scenario's, or the default one that judges a run
    /// without `stop`) holds at the last iteration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub converged: Option<bool>,
    /// The price of effort `rho` the gains were learned with.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub effort_weight: Option<f64>,
    /// How many plants each iteration was scored on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plants: Option<u64>,
    /// Where each final gain sits in its box, in log space.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub position: Vec<GainPosition>,
}

/// Why a learning run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Stopped {
    Converged,
    Budget,
}

impl Stopped {
    /// The name written in files (`converged`, `budget`), printed the same way.
    pub fn name(self) -> &'static str {
        match self {
            Stopped::Converged => "converged",
            Stopped::Budget => "budget",
        }
    }
}

/// Where a final gain sits relative to its bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BoundSide {
    Inside,
    Lower,
    Upper,
}

impl BoundSide {
    /// The name written in files (`inside`, `lower`, `upper`), printed the same way.
    pub fn name(self) -> &'static str {
        match self {
            BoundSide::Inside => "inside",
            BoundSide::Lower => "lower",
            BoundSide::Upper => "upper",
        }
    }
}

/// A final gain and its place in the box `[min, max]`: `fraction` =
/// `ln(k / min) / ln(max / min)` (0 at the lower bound, 1 at the upper), `at` = `lower`
/// below [`AT_BOUND`], `upper` above `1 - AT_BOUND`, else `inside`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainPosition {
    pub gain: String,
    pub value: f64,
    pub min: f64,
    pub max: f64,
    pub fraction: f64,
    pub at: BoundSide,
}

/// A gain within this fraction of its box (in log space) from a bound is at that bound.
pub const AT_BOUND: f64 = 0.01;

impl GainPosition {
    /// The position of `value` in `[min, max]`.
    pub fn of(gain: &str, value: f64, min: f64, max: f64) -> Self {
        let fraction = if max > min {
            ((value / min).ln() / (max / min).ln()).clamp(0.0, 1.0)
        } else {
            0.5
        };
        GainPosition {
            gain: gain.to_string(),
            value,
            min,
            max,
            fraction,
            at: side(fraction),
        }
    }
}

fn side(fraction: f64) -> BoundSide {
    if fraction <= AT_BOUND {
        BoundSide::Lower
    } else if fraction >= 1.0 - AT_BOUND {
        BoundSide::Upper
    } else {
        BoundSide::Inside
    }
}

/// Most joints a gains file may name.
const MAX_GAIN_JOINTS: usize = 1000;

impl GainsFile {
    /// Reads a gains file (a regular file of at most
    /// [`crate::util::fsguard::MAX_SMALL_STATE_BYTES`]) for an arm with these joints, and checks
    /// every field ([`Self::check`]).
    pub fn read_checked(path: &Path, joints: &[String]) -> Result<Self> {
        let text = fsguard::read_input_text(path, "gains file", MAX_SMALL_STATE_BYTES)?;
        Self::parse(path, &text, joints)
    }

    /// Parses and checks the text of a gains file for an arm with these joints; `path`
    /// names it in messages.
    pub fn parse(path: &Path, text: &str, joints: &[String]) -> Result<Self> {
        let g: GainsFile = super::locate::parse(path, text)?;
        if g.joints != joints {
            return Err(Error::Config(format!(
                "{}: the gains are for joints {}, but the arm has {:?}",
                path.display(),
                fsguard::clip(&format!("{:?}", g.joints), 120),
                joints
            )));
        }
        g.check()
            .map_err(|e| Error::Config(format!("{}: {}", path.display(), plain(e))))?;
        Ok(g)
    }

    /// Checks every field as strictly as a scenario: joint names present and distinct,
    /// 1..=[`MAX_ITERATIONS`] iterations, costs finite and >= 0, gains one per joint, finite
    /// and > 0.
    pub fn check(&self) -> Result<()> {
        let n = self.joints.len();
        if n == 0 || n > MAX_GAIN_JOINTS {
            return Err(validate::config(format!(
                "joints: {n} names; must be 1..={MAX_GAIN_JOINTS}"
            )));
        }
        for (i, j) in self.joints.iter().enumerate() {
            if j.is_empty() || self.joints[..i].contains(j) {
                return Err(validate::config(format!(
                    "joints, entry {} = '{}': empty or named twice",
                    i + 1,
                    fsguard::clip(j, 40)
                )));
            }
        }
        if self.iterations == 0 || self.iterations > MAX_ITERATIONS {
            return Err(validate::config(format!(
                "iterations = {}: must be in 1..={MAX_ITERATIONS}",
                self.iterations
            )));
        }
        for (k, v) in [
            ("first_cost", self.first_cost),
            ("last_cost", self.last_cost),
            ("best_cost", self.best_cost),
        ] {
            validate::number(k, v, Sign::NonNegative)?;
        }
        for (k, g) in [("final", &self.final_gains), ("best", &self.best)] {
            validate::vector(
                &format!("{k}.kp"),
                &g.kp,
                Some(n),
                Sign::Positive,
                Kind::Config,
            )?;
            validate::vector(
                &format!("{k}.kd"),
                &g.kd,
                Some(n),
                Sign::Positive,
                Kind::Config,
            )?;
        }
        self.check_summary()
    }

    /// Checks the learning summary: the stop reason against `converged`, the effort weight
    /// and plant count, and each position against the final gain it describes.
    fn check_summary(&self) -> Result<()> {
        if self.stopped == Some(Stopped::Converged) && self.converged == Some(false) {
            return Err(validate::config(
                "stopped = \"converged\" but converged = false",
            ));
        }
        if let Some(rho) = self.effort_weight {
            validate::number("effort_weight", rho, Sign::NonNegative)?;
        }
        if let Some(k) = self.plants {
            if k == 0 || k > MAX_LEARN_PLANTS {
                return Err(validate::config(format!(
                    "plants = {k}: must be in 1..={MAX_LEARN_PLANTS}"
                )));
            }
        }
        if self.position.is_empty() {
            return Ok(());
        }
        let n = self.joints.len();
        if self.position.len() != 2 * n {
            return Err(validate::config(format!(
                "position: {} entries; must be one per gain ({})",
                self.position.len(),
                2 * n
            )));
        }
        for (i, p) in self.position.iter().enumerate() {
            let (kind, j) = (if i % 2 == 0 { "kp" } else { "kd" }, i / 2);
            let name = format!("{kind}{}", j + 1);
            let key = format!("position, entry {} ({name})", i + 1);
            let value = if i % 2 == 0 {
                self.final_gains.kp[j]
            } else {
                self.final_gains.kd[j]
            };
            let ok_bounds = p.min.is_finite() && p.min > 0.0 && p.max.is_finite() && p.max >= p.min;
            if p.gain != name || !ok_bounds || p.value.to_bits() != value.to_bits() {
                return Err(validate::config(format!(
                    "{key}: must name {name}, hold the final gain {value} and finite bounds 0 < min <= max"
                )));
            }
            let want = GainPosition::of(&name, value, p.min, p.max);
            if (p.fraction - want.fraction).abs() > 1e-9 || p.at != want.at {
                return Err(validate::config(format!(
                    "{key}: fraction = {}, at = {:?} do not follow from the gain and its bounds (fraction {}, {:?})",
                    p.fraction, p.at, want.fraction, want.at
                )));
            }
        }
        Ok(())
    }
}

/// The message of a configuration error, without the variant's prefix.
fn plain(e: Error) -> String {
    match e {
        Error::Config(m) => m,
        other => other.to_string(),
    }
}

/// How gains are parametrised around their nominal values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Parametrization {
    /// `k = k0 + theta + dither` (the paper's).
    Additive,
    /// `k = k0 exp(theta + dither)`: scale-free, keeps gains positive.
    Log,
}

/// Which signal the extremum seeker climbs down.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CostSignal {
    /// `Q` itself (the paper's).
    Raw,
    /// `Q / Q_1`.
    Normalized,
    /// `ln Q`: the gradient is `d ln Q / d theta`, well scaled over orders of magnitude of Q.
    Log,
}

/// Which extremum-seeking scheme estimates the gradient.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Scheme {
    /// One sinusoidal dither per gain, demodulated (the paper's multi-parametric ES).
    #[default]
    Sinusoid,
    /// Simultaneous perturbation (Spall's SPSA): all gains perturbed at once by random signs,
    /// two runs per gradient estimate whatever the number of gains.
    Spsa,
}

impl Scheme {
    fn is_default(&self) -> bool {
        *self == Scheme::Sinusoid
    }
}

/// The word `auto` in `frequencies = "auto"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AutoWord {
    Auto,
}

/// `frequencies`: an explicit list, or `"auto"` (the tool picks a non-resonant set).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum DitherFrequencies {
    List(Vec<f64>),
    Auto(AutoWord),
}

impl<'de> Deserialize<'de> for DitherFrequencies {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        super::locate::one_of(
            d,
            "a list of frequencies [rad/s], one per gain, or \"auto\"",
            |v| {
                if let Ok(a) = v.clone().try_into() {
                    return Ok(DitherFrequencies::Auto(a));
                }
                v.clone()
                    .try_into()
                    .map(DitherFrequencies::List)
                    .map_err(|_| v)
            },
        )
    }
}

/// SPSA settings (`[learning.es.spsa]`): the step `a_k = a / (k + 1 + A)^alpha` and the
/// perturbation `c_k = c / (k + 1)^gamma` of gradient estimate k (Spall's sequences).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpsaConfig {
    /// Step gain `a`.
    #[serde(default = "default_spsa_a")]
    pub a: f64,
    /// Perturbation size `c` (log units for log parametrisation, gain units for additive).
    #[serde(default = "default_spsa_c")]
    pub c: f64,
    /// Stability constant `A`; default a tenth of the gradient estimates the run makes
    /// (`iterations / 20`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stability: Option<f64>,
    #[serde(default = "default_spsa_alpha")]
    pub alpha: f64,
    #[serde(default = "default_spsa_gamma")]
    pub gamma: f64,
    /// Seed of the perturbation signs; default the plant seed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

impl Default for SpsaConfig {
    fn default() -> Self {
        SpsaConfig {
            a: default_spsa_a(),
            c: default_spsa_c(),
            stability: None,
            alpha: default_spsa_alpha(),
            gamma: default_spsa_gamma(),
            seed: None,
        }
    }
}

fn default_spsa_a() -> f64 {
    0.5
}

fn default_spsa_c() -> f64 {
    0.1
}

fn default_spsa_alpha() -> f64 {
    0.602
}

fn default_spsa_gamma() -> f64 {
    0.101
}

/// Extremum-seeking settings (`[learning.es]`). Vectors have one entry per tuned gain, in
/// the order kp1, kd1, kp2, kd2, ...
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EsConfig {
    /// `sinusoid` (default) or `spsa`.
    #[serde(default, skip_serializing_if = "Scheme::is_default")]
    pub scheme: Scheme,
    #[serde(default = "log_parametrization")]
    pub parametrization: Parametrization,
    /// Dither amplitudes (gain units for additive, log units for log); sinusoid only.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub amplitudes: Vec<f64>,
    /// Dither frequencies: rad per iteration, or rad/s when `seconds_per_iteration` is set;
    /// `"auto"` or absent: a non-resonant set chosen by the tool (sinusoid only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frequencies: Option<DitherFrequencies>,
    /// Dither time per iteration [s]; when set, `frequencies` are in rad/s and the per-iteration
    /// frequency is `w * seconds_per_iteration` folded into [0, pi].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seconds_per_iteration: Option<f64>,
    /// Adaptation gains gamma (one per gain, or one for all); sinusoid only.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub adaptation_gain: Vec<f64>,
    /// Washout filter coefficient h in (0, 1]; absent: no washout (the paper's plain form).
    /// Sinusoid only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub washout: Option<f64>,
    #[serde(default = "log_cost_signal")]
    pub cost_signal: CostSignal,
    /// Lower and upper bounds of each gain, absolute (or `[learning] min`, `max`): what the
    /// tuner uses, and what a resolved scenario records.
    #[serde(default, skip_deserializing, skip_serializing_if = "Vec::is_empty")]
    pub min: Vec<f64>,
    #[serde(default, skip_deserializing, skip_serializing_if = "Vec::is_empty")]
    pub max: Vec<f64>,
    /// `min`, `max` as the scenario file gives them: numbers or factors of the start gains,
    /// as in `[learning]`; [`LearningConfig::absolute_bounds`] turns them into `min`, `max`.
    #[serde(default, rename = "min", skip_serializing)]
    pub given_min: Option<GainBounds>,
    #[serde(default, rename = "max", skip_serializing)]
    pub given_max: Option<GainBounds>,
    /// Cost of a diverged iteration, as a multiple of the first iteration's cost.
    #[serde(default = "default_penalty")]
    pub divergence_penalty: f64,
    /// Largest change of each theta in one update (default: its dither amplitude, or SPSA's
    /// `c`), so that a penalised or outlying iteration cannot throw the estimate far.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_step: Option<Vec<f64>>,
    /// Smallest allowed distance between dither frequencies and their sums, doubles and
    /// aliases [rad/iteration]; an automatic set that cannot keep it is refused.
    #[serde(default = "default_separation")]
    pub min_separation: f64,
    /// SPSA's sequences (scheme = "spsa" only; defaults when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spsa: Option<SpsaConfig>,
}

fn default_penalty() -> f64 {
    10.0
}

fn log_parametrization() -> Parametrization {
    Parametrization::Log
}

fn log_cost_signal() -> CostSignal {
    CostSignal::Log
}

impl Default for EsConfig {
    /// No settings (`[learning.es]` absent): log gains, log cost, no box, no dither.
    fn default() -> Self {
        EsConfig {
            scheme: Scheme::Sinusoid,
            parametrization: Parametrization::Log,
            amplitudes: Vec::new(),
            frequencies: None,
            seconds_per_iteration: None,
            adaptation_gain: Vec::new(),
            washout: None,
            cost_signal: CostSignal::Log,
            min: Vec::new(),
            max: Vec::new(),
            given_min: None,
            given_max: None,
            divergence_penalty: default_penalty(),
            max_step: None,
            min_separation: default_separation(),
            spsa: None,
        }
    }
}

impl EsConfig {
    /// Moves `min`, `max` given in the file as plain numbers into [`EsConfig::min`] and
    /// [`EsConfig::max`], where the program reads them (a study scales them, a test sets
    /// them); only bounds with factors of the start gains wait in `given_min`, `given_max`
    /// for [`LearningConfig::absolute_bounds`]. Called when a scenario file is read.
    pub fn settle_bounds(&mut self) {
        for (given, abs) in [
            (&mut self.given_min, &mut self.min),
            (&mut self.given_max, &mut self.max),
        ] {
            if let Some(GainBounds::Each(v)) = given.as_ref() {
                let numbers: Option<Vec<f64>> = v
                    .iter()
                    .map(|b| match b {
                        GainBound::Value(x) => Some(*x),
                        GainBound::Factor(_) => None,
                    })
                    .collect();
                if let Some(n) = numbers.filter(|n| !n.is_empty()) {
                    *abs = n;
                    *given = None;
                }
            }
        }
    }

    /// Whether nothing is set (the table is absent).
    pub fn is_unset(&self) -> bool {
        self.scheme == Scheme::Sinusoid
            && self.parametrization == Parametrization::Log
            && self.amplitudes.is_empty()
            && self.frequencies.is_none()
            && self.seconds_per_iteration.is_none()
            && self.adaptation_gain.is_empty()
            && self.washout.is_none()
            && self.cost_signal == CostSignal::Log
            && self.min.is_empty()
            && self.max.is_empty()
            && self.given_min.is_none()
            && self.given_max.is_none()
            && self.divergence_penalty == default_penalty()
            && self.max_step.is_none()
            && self.min_separation == default_separation()
            && self.spsa.is_none()
    }

    /// Settings only the extremum-seeking and SPSA schemes read (the first one set), so
    /// that another scheme can refuse them instead of ignoring them.
    pub fn scheme_setting(&self) -> Option<&'static str> {
        [
            (self.scheme != Scheme::Sinusoid, "scheme"),
            (!self.amplitudes.is_empty(), "amplitudes"),
            (self.frequencies.is_some(), "frequencies"),
            (
                self.seconds_per_iteration.is_some(),
                "seconds_per_iteration",
            ),
            (!self.adaptation_gain.is_empty(), "adaptation_gain"),
            (self.washout.is_some(), "washout"),
            (self.max_step.is_some(), "max_step"),
            (self.spsa.is_some(), "spsa"),
        ]
        .into_iter()
        .find(|(set, _)| *set)
        .map(|(_, k)| k)
    }
}

fn default_separation() -> f64 {
    0.05
}

#[cfg(test)]
mod bound_tests {
    use super::*;

    fn learning(min: &str, max: &str) -> LearningConfig {
        let text = format!(
            "controller = \"PDR\"\niterations = 1\nc1 = [1.0]\nc2 = [1.0]\nmin = {min}\nmax = {max}\n"
        );
        toml::from_str(&text).unwrap()
    }

    #[test]
    fn bounds_may_be_factors_of_the_start_gains() {
        let names: Vec<String> = ["kp1", "kd1"].map(String::from).to_vec();
        let nominal = [10.0, 4.0];
        let l = learning("\"x0.1\"", "[\"x10\", 100.0]");
        let (lo, hi) = l.gain_box(&nominal, &names).unwrap();
        assert_eq!(lo, [1.0, 0.4]);
        assert_eq!(hi, [100.0, 100.0]);
        // The resolved scenario records the numbers.
        let mut r = l.clone();
        r.absolute_bounds(&nominal);
        assert_eq!(r.min, Some(vec![1.0, 0.4].into()));
        assert_eq!(r.max, Some(vec![100.0, 100.0].into()));
        assert_eq!(r.gain_box(&nominal, &names).unwrap(), (lo, hi));
        for (min, needle) in [
            (
                "\"0.1\"",
                "learning.min = \"0.1\": a bound is a number or a factor",
            ),
            ("[\"x0.1\", \"x-2\"]", "learning.min[1] = \"x-2\""),
            ("[\"x0\", 1.0]", "learning.min[0] = \"x0\""),
            ("\"x2\"", "the start gain kp1 = 10 lies outside"),
        ] {
            let e = learning(min, "\"x10\"")
                .gain_box(&nominal, &names)
                .unwrap_err()
                .to_string();
            assert!(e.contains(needle), "{e}");
        }
    }

    fn es_learning(min: &str, max: &str) -> LearningConfig {
        let text = format!(
            "controller = \"PDR\"\niterations = 1\nc1 = [1.0]\nc2 = [1.0]\n[es]\nmin = {min}\nmax = {max}\n"
        );
        toml::from_str(&text).unwrap()
    }

    #[test]
    fn a_factor_is_x_then_a_finite_positive_number_and_nothing_else() {
        for ok in ["x0.1", "x10", "x.5", "x1e-3", "x2E2"] {
            assert!(factor("k", ok).is_ok(), "{ok}");
        }
        for bad in [
            "x 0.1", " x0.1", "x0.1 ", "X0.1", "x", "x-1", "x+1", "x0", "xinf", "xnan", "x1e999",
            "0.1x", "x0.1x",
        ] {
            let e = factor("k", bad).unwrap_err().to_string();
            assert!(e.contains("no spaces"), "{bad}: {e}");
        }
    }

    #[test]
    fn bound_messages_count_gains_and_name_an_overflowing_one() {
        let names: Vec<String> = ["kp1", "kd1", "kp2", "kd2"].map(String::from).to_vec();
        let nominal = [10.0, 5.0, 10.0, 5.0];
        let e = learning("[\"x0.1\", \"x0.1\"]", "\"x10\"")
            .gain_box(&nominal, &names)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("learning.min has 2 entries but there are 4 gains (kp and kd of 2 joints)"),
            "{e}"
        );
        let e = learning("\"x0.1\"", "\"x1e308\"")
            .gain_box(&nominal, &names)
            .unwrap_err()
            .to_string();
        assert!(e.contains("learning.max, gain kp1 = \"x1e308\": the factor times the start gain 10 is not finite"), "{e}");
        let e = learning("\"x20\"", "\"x1e6\"")
            .gain_box(&nominal, &names)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("kp1 = 10 lies outside [min, max] = [200, 1e7]"),
            "{e}"
        );
    }

    #[test]
    fn a_bound_of_a_wrong_type_lists_the_forms() {
        let text = "controller = \"PDR\"\niterations = 1\nc1 = [1.0]\nc2 = [1.0]\nmin = true\nmax = \"x10\"\n";
        let e = toml::from_str::<LearningConfig>(text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("got true; give a list of numbers"), "{e}");
        assert!(!e.contains("did not match"), "{e}");
    }

    #[test]
    fn es_bounds_take_factors_and_resolve_to_numbers() {
        let names: Vec<String> = ["kp1", "kd1"].map(String::from).to_vec();
        let nominal = [10.0, 4.0];
        let l = es_learning("\"x0.1\"", "[\"x10\", 100.0]");
        let (lo, hi) = l.gain_box(&nominal, &names).unwrap();
        assert_eq!(lo, [1.0, 0.4]);
        assert_eq!(hi, [100.0, 100.0]);
        let mut r = l.clone();
        r.absolute_bounds(&nominal);
        assert_eq!(
            (r.es.min.clone(), r.es.max.clone()),
            (lo.clone(), hi.clone())
        );
        assert!(r.es.given_min.is_none() && r.es.given_max.is_none());
        // Written back as numbers under [es], and read again to the same box.
        let text = toml::to_string(&r).unwrap();
        let back: LearningConfig = toml::from_str(&text).unwrap();
        assert_eq!(back.gain_box(&nominal, &names).unwrap(), (lo, hi));
        let e = es_learning("\"x0.1\"", "[\"x10\"]")
            .gain_box(&nominal, &names)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("learning.es.max has 1 entries but there are 2 gains"),
            "{e}"
        );
    }
}
