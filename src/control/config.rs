//! Controller declarations in scenario files (`[[controllers]]`, `type = ...`).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::laws::{ComputedTorque, Pd, Pdr, UncertaintyBound};
use super::{check_positive_vec, Controller, FeedbackGains};
use crate::dynamics::Dynamics;
use crate::error::{Error, Result};
use crate::learn::GainsFile;

/// Checks the robust part of PDR / PDRF: S, kappa and the bound coefficients.
fn robust_terms(
    key: &str,
    s: &[f64],
    kappa: f64,
    bound: &BoundConfig,
    n: usize,
) -> Result<UncertaintyBound> {
    check_positive_vec(&format!("{key}.s"), s, n)?;
    if !(kappa.is_finite() && kappa > 0.0) {
        return Err(Error::Config(format!(
            "{key}.kappa = {kappa}: must be a finite number > 0"
        )));
    }
    for (k, v) in [("d0", bound.d0), ("d1", bound.d1), ("d2", bound.d2)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(Error::Config(format!(
                "{key}.bound.{k} = {v}: must be a finite number >= 0"
            )));
        }
    }
    Ok(UncertaintyBound {
        d0: bound.d0,
        d1: bound.d1,
        d2: bound.d2,
    })
}

/// Coefficients of `d = d0 + d1 |qd| + d2 |qd|^2`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundConfig {
    pub d0: f64,
    #[serde(default)]
    pub d1: f64,
    #[serde(default)]
    pub d2: f64,
}

/// Which gains of a gains file a PDRF controller uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum WhichGains {
    #[default]
    Final,
    Best,
}

/// One controller of a scenario. Gains are diagonals, one entry per joint.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ControllerConfig {
    /// Traditional PD (optionally with gravity compensation).
    Pd {
        name: String,
        kp: Vec<f64>,
        kd: Vec<f64>,
        #[serde(default)]
        gravity_compensation: bool,
    },
    /// The paper's robust PD (Eq. 22).
    Pdr {
        name: String,
        kp: Vec<f64>,
        kd: Vec<f64>,
        /// Diagonal of S (sliding-surface slopes) [1/s].
        s: Vec<f64>,
        /// Robust gain kappa > 0.
        kappa: f64,
        bound: BoundConfig,
    },
    /// The paper's PDRF: the robust PD law of Eq. 22 with gains learned by extremum seeking,
    /// read from a gains file written by `cobot-track learn`.
    Pdrf {
        name: String,
        /// Gains file, relative to the scenario file.
        gains: PathBuf,
        /// Which gains of the file: the learned estimate (`final`, default) or the cheapest
        /// iteration's (`best`).
        #[serde(default, rename = "use")]
        which: WhichGains,
        s: Vec<f64>,
        kappa: f64,
        bound: BoundConfig,
    },
    /// Computed torque (paper Eq. 11, 14-15 without the robust term).
    ComputedTorque {
        name: String,
        kp: Vec<f64>,
        kd: Vec<f64>,
    },
}

impl ControllerConfig {
    pub fn name(&self) -> &str {
        match self {
            ControllerConfig::Pd { name, .. }
            | ControllerConfig::Pdr { name, .. }
            | ControllerConfig::Pdrf { name, .. }
            | ControllerConfig::ComputedTorque { name, .. } => name,
        }
    }

    /// Checks the declaration (`key` names it in messages) and builds the controller on the
    /// nominal model. `base` is the folder relative paths are resolved against.
    pub fn build(
        &self,
        nominal: Arc<dyn Dynamics>,
        key: &str,
        base: &Path,
    ) -> Result<Box<dyn Controller>> {
        let n = nominal.dof();
        let name = self.name();
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(Error::Config(format!(
                "{key}.name = '{name}': use letters, digits, '_' or '-' (it names output files)"
            )));
        }
        let key = format!("{key} ({name})");
        let gains = |kp: &Vec<f64>, kd: &Vec<f64>| -> Result<FeedbackGains> {
            let g = FeedbackGains {
                kp: kp.clone(),
                kd: kd.clone(),
            };
            g.check(&key, n)?;
            Ok(g)
        };
        Ok(match self {
            ControllerConfig::Pd {
                kp,
                kd,
                gravity_compensation,
                ..
            } => Box::new(Pd::new(
                gains(kp, kd)?,
                gravity_compensation.then(|| nominal.clone()),
            )?),
            ControllerConfig::Pdr {
                kp,
                kd,
                s,
                kappa,
                bound,
                ..
            } => {
                let g = gains(kp, kd)?;
                let b = robust_terms(&key, s, *kappa, bound, n)?;
                Box::new(Pdr::new(nominal, g, s.clone(), *kappa, b)?)
            }
            ControllerConfig::Pdrf {
                gains: file,
                which,
                s,
                kappa,
                bound,
                ..
            } => {
                let b = robust_terms(&key, s, *kappa, bound, n)?;
                let g = GainsFile::load(&base.join(file), &nominal.joint_names())?;
                let chosen = match which {
                    WhichGains::Final => g.final_gains,
                    WhichGains::Best => g.best,
                };
                Box::new(Pdr::new(nominal, chosen, s.clone(), *kappa, b)?)
            }
            ControllerConfig::ComputedTorque { kp, kd, .. } => {
                Box::new(ComputedTorque::new(nominal, gains(kp, kd)?)?)
            }
        })
    }
}
