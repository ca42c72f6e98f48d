//! `[learning]` of a scenario file (extremum-seeking settings) and the gains file that
//! learning writes (`gains.toml`). Declarations only.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::controller::FeedbackGains;
use crate::error::{Error, Result};
use crate::fsguard::{self, MAX_ITERATIONS, MAX_SMALL_STATE_BYTES};
use crate::validate::{self, Kind, Sign};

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
    pub es: EsConfig,
}

fn default_checkpoint() -> u64 {
    50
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
}

/// Most joints a gains file may name.
const MAX_GAIN_JOINTS: usize = 1000;

impl GainsFile {
    /// Reads a gains file (a regular file of at most
    /// [`crate::fsguard::MAX_SMALL_STATE_BYTES`]) for an arm with these joints, and checks
    /// every field ([`Self::check`]).
    pub fn read_checked(path: &Path, joints: &[String]) -> Result<Self> {
        let text = fsguard::read_input_text(path, "gains file", MAX_SMALL_STATE_BYTES)?;
        Self::parse(path, &text, joints)
    }

    /// Parses and checks the text of a gains file for an arm with these joints; `path`
    /// names it in messages.
    pub fn parse(path: &Path, text: &str, joints: &[String]) -> Result<Self> {
        let g: GainsFile = toml::from_str(text).map_err(|e| Error::from_toml(path, text, &e))?;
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum DitherFrequencies {
    List(Vec<f64>),
    Auto(AutoWord),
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
    pub cost_signal: CostSignal,
    /// Lower and upper bounds of each gain.
    pub min: Vec<f64>,
    pub max: Vec<f64>,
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

fn default_separation() -> f64 {
    0.05
}
