//! Building the controllers a scenario declares (`[[controllers]]`, `type = ...`).

use std::path::Path;

use std::sync::Arc;

mod rules;

use self::rules::pick_gains;
pub use self::rules::{rule_gains, rule_notes};
use super::bound::{DerivedBound, RobustBound};
use super::laws::{ComputedTorque, Pd, Pdr, UncertaintyBound};
use super::{check_positive_vec, Controller, FeedbackGains};
use crate::config::controller::{
    BoundSpec, ControllerConfig, DerivedRecord, GainRule, PerJoint, WhichGains,
};
use crate::config::learning::GainsFile;
use crate::dynamics::UrdfModel;
use crate::dynamics::{Dynamics, Nominal};
use crate::util::error::{Error, Result};
use crate::util::validate::{self, Kind, Sign};

/// What `bound = "derived"` is derived from: the nominal chain and the ranges of the plant's
/// uncertain parameters (the scenario takes them from its declared `[uncertainty]` or
/// `[sweep]`).
#[derive(Clone, Copy)]
pub struct DerivedInputs<'a> {
    pub chain: &'a UrdfModel,
    pub record: &'a DerivedRecord,
}

/// The slopes S, the robust gains kappa and the bound of a PDR / PDRF declaration.
pub(crate) type RobustParts = (Vec<f64>, Vec<f64>, RobustBound);

/// The bound of a PDR / PDRF declaration.
fn robust_bound(
    key: &str,
    nominal: &Arc<Nominal>,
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
            let b = DerivedBound::new(inp.chain, nominal.clone(), inp.record)
                .map_err(|e| e.map_config(|m| format!("{key}.{m}")))?;
            if b.is_zero() {
                return Err(Error::Config(format!(
                    "{key}.bound = \"derived\": the declared uncertainty is empty (every range \
                     is the nominal value and no friction or disturbance is declared), so d would \
                     be 0 and the robust term would vanish; widen the [uncertainty] ranges or give \
                     coefficients {{ d0, d1, d2 }} instead"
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
    nominal: &Arc<Nominal>,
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
    /// The declaration with `kp`/`kd` filled in from its `gains` rule, if it has one, on the
    /// nominal model at the start pose `q0` (the rule stays beside the numbers, so the
    /// resolved scenario records both). Errors when neither or a disagreeing pair is given.
    pub(crate) fn with_rule_gains(
        &self,
        key: &str,
        nominal: &Nominal,
        q0: &[f64],
    ) -> Result<ControllerConfig> {
        let key = format!("{key} ({})", self.name());
        let mut out = self.clone();
        let (kp, kd, rule, scaled) = match &mut out {
            ControllerConfig::Pd { kp, kd, gains, .. }
            | ControllerConfig::Pdr { kp, kd, gains, .. } => (kp, kd, gains, true),
            ControllerConfig::ComputedTorque { kp, kd, gains, .. } => (kp, kd, gains, false),
            ControllerConfig::Pdrf { .. } | ControllerConfig::External { .. } => return Ok(out),
        };
        let derived = |r: &GainRule| rule_gains(&key, r, scaled, nominal, q0);
        if let Some(g) = pick_gains(&key, kp, kd, rule.as_ref(), derived)? {
            *kp = g.kp;
            *kd = g.kd;
        }
        Ok(out)
    }

    /// The notes of its bandwidth rule ([`rule_notes`]); none for numbers or computed torque.
    pub fn rule_notes(&self, key: &str, nominal: &Nominal, q0: &[f64]) -> Vec<String> {
        match self {
            ControllerConfig::Pd { gains: Some(r), .. }
            | ControllerConfig::Pdr { gains: Some(r), .. } => rule_notes(
                &format!("{key} ({})", self.name()),
                r,
                nominal,
                q0,
                &nominal.joint_names(),
            ),
            _ => Vec::new(),
        }
    }

    /// Checks the declaration (`key` names it in messages) and builds the controller on the
    /// nominal model. `base` is the folder relative paths are resolved against. A
    /// `bound = "derived"` needs [`ControllerConfig::build_with`].
    pub fn build(
        &self,
        nominal: Arc<Nominal>,
        key: &str,
        base: &Path,
    ) -> Result<Box<dyn Controller>> {
        self.build_with(nominal, key, base, None)
    }

    /// The slopes S, the robust gains kappa and the bound of a PDR / PDRF declaration
    /// (`None` for the other controllers), checked as [`ControllerConfig::build_with`] does.
    pub fn robust_parts(
        &self,
        nominal: &Arc<Nominal>,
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
    pub(crate) fn build_with(
        &self,
        nominal: Arc<Nominal>,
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
            if kp.is_empty() && kd.is_empty() {
                return Err(Error::Config(format!(
                    "{key}: give kp and kd (one per joint), or gains = {{ bandwidth = W, \
                     damping_ratio = Z }} in a scenario"
                )));
            }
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
            ControllerConfig::External {
                command,
                timeout,
                start_timeout,
                ..
            } => external_controller(name, command, (*timeout, *start_timeout), base, &nominal)?,
        })
    }
}

/// The controller of a `type = "external"` declaration (Unix: it needs pipes and poll).
fn external_controller(
    name: &str,
    command: &[String],
    (timeout, start_timeout): (Option<f64>, Option<f64>),
    base: &Path,
    nominal: &Arc<Nominal>,
) -> Result<Box<dyn Controller>> {
    #[cfg(unix)]
    {
        use super::external::{spec, External};
        let s = spec(
            name,
            command,
            timeout,
            start_timeout,
            base,
            nominal.joint_names(),
        )?;
        Ok(Box::new(External::new(s)?))
    }
    #[cfg(not(unix))]
    {
        let _ = (command, timeout, start_timeout, base, nominal);
        Err(Error::Config(format!(
            "controller {name}: type = \"external\" needs a Unix system"
        )))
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::controller::InertiaFloor;
    use crate::dynamics::TwoLink;
    use crate::dynamics::TwoLinkParams;

    fn pd(kp: Vec<f64>, kd: Vec<f64>, gains: Option<GainRule>) -> ControllerConfig {
        ControllerConfig::Pd {
            name: "PD".into(),
            kp,
            kd,
            gains,
            gravity_compensation: false,
        }
    }

    fn gains_of(c: &ControllerConfig) -> (Vec<f64>, Vec<f64>) {
        match c {
            ControllerConfig::Pd { kp, kd, .. }
            | ControllerConfig::Pdr { kp, kd, .. }
            | ControllerConfig::ComputedTorque { kp, kd, .. } => (kp.clone(), kd.clone()),
            ControllerConfig::Pdrf { .. } | ControllerConfig::External { .. } => unreachable!(),
        }
    }

    const RULE: GainRule = GainRule {
        bandwidth: 8.0,
        damping_ratio: 0.7,
        inertia_floor: None,
    };

    #[test]
    fn a_bandwidth_rule_scales_by_the_inertia_each_joint_sees() {
        let arm = Nominal::TwoLink(TwoLink::new(TwoLinkParams::paper()));
        let q0 = [0.3, -0.8];
        let h = arm.mass_matrix(&nalgebra::DVector::from_column_slice(&q0));
        let c = pd(vec![], vec![], Some(RULE))
            .with_rule_gains("c", &arm, &q0)
            .unwrap();
        let (kp, kd) = gains_of(&c);
        for i in 0..2 {
            assert!((kp[i] - h[(i, i)] * 64.0).abs() < 1e-12 * kp[i]);
            assert!((kd[i] - 2.0 * 0.7 * h[(i, i)] * 8.0).abs() < 1e-12 * kd[i]);
        }
        // The inertia depends on the pose: another start gives other gains for joint 1.
        let c2 = pd(vec![], vec![], Some(RULE))
            .with_rule_gains("c", &arm, &[0.3, 0.9])
            .unwrap();
        assert_ne!(gains_of(&c2).0[0], kp[0]);
        // Computed torque multiplies by H itself: W^2 and 2 zeta W on every joint.
        let ct = ControllerConfig::ComputedTorque {
            name: "CT".into(),
            kp: vec![],
            kd: vec![],
            gains: Some(RULE),
        };
        let (kp, kd) = gains_of(&ct.with_rule_gains("c", &arm, &q0).unwrap());
        assert_eq!(kp, vec![64.0, 64.0]);
        assert!(kd.iter().all(|k| (k - 11.2).abs() < 1e-12));
    }

    #[test]
    fn an_inertia_floor_raises_light_joints_and_says_so() {
        let arm = Nominal::TwoLink(TwoLink::new(TwoLinkParams::paper()));
        let q0 = [0.3, -0.8];
        let h = arm.mass_matrix(&nalgebra::DVector::from_column_slice(&q0));
        let (heavy, light) = (h[(0, 0)], h[(1, 1)]);
        assert!(light < heavy);
        let floored = |f: InertiaFloor| GainRule {
            inertia_floor: Some(f),
            ..RULE
        };
        // A fraction 1 gives every joint the heaviest joint's inertia.
        let rule = floored(InertiaFloor::Fraction(1.0));
        let c = pd(vec![], vec![], Some(rule));
        let (kp, kd) = gains_of(&c.with_rule_gains("c", &arm, &q0).unwrap());
        assert!((kp[1] - heavy * 64.0).abs() < 1e-12 * kp[1]);
        assert!((kd[1] - 2.0 * 0.7 * heavy * 8.0).abs() < 1e-12 * kd[1]);
        let notes = c.rule_notes("controllers[0]", &arm, &q0);
        assert_eq!(notes.len(), 1, "{notes:?}");
        assert!(notes[0].contains("1 joint(s) raised"), "{}", notes[0]);
        // An absolute floor below both inertias changes nothing and says nothing.
        let low = pd(
            vec![],
            vec![],
            Some(floored(InertiaFloor::Inertia(light / 2.0))),
        );
        assert_eq!(
            gains_of(&low.with_rule_gains("c", &arm, &q0).unwrap()),
            gains_of(
                &pd(vec![], vec![], Some(RULE))
                    .with_rule_gains("c", &arm, &q0)
                    .unwrap()
            )
        );
        assert!(low.rule_notes("c", &arm, &q0).is_empty());
        // Out of range, and on computed torque, refused.
        for (f, needle) in [
            (InertiaFloor::Fraction(0.0), "fraction = 0"),
            (InertiaFloor::Fraction(1.5), "fraction = 1.5"),
            (InertiaFloor::Inertia(f64::NAN), "inertia = NaN"),
        ] {
            let e = pd(vec![], vec![], Some(floored(f)))
                .with_rule_gains("c", &arm, &q0)
                .unwrap_err()
                .to_string();
            assert!(e.contains(needle), "{e}");
        }
        let ct = ControllerConfig::ComputedTorque {
            name: "CT".into(),
            kp: vec![],
            kd: vec![],
            gains: Some(floored(InertiaFloor::Fraction(0.1))),
        };
        let e = ct.with_rule_gains("c", &arm, &q0).unwrap_err().to_string();
        assert!(e.contains("the floor is for pd and pdr"), "{e}");
    }

    #[test]
    fn rules_and_numbers_are_checked() {
        let arm = Nominal::TwoLink(TwoLink::new(TwoLinkParams::paper()));
        let q0 = [0.0, 0.0];
        let err = |c: ControllerConfig| c.with_rule_gains("c", &arm, &q0).unwrap_err().to_string();
        for (w, z, needle) in [
            (0.0, 1.0, "bandwidth = 0"),
            (-3.0, 1.0, "bandwidth = -3"),
            (f64::NAN, 1.0, "bandwidth = NaN"),
            (1e5, 1.0, "<= 10000"),
            (8.0, 0.0, "damping_ratio = 0"),
            (8.0, f64::INFINITY, "damping_ratio = inf"),
        ] {
            let rule = GainRule {
                bandwidth: w,
                damping_ratio: z,
                inertia_floor: None,
            };
            let e = err(pd(vec![], vec![], Some(rule)));
            assert!(e.contains(needle), "{e}");
        }
        let e = err(pd(vec![], vec![], None));
        assert!(e.contains("give kp and kd"), "{e}");
        // Numbers beside the rule must be the rule's (a resolved scenario records both).
        let derived = pd(vec![], vec![], Some(RULE))
            .with_rule_gains("c", &arm, &q0)
            .unwrap();
        let (kp, kd) = gains_of(&derived);
        assert!(derived.with_rule_gains("c", &arm, &q0).is_ok());
        let e = err(pd(vec![kp[0] * 1.01, kp[1]], kd, Some(RULE)));
        assert!(e.contains("disagree"), "{e}");
        // Plain numbers pass through untouched.
        let plain = pd(vec![1.0, 2.0], vec![3.0, 4.0], None);
        let same = plain.with_rule_gains("c", &arm, &q0).unwrap();
        assert_eq!(gains_of(&same), (vec![1.0, 2.0], vec![3.0, 4.0]));
    }
}
