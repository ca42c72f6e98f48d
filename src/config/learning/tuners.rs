//! The tuner of `[learning]` (`scheme`) and the settings of the tuners other than
//! extremum seeking: `[learning.cmaes]` and `[learning.bo]`.

use serde::{Deserialize, Serialize};

use super::es::default_penalty;
use super::{LearningConfig, Scheme};
use crate::util::error::{Error, Result};
use crate::util::fsguard;
use crate::util::validate;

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
    pub(crate) const ALL: [LearnScheme; 4] = [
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
pub(crate) const BO_DEFAULT_MAX_GAINS: usize = 14;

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

impl LearningConfig {
    /// The scheme this learning uses for `gains` tuned gains, after checking that the
    /// settings it is given belong to it.
    pub(crate) fn resolved_scheme(&self, gains: usize) -> Result<LearnScheme> {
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
}
