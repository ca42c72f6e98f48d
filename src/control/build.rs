//! Building the controllers a scenario declares (`[[controllers]]`, `type = ...`).

use std::path::Path;

use std::sync::Arc;

use super::bound::{DerivedBound, RobustBound};
use super::laws::{ComputedTorque, Pd, Pdr, UncertaintyBound};
use super::{check_positive_vec, Controller, FeedbackGains};
use crate::config::controller::{BoundSpec, ControllerConfig, DerivedRecord, PerJoint, WhichGains};
use crate::config::learning::GainsFile;
use crate::dynamics::ChainModel;
use crate::dynamics::Dynamics;
use crate::error::{Error, Result};
use crate::validate::{self, Kind, Sign};

/// What `bound = "derived"` is derived from: the nominal chain and the ranges of the plant's
/// uncertain parameters (the scenario derives them from its plant).
#[derive(Clone, Copy)]
pub struct DerivedInputs<'a> {
    pub chain: &'a ChainModel,
    pub record: &'a DerivedRecord,
}

/// The slopes S, the robust gains kappa and the bound of a PDR / PDRF declaration.
pub type RobustParts = (Vec<f64>, Vec<f64>, RobustBound);

/// The bound of a PDR / PDRF declaration.
fn robust_bound(
    key: &str,
    nominal: &Arc<dyn Dynamics>,
    bound: &BoundSpec,
    derived: Option<DerivedInputs>,
    each: impl Fn(&str, &PerJoint, Sign) -> Result<Vec<f64>>,
) -> Result<RobustBound> {
    let c = match bound {
        BoundSpec::Coefficients(c) => c,
        BoundSpec::Derived(_) => {
            let Some(inp) = derived else {
                return Err(Error::Config(format!(
                    "{key}.bound = \"derived\": the bound is derived from a scenario's plant; \
                     build the controller through its scenario"
                )));
            };
            let b =
                DerivedBound::new(inp.chain, nominal.clone(), inp.record).map_err(|e| match e {
                    Error::Config(m) => Error::Config(format!("{key}.{m}")),
                    other => other,
                })?;
            if b.is_zero() {
                return Err(Error::Config(format!(
                    "{key}.bound = \"derived\": the plant declares no perturbation and differs \
                     from the nominal model in nothing the bound covers, so d would be 0 and the \
                     robust term would vanish; give coefficients {{ d0, d1, d2 }} instead"
                )));
            }
            return Ok(RobustBound::Derived(Arc::new(b)));
        }
    };
    Ok(RobustBound::Coefficients(UncertaintyBound {
        d0: each("bound.d0", &c.d0, Sign::NonNegative)?,
        d1: each("bound.d1", &c.d1, Sign::NonNegative)?,
        d2: each("bound.d2", &c.d2, Sign::NonNegative)?,
    }))
}

/// Checks the robust part of PDR / PDRF: S, kappa and the bound.
fn robust_terms(
    key: &str,
    nominal: &Arc<dyn Dynamics>,
    s: &[f64],
    kappa: &PerJoint,
    bound: &BoundSpec,
    derived: Option<DerivedInputs>,
) -> Result<(Vec<f64>, RobustBound)> {
    let n = nominal.dof();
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
    let bound = robust_bound(key, nominal, bound, derived, each)?;
    Ok((kappa, bound))
}

impl ControllerConfig {
    /// Checks the declaration (`key` names it in messages) and builds the controller on the
    /// nominal model. `base` is the folder relative paths are resolved against. A
    /// `bound = "derived"` needs [`ControllerConfig::build_with`].
    pub fn build(
        &self,
        nominal: Arc<dyn Dynamics>,
        key: &str,
        base: &Path,
    ) -> Result<Box<dyn Controller>> {
        self.build_with(nominal, key, base, None)
    }

    /// The slopes S, the robust gains kappa and the bound of a PDR / PDRF declaration
    /// (`None` for the other controllers), checked as [`ControllerConfig::build_with`] does.
    pub fn robust_parts(
        &self,
        nominal: &Arc<dyn Dynamics>,
        key: &str,
        derived: Option<DerivedInputs>,
    ) -> Result<Option<RobustParts>> {
        match self {
            ControllerConfig::Pdr {
                s, kappa, bound, ..
            }
            | ControllerConfig::Pdrf {
                s, kappa, bound, ..
            } => {
                let (k, b) = robust_terms(key, nominal, s, kappa, bound, derived)?;
                Ok(Some((s.clone(), k, b)))
            }
            _ => Ok(None),
        }
    }

    /// [`ControllerConfig::build`], with what a derived bound is derived from.
    pub fn build_with(
        &self,
        nominal: Arc<dyn Dynamics>,
        key: &str,
        base: &Path,
        derived: Option<DerivedInputs>,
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
                let (kappa, b) = robust_terms(&key, &nominal, s, kappa, bound, derived)?;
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
                let (kappa, b) = robust_terms(&key, &nominal, s, kappa, bound, derived)?;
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
