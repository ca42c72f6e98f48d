//! The two extremum-seeking schemes' resolved settings: sinusoidal dithers and SPSA.

use crate::util::error::{Error, Result};

use super::checks::{check_vec, dither_set, K};
use super::separation;
use super::EsConfig;

/// The sinusoidal scheme's resolved settings.
#[derive(Debug, Clone)]
pub(super) struct Sinusoid {
    /// Per-iteration frequencies [rad/iteration].
    pub(super) w: Vec<f64>,
    pub(super) gamma: Vec<f64>,
    /// Separation of the set [rad/iteration], rounded down to 1e-4.
    pub(super) separation: f64,
    pub(super) auto: bool,
}

/// SPSA's resolved settings.
#[derive(Debug, Clone)]
pub(super) struct Spsa {
    pub(super) a: f64,
    pub(super) c: f64,
    pub(super) stability: f64,
    pub(super) alpha: f64,
    pub(super) gamma: f64,
    pub(super) seed: u64,
}

impl Spsa {
    pub(super) fn a_k(&self, k: u64) -> f64 {
        self.a / (k as f64 + 1.0 + self.stability).powf(self.alpha)
    }

    pub(super) fn c_k(&self, k: u64) -> f64 {
        self.c / (k as f64 + 1.0).powf(self.gamma)
    }

    pub(super) fn signs(&self, k: u64, n: usize) -> Vec<f64> {
        crate::util::seeds::rademacher(self.seed, k, n)
    }
}

#[derive(Debug, Clone)]
pub(super) enum Kind {
    Sinusoid(Sinusoid),
    Spsa(Spsa),
}

impl Sinusoid {
    pub(super) fn new(cfg: &EsConfig, n: usize, names: &[String]) -> Result<Self> {
        if cfg.spsa.is_some() {
            return Err(Error::Config(format!(
                "{K}.spsa: only with scheme = \"spsa\""
            )));
        }
        check_vec(&format!("{K}.amplitudes"), &cfg.amplitudes, n, true)?;
        let gamma = match cfg.adaptation_gain.len() {
            1 => vec![cfg.adaptation_gain[0]; n],
            _ => cfg.adaptation_gain.clone(),
        };
        check_vec(&format!("{K}.adaptation_gain"), &gamma, n, true)?;
        if let Some(h) = cfg.washout {
            if !(h > 0.0 && h <= 1.0) {
                return Err(Error::Config(format!(
                    "{K}.washout = {h}: must be in (0, 1]"
                )));
            }
        }
        let (w, auto) = dither_set(cfg, n, names)?;
        Ok(Sinusoid {
            separation: (separation(&w) * 1e4).floor() / 1e4,
            w,
            gamma,
            auto,
        })
    }
}

impl Spsa {
    pub(super) fn new(cfg: &EsConfig) -> Result<Self> {
        let only = |key: &str| {
            Err(Error::Config(format!(
                "{K}.{key}: only with scheme = \"sinusoid\" (SPSA's settings are in \
                 [learning.es.spsa])"
            )))
        };
        if !cfg.amplitudes.is_empty() {
            return only("amplitudes");
        }
        if cfg.frequencies.is_some() {
            return only("frequencies");
        }
        if cfg.seconds_per_iteration.is_some() {
            return only("seconds_per_iteration");
        }
        if !cfg.adaptation_gain.is_empty() {
            return only("adaptation_gain");
        }
        if cfg.washout.is_some() {
            return only("washout");
        }
        let s = cfg.spsa.clone().unwrap_or_default();
        let stability = s.stability.unwrap_or(0.0);
        let bad = |key: &str, v: f64, need: &str| {
            Err(Error::Config(format!(
                "{K}.spsa.{key} = {v}: must be {need}"
            )))
        };
        if !(s.a.is_finite() && s.a > 0.0) {
            return bad("a", s.a, "a finite number > 0");
        }
        if !(s.c.is_finite() && s.c > 0.0) {
            return bad("c", s.c, "a finite number > 0");
        }
        if !(stability.is_finite() && stability >= 0.0) {
            return bad("stability", stability, "a finite number >= 0");
        }
        if !(s.alpha > 0.0 && s.alpha <= 1.0) {
            return bad("alpha", s.alpha, "in (0, 1]");
        }
        if !(s.gamma >= 0.0 && s.gamma < s.alpha) {
            return bad("gamma", s.gamma, "in [0, alpha)");
        }
        Ok(Spsa {
            a: s.a,
            c: s.c,
            stability,
            alpha: s.alpha,
            gamma: s.gamma,
            seed: s.seed.unwrap_or(0),
        })
    }
}
