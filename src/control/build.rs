//! Building the controllers a scenario declares (`[[controllers]]`, `type = ...`).

use std::path::Path;

use std::sync::Arc;

use super::laws::{ComputedTorque, Pd, Pdr, UncertaintyBound};
use super::{check_positive_vec, Controller, FeedbackGains};
use crate::config::controller::{BoundConfig, ControllerConfig, PerJoint, WhichGains};
use crate::config::learning::GainsFile;
use crate::dynamics::Dynamics;
use crate::error::{Error, Result};
use crate::validate::{self, Kind, Sign};

/// Checks the robust part of PDR / PDRF: S, kappa and the bound coefficients.
fn robust_terms(
    key: &str,
    s: &[f64],
    kappa: &PerJoint,
    bound: &BoundConfig,
    n: usize,
) -> Result<(Vec<f64>, UncertaintyBound)> {
    check_positive_vec(&format!("{key}.s"), s, n)?;
    let each = |k: &str, v: &PerJoint, sign: Sign| -> Result<Vec<f64>> {
        if let PerJoint::All(x) = v {
            validate::number(&format!("{key}.{k}"), *x, sign)?;
        }
        let v = v.expand(n).ok_or_else(|| {
            Error::Config(format!(
                "{key}.{k}: give one number for every joint or a list of {n} (the arm's joints)"
            ))
        })?;
        validate::vector(&format!("{key}.{k}"), &v, Some(n), sign, Kind::Config)?;
        Ok(v)
    };
    let kappa = each("kappa", kappa, Sign::Positive)?;
    let bound = UncertaintyBound {
        d0: each("bound.d0", &bound.d0, Sign::NonNegative)?,
        d1: each("bound.d1", &bound.d1, Sign::NonNegative)?,
        d2: each("bound.d2", &bound.d2, Sign::NonNegative)?,
    };
    Ok((kappa, bound))
}

impl ControllerConfig {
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
                let (kappa, b) = robust_terms(&key, s, kappa, bound, n)?;
                Box::new(Pdr::new(nominal, g, s.clone(), kappa, b)?)
            }
            ControllerConfig::Pdrf {
                gains: file,
                which,
                s,
                kappa,
                bound,
                ..
            } => {
                let (kappa, b) = robust_terms(&key, s, kappa, bound, n)?;
                let g = GainsFile::load(&base.join(file), &nominal.joint_names())?;
                let chosen = match which {
                    WhichGains::Final => g.final_gains,
                    WhichGains::Best => g.best,
                };
                Box::new(Pdr::new(nominal, chosen, s.clone(), kappa, b)?)
            }
            ControllerConfig::ComputedTorque { kp, kd, .. } => {
                Box::new(ComputedTorque::new(nominal, gains(kp, kd)?)?)
            }
        })
    }
}

impl GainsFile {
    /// Reads a gains file (written by `cobot-track learn`) and checks it belongs to an arm with these joints.
    pub fn load(path: &Path, joints: &[String]) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let g: GainsFile = toml::from_str(&text).map_err(|e| Error::from_toml(path, &text, &e))?;
        if g.joints != joints {
            return Err(Error::Config(format!(
                "{}: the gains are for joints {:?}, but the arm has {:?}",
                path.display(),
                g.joints,
                joints
            )));
        }
        for (k, v) in [("final", &g.final_gains), ("best", &g.best)] {
            v.check(&format!("{}: {k}", path.display()), joints.len())?;
        }
        Ok(g)
    }
}
