//! Baselines that separate learning from high gains (docs/metrics.md#baselines): PDR at the
//! corner of the learning's gain box, and PDR and computed torque at the bandwidth of the
//! learned gains. Each is judged by the claims' own criteria in PDRF's place, on the nominal
//! plant and on every held-out plant.
//!
//! The matched bandwidth: joint i of PDRF's learned gains `kp_i`, `kd_i` behaves, alone, as
//! `m_i e'' + kd_i e' + kp_i e = 0` with `m_i = H^_ii(q0)` (docs/control.md, "Gains from a
//! bandwidth"), so its natural frequency is `W_i = sqrt(kp_i / m_i)` and its damping ratio
//! `zeta_i = kd_i / (2 sqrt(kp_i m_i))`. The baselines take one `W` and one `zeta` for the
//! whole arm, the geometric means over the joints, through the bandwidth rule: PDR
//! `kp_i = m_i W^2`, `kd_i = 2 zeta m_i W`; computed torque `kp = W^2`, `kd = 2 zeta W`.

use serde::Serialize;

use crate::config::controller::{ControllerConfig, FeedbackGains, GainRule};
use crate::config::scenario::ScenarioConfig;
use crate::scenario::ControllerRun;
use crate::util::error::{Error, Result};

/// The baselines' names, in their order.
pub const NAMES: [&str; 3] = ["PDR_corner", "PDR_matched", "CT_matched"];

/// The baselines of one learning, as controllers and as the numbers behind them.
#[derive(Debug, Clone, Serialize)]
pub struct Baselines {
    /// The upper corner of the learning's gain box.
    pub corner: FeedbackGains,
    /// Per joint, the learned gains' natural frequency [rad/s] and damping ratio.
    pub per_joint: Vec<[f64; 2]>,
    /// The arm-wide matched bandwidth W [rad/s] and damping ratio zeta (geometric means).
    pub bandwidth: f64,
    pub damping_ratio: f64,
    /// The gains the bandwidth rule gives at W and zeta: PDR's, then computed torque's.
    pub matched_pdr: FeedbackGains,
    pub matched_ct: FeedbackGains,
    #[serde(skip)]
    pub controllers: Vec<ControllerConfig>,
}

fn geometric_mean(v: &[f64]) -> f64 {
    (v.iter().map(|x| x.ln()).sum::<f64>() / v.len() as f64).exp()
}

/// The baselines of the learned gains `learned` (per joint), from the learning box's upper
/// corner `hi` (flat kp1, kd1, kp2, ...), the nominal inertia `m` each joint sees at the start
/// pose, and the sine scenario's PDR controller (its `s`, `kappa` and `bound`).
pub fn baselines(
    learned: &FeedbackGains,
    hi: &[f64],
    m: &[f64],
    sine: &ScenarioConfig,
) -> Result<Baselines> {
    let n = learned.kp.len();
    let bad = |what: String| Error::Config(format!("baselines: {what}"));
    if learned.kd.len() != n || m.len() != n || hi.len() != 2 * n || n == 0 {
        return Err(bad(format!(
            "{n} learned gains per kind, {} box entries and {} inertias do not match",
            hi.len(),
            m.len()
        )));
    }
    let per_joint: Vec<[f64; 2]> = (0..n)
        .map(|i| {
            let (kp, kd) = (learned.kp[i], learned.kd[i]);
            [(kp / m[i]).sqrt(), kd / (2.0 * (kp * m[i]).sqrt())]
        })
        .collect();
    if per_joint
        .iter()
        .flatten()
        .any(|x| !(x.is_finite() && *x > 0.0))
    {
        return Err(bad(format!(
            "the learned gains {learned:?} give no positive bandwidth"
        )));
    }
    let w = geometric_mean(&per_joint.iter().map(|p| p[0]).collect::<Vec<_>>());
    let z = geometric_mean(&per_joint.iter().map(|p| p[1]).collect::<Vec<_>>());
    let corner = FeedbackGains {
        kp: (0..n).map(|i| hi[2 * i]).collect(),
        kd: (0..n).map(|i| hi[2 * i + 1]).collect(),
    };
    let Some(ControllerConfig::Pdr {
        s, kappa, bound, ..
    }) = sine
        .controllers
        .iter()
        .find(|c| matches!(c, ControllerConfig::Pdr { .. }))
    else {
        return Err(bad("the sine scenario has no PDR controller".into()));
    };
    let rule = GainRule {
        bandwidth: w,
        damping_ratio: z,
        inertia_floor: None,
    };
    let pdr =
        |name: &str, kp: Vec<f64>, kd: Vec<f64>, gains: Option<GainRule>| ControllerConfig::Pdr {
            name: name.into(),
            kp,
            kd,
            gains,
            s: s.clone(),
            kappa: kappa.clone(),
            bound: bound.clone(),
        };
    let controllers = vec![
        pdr(NAMES[0], corner.kp.clone(), corner.kd.clone(), None),
        pdr(NAMES[1], Vec::new(), Vec::new(), Some(rule)),
        ControllerConfig::ComputedTorque {
            name: NAMES[2].into(),
            kp: Vec::new(),
            kd: Vec::new(),
            gains: Some(rule),
        },
    ];
    Ok(Baselines {
        corner,
        per_joint,
        bandwidth: w,
        damping_ratio: z,
        matched_pdr: FeedbackGains {
            kp: m.iter().map(|mi| mi * w * w).collect(),
            kd: m.iter().map(|mi| 2.0 * z * mi * w).collect(),
        },
        matched_ct: FeedbackGains {
            kp: vec![w * w; n],
            kd: vec![2.0 * z * w; n],
        },
        controllers,
    })
}

/// One baseline's verdict on one claim under one reading.
#[derive(Debug, Clone, serde::Serialize)]
pub(crate) struct BaselineVerdict {
    pub baseline: String,
    pub claim: u8,
    pub reading: String,
    pub holds: bool,
    pub held_out: Option<crate::study::claims::HeldOut>,
    pub held_out_ood: Option<crate::study::claims::HeldOut>,
}

/// Swaps the names of the runs called `a` and `b` (each that exists).
fn swap_names(runs: &mut [ControllerRun], a: &str, b: &str) {
    for r in runs.iter_mut() {
        if r.name == a {
            r.name = b.into();
        } else if r.name == b {
            r.name = a.into();
        }
    }
}

/// `judge` with the run named `baseline` in PDRF's place (and PDRF's own run renamed), in
/// both run sets; the names are restored before returning.
pub(crate) fn as_pdrf<T>(
    step: &mut [ControllerRun],
    sine: &mut [ControllerRun],
    baseline: &str,
    judge: impl FnOnce(&[ControllerRun], &[ControllerRun]) -> T,
) -> T {
    swap_names(step, "PDRF", baseline);
    swap_names(sine, "PDRF", baseline);
    let out = judge(step, sine);
    swap_names(step, "PDRF", baseline);
    swap_names(sine, "PDRF", baseline);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_matched_bandwidth_reproduces_the_learned_gains_of_a_uniform_arm() {
        // Every joint with W = 20 rad/s and zeta = 0.7: the means are those numbers.
        let m = [2.0, 0.5];
        let (w, z) = (20.0f64, 0.7f64);
        let learned = FeedbackGains {
            kp: m.iter().map(|mi| mi * w * w).collect(),
            kd: m.iter().map(|mi| 2.0 * z * mi * w).collect(),
        };
        let sine: ScenarioConfig = toml::from_str(
            r#"name = "t"
duration = 1.0
[nominal]
urdf = "a.urdf"
[plant]
model = "a.xml"
[reference]
type = "sine"
amplitude = [0.1, 0.1]
frequency = [1.0, 1.0]
[[controllers]]
name = "PDR"
type = "pdr"
kp = [1.0, 1.0]
kd = [1.0, 1.0]
s = [5.0, 5.0]
kappa = 0.5
bound = { d0 = 1.0 }
"#,
        )
        .unwrap();
        let b = baselines(&learned, &[9.0, 8.0, 7.0, 6.0], &m, &sine).unwrap();
        assert!((b.bandwidth - w).abs() < 1e-12 && (b.damping_ratio - z).abs() < 1e-12);
        assert_eq!(b.corner.kp, [9.0, 7.0]);
        assert_eq!(b.corner.kd, [8.0, 6.0]);
        let names: Vec<&str> = b.controllers.iter().map(|c| c.name()).collect();
        assert_eq!(names, NAMES);
        let e = baselines(&learned, &[1.0; 3], &m, &sine).unwrap_err();
        assert!(e.to_string().contains("do not match"), "{e}");
    }
}
