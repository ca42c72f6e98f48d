//! Building the controllers a scenario declares (`[[controllers]]`, `type = ...`).

use std::path::Path;

use std::sync::Arc;

use super::bound::{DerivedBound, RobustBound};
use super::laws::{ComputedTorque, Pd, Pdr, UncertaintyBound};
use super::{check_positive_vec, Controller, FeedbackGains};
use crate::config::controller::{
    BoundSpec, ControllerConfig, DerivedRecord, GainRule, InertiaFloor, PerJoint, WhichGains,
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
pub type RobustParts = (Vec<f64>, Vec<f64>, RobustBound);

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
            let b =
                DerivedBound::new(inp.chain, nominal.clone(), inp.record).map_err(|e| match e {
                    Error::Config(m) => Error::Config(format!("{key}.{m}")),
                    other => other,
                })?;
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

/// Largest bandwidth a gain rule accepts [rad/s] (a 1 ms control period cannot realise more
/// than a few hundred; the cap only stops absurd values).
pub const MAX_BANDWIDTH: f64 = 1e4;
/// Largest damping ratio a gain rule accepts.
pub const MAX_DAMPING_RATIO: f64 = 100.0;

/// The gains a bandwidth rule gives (docs/control.md#gains-from-a-bandwidth). With
/// `m_i = H_ii(q0)`, the nominal inertia joint i sees at the start pose, armature included:
///
/// - laws whose feedback is a torque (PD, PDR): `kp_i = m_i W^2`, `kd_i = 2 zeta m_i W`, so
///   each joint, alone and with the rest of the arm held, is a second-order loop of
///   bandwidth W and damping ratio zeta;
/// - computed torque, which multiplies its feedback by H itself: `kp_i = W^2`,
///   `kd_i = 2 zeta W`, the same loop for every joint exactly.
pub fn rule_gains(
    key: &str,
    rule: &GainRule,
    inertia_scaled: bool,
    nominal: &Nominal,
    q0: &[f64],
) -> Result<FeedbackGains> {
    let w = rule.bandwidth;
    let z = rule.damping_ratio;
    if !(w.is_finite() && w > 0.0 && w <= MAX_BANDWIDTH) {
        return Err(Error::Config(format!(
            "{key}.gains.bandwidth = {}: must be a number > 0 and <= {MAX_BANDWIDTH} rad/s",
            validate::show(w)
        )));
    }
    if !(z.is_finite() && z > 0.0 && z <= MAX_DAMPING_RATIO) {
        return Err(Error::Config(format!(
            "{key}.gains.damping_ratio = {}: must be a number > 0 and <= {MAX_DAMPING_RATIO}",
            validate::show(z)
        )));
    }
    let m = if inertia_scaled {
        rule_inertias(key, rule, nominal, q0)?.1
    } else {
        if rule.inertia_floor.is_some() {
            return Err(Error::Config(format!(
                "{key}.gains.inertia_floor: computed torque multiplies its feedback by H itself; \
                 the floor is for pd and pdr"
            )));
        }
        vec![1.0; nominal.dof()]
    };
    Ok(FeedbackGains {
        kp: m.iter().map(|mi| mi * w * w).collect(),
        kd: m.iter().map(|mi| 2.0 * z * mi * w).collect(),
    })
}

/// A joint whose inertia is below this fraction of the largest diagonal entry of H, with no
/// floor, is warned about: its stiffness from the rule is too small to hold it against
/// gravity and friction errors.
pub const LIGHT_JOINT_FRACTION: f64 = 0.01;

/// The inertia each joint sees at `q0` (`H_ii`, checked positive) and the one the rule uses
/// (raised to `rule.inertia_floor`, checked).
fn rule_inertias(
    key: &str,
    rule: &GainRule,
    nominal: &Nominal,
    q0: &[f64],
) -> Result<(Vec<f64>, Vec<f64>)> {
    let n = nominal.dof();
    let h = nominal.mass_matrix(&nalgebra::DVector::from_column_slice(q0));
    let raw: Vec<f64> = (0..n).map(|i| h[(i, i)]).collect();
    if let Some(i) = raw.iter().position(|&mi| !(mi.is_finite() && mi > 0.0)) {
        return Err(Error::Config(format!(
            "{key}.gains: joint {} sees an inertia of {} at the start pose; a bandwidth rule \
             needs a positive one (give kp and kd)",
            i + 1,
            validate::show(raw[i])
        )));
    }
    let largest = raw.iter().fold(0.0f64, |a, &b| a.max(b));
    let floor = match rule.inertia_floor {
        None => 0.0,
        Some(InertiaFloor::Fraction(f)) if f.is_finite() && f > 0.0 && f <= 1.0 => f * largest,
        Some(InertiaFloor::Inertia(x)) if x.is_finite() && x > 0.0 && x <= 1e6 => x,
        Some(InertiaFloor::Fraction(f)) => {
            return Err(Error::Config(format!(
                "{key}.gains.inertia_floor.fraction = {}: must be a number > 0 and <= 1",
                validate::show(f)
            )))
        }
        Some(InertiaFloor::Inertia(x)) => {
            return Err(Error::Config(format!(
                "{key}.gains.inertia_floor.inertia = {}: must be a number > 0 and <= 1e6 kg m^2",
                validate::show(x)
            )))
        }
    };
    let used = raw.iter().map(|&mi| mi.max(floor)).collect();
    Ok((raw, used))
}

/// What a bandwidth rule did to each joint worth a word (stderr and the run's notes): a
/// joint raised to the inertia floor, or, with no floor, a joint lighter than
/// [`LIGHT_JOINT_FRACTION`] of the heaviest, whose stiffness is then tiny. `key` names the
/// controller; `names` are the joint names.
pub fn rule_notes(
    key: &str,
    rule: &GainRule,
    nominal: &Nominal,
    q0: &[f64],
    names: &[String],
) -> Vec<String> {
    let Ok((raw, used)) = rule_inertias(key, rule, nominal, q0) else {
        return Vec::new();
    };
    let largest = raw.iter().fold(0.0f64, |a, &b| a.max(b));
    let w2 = rule.bandwidth * rule.bandwidth;
    let joint = |i: usize| {
        names
            .get(i)
            .cloned()
            .unwrap_or_else(|| format!("joint {}", i + 1))
    };
    let each = |pick: &dyn Fn(usize) -> bool, show: &dyn Fn(usize) -> String| -> Vec<String> {
        (0..raw.len()).filter(|&i| pick(i)).map(show).collect()
    };
    let raised = each(&|i| used[i] > raw[i], &|i| {
        format!("{} {:.3e} -> kp {:.4}", joint(i), raw[i], used[i] * w2)
    });
    let light = each(
        &|i| rule.inertia_floor.is_none() && raw[i] < LIGHT_JOINT_FRACTION * largest,
        &|i| {
            format!(
                "{} {:.3e} kg m^2 -> kp {:.4}",
                joint(i),
                raw[i],
                raw[i] * w2
            )
        },
    );
    let mut out = Vec::new();
    if !raised.is_empty() {
        out.push(format!(
            "{key}.gains: {} joint(s) raised to the inertia floor {:.3e} kg m^2: {}",
            raised.len(),
            used.iter()
                .zip(&raw)
                .find(|(u, r)| u > r)
                .map_or(0.0, |(u, _)| *u),
            raised.join(", ")
        ));
    }
    if !light.is_empty() {
        out.push(format!(
            "{key}.gains: {} joint(s) see less than {} % of the largest inertia ({:.3e} kg m^2) \
             at the start pose, so the rule makes them too soft to hold: {}; the model file may \
             lack the motors' armature: add gains.inertia_floor = {{ fraction = 0.05 }} or \
             {{ inertia = X }} (docs/control.md#gains-from-a-bandwidth)",
            light.len(),
            100.0 * LIGHT_JOINT_FRACTION,
            largest,
            light.join(", ")
        ));
    }
    out
}

/// Numbers as `[a, b]`, each as [`validate::show`] prints it (exponent form beyond 1e6).
fn show_list(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| validate::show(*x)).collect();
    format!("[{}]", items.join(", "))
}

/// `kp`/`kd` given, or a rule, not both and not neither.
fn pick_gains(
    key: &str,
    kp: &[f64],
    kd: &[f64],
    rule: Option<&GainRule>,
    derived: impl FnOnce(&GainRule) -> Result<FeedbackGains>,
) -> Result<Option<FeedbackGains>> {
    match (kp.is_empty() && kd.is_empty(), rule) {
        (true, Some(r)) => derived(r).map(Some),
        (true, None) => Err(Error::Config(format!(
            "{key}: give kp and kd (one per joint), or gains = {{ bandwidth = W, damping_ratio = Z }}"
        ))),
        (false, Some(r)) => {
            // The resolved scenario records both: the numbers must be the rule's.
            let g = derived(r)?;
            let same = |a: &[f64], b: &[f64]| {
                a.len() == b.len()
                    && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-9 * y.abs().max(1e-12))
            };
            if !(same(kp, &g.kp) && same(kd, &g.kd)) {
                return Err(Error::Config(format!(
                    "{key}: kp/kd and gains = {{ bandwidth, damping_ratio }} disagree (the rule \
                     gives kp = {}, kd = {}); give one of them",
                    show_list(&g.kp),
                    show_list(&g.kd)
                )));
            }
            Ok(None)
        }
        (false, None) if kp.is_empty() || kd.is_empty() => Err(Error::Config(format!(
            "{key}: {} is missing; give kp and kd (one per joint), or gains = {{ bandwidth = W, \
             damping_ratio = Z }}",
            if kp.is_empty() { "kp" } else { "kd" }
        ))),
        (false, None) => Ok(None),
    }
}

impl ControllerConfig {
    /// The declaration with `kp`/`kd` filled in from its `gains` rule, if it has one, on the
    /// nominal model at the start pose `q0` (the rule stays beside the numbers, so the
    /// resolved scenario records both). Errors when neither or a disagreeing pair is given.
    pub fn with_rule_gains(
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
    pub fn build_with(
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
