//! `[learning.es]`: the extremum-seeking settings and SPSA's (`[learning.es.spsa]`).

use serde::{Deserialize, Serialize};

use super::{GainBound, GainBounds};
use crate::config::locate;
use crate::util::error::Result;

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
        locate::one_of(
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

pub(super) fn default_penalty() -> f64 {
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
    pub(crate) fn is_unset(&self) -> bool {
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
    pub(crate) fn scheme_setting(&self) -> Option<&'static str> {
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
