//! `[[controllers]]` of a scenario file (`type = ...`): declarations only; `build()` lives in
//! the control module.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// Diagonal feedback gains `Kp = diag(kp)`, `Kd = diag(kd)`, both positive definite.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeedbackGains {
    pub kp: Vec<f64>,
    pub kd: Vec<f64>,
}

impl FeedbackGains {
    /// The gains as one flat vector (kp1, kd1, kp2, kd2, ...), the order the tuner uses.
    pub fn to_flat(&self) -> Vec<f64> {
        self.kp
            .iter()
            .zip(&self.kd)
            .flat_map(|(p, d)| [*p, *d])
            .collect()
    }

    pub fn from_flat(v: &[f64]) -> Self {
        FeedbackGains {
            kp: v.iter().step_by(2).copied().collect(),
            kd: v.iter().skip(1).step_by(2).copied().collect(),
        }
    }
}

/// One number for every joint, or one per joint.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum PerJoint {
    All(f64),
    Each(Vec<f64>),
}

impl<'de> Deserialize<'de> for PerJoint {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = PerJoint;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number, or a list of numbers with one per joint")
            }
            fn visit_f64<E>(self, v: f64) -> Result<PerJoint, E> {
                Ok(PerJoint::All(v))
            }
            fn visit_i64<E>(self, v: i64) -> Result<PerJoint, E> {
                Ok(PerJoint::All(v as f64))
            }
            fn visit_u64<E>(self, v: u64) -> Result<PerJoint, E> {
                Ok(PerJoint::All(v as f64))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut s: A,
            ) -> Result<PerJoint, A::Error> {
                let mut v = Vec::new();
                while let Some(x) = s.next_element::<f64>()? {
                    v.push(x);
                }
                Ok(PerJoint::Each(v))
            }
        }
        d.deserialize_any(V)
    }
}

impl Default for PerJoint {
    fn default() -> Self {
        PerJoint::All(0.0)
    }
}

impl PerJoint {
    /// The values for `n` joints (`None`: a list of another length).
    pub fn expand(&self, n: usize) -> Option<Vec<f64>> {
        match self {
            PerJoint::All(v) => Some(vec![*v; n]),
            PerJoint::Each(v) if v.len() == n => Some(v.clone()),
            PerJoint::Each(_) => None,
        }
    }
}

/// Coefficients of joint i's bound `d_i = d0_i + d1_i |qd| + d2_i |qd|^2`, each a number for
/// every joint or a list with one per joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundConfig {
    pub d0: PerJoint,
    #[serde(default)]
    pub d1: PerJoint,
    #[serde(default)]
    pub d2: PerJoint,
}

/// Gains from one rule for the whole arm instead of `kp`/`kd` lists: a closed-loop bandwidth
/// `W` [rad/s] and damping ratio `zeta`, applied to the inertia each joint sees at the start
/// pose (docs/control.md#gains-from-a-bandwidth).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainRule {
    pub bandwidth: f64,
    pub damping_ratio: f64,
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
        /// Proportional gains, one per joint (or give `gains`).
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        kp: Vec<f64>,
        /// Derivative gains, one per joint (or give `gains`).
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        kd: Vec<f64>,
        /// `kp`, `kd` from a bandwidth rule.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        gains: Option<GainRule>,
        #[serde(default)]
        gravity_compensation: bool,
    },
    /// The paper's robust PD (Eq. 22).
    Pdr {
        name: String,
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        kp: Vec<f64>,
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        kd: Vec<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        gains: Option<GainRule>,
        /// Diagonal of S (sliding-surface slopes) [1/s].
        s: Vec<f64>,
        /// Robust gain kappa > 0 (one for every joint, or one per joint).
        kappa: PerJoint,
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
        kappa: PerJoint,
        bound: BoundConfig,
    },
    /// Computed torque (paper Eq. 11, 14-15 without the robust term).
    ComputedTorque {
        name: String,
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        kp: Vec<f64>,
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        kd: Vec<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        gains: Option<GainRule>,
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
}
