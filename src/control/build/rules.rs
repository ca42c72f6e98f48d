//! The gains of a bandwidth rule (`gains = { bandwidth = ... }`): the rule's gains from the
//! nominal inertia at the start pose, its notes, and the choice between numbers and a rule.

use crate::config::controller::{GainRule, InertiaFloor};
use crate::control::FeedbackGains;
use crate::dynamics::{Dynamics, Nominal};
use crate::util::error::{Error, Result};
use crate::util::validate;

/// Largest bandwidth a gain rule accepts [rad/s] (a 1 ms control period cannot realise more
/// than a few hundred; the cap only stops absurd values).
pub(crate) const MAX_BANDWIDTH: f64 = 1e4;
/// Largest damping ratio a gain rule accepts.
pub(crate) const MAX_DAMPING_RATIO: f64 = 100.0;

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
pub(crate) const LIGHT_JOINT_FRACTION: f64 = 0.01;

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
pub(super) fn pick_gains(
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
