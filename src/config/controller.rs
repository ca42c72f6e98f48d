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
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GainRule {
    pub bandwidth: f64,
    pub damping_ratio: f64,
    /// The least inertia a joint is given by the rule (PD, PDR): a stand-in for the motor's
    /// reflected inertia that a model file without armature lacks. Absent: none (a joint far
    /// lighter than the rest is warned about).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia_floor: Option<InertiaFloor>,
}

/// `gains.inertia_floor`: the rule uses `max(H_ii(q0), floor)` for each joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum InertiaFloor {
    /// `{ fraction = f }`: f (0 < f <= 1) times the largest diagonal entry of H(q0).
    Fraction(f64),
    /// `{ inertia = x }`: x kg m^2 (kg on a slide joint), e.g. a motor's reflected inertia.
    Inertia(f64),
}

/// The forms of `inertia_floor`, for messages.
const FLOOR_FORMS: &str = "give { fraction = f } or { inertia = x }";

impl InertiaFloor {
    /// The floor a TOML value gives, or what is wrong with it (`got ...`) for a message
    /// that then names both forms.
    fn from_value(v: toml::Value) -> Result<Self, String> {
        let toml::Value::Table(t) = v else {
            return Err(format!("got {}", super::locate::quoted(&v)));
        };
        if t.len() != 1 {
            return Err(format!("got a table with {} keys", t.len()));
        }
        let Some((k, x)) = t.into_iter().next() else {
            return Err("got an empty table".into());
        };
        let number = match x {
            toml::Value::Float(f) => f,
            toml::Value::Integer(i) => i as f64,
            other => return Err(format!("got {k} = {}", super::locate::quoted(&other))),
        };
        match k.as_str() {
            "fraction" => Ok(InertiaFloor::Fraction(number)),
            "inertia" => Ok(InertiaFloor::Inertia(number)),
            _ => Err(format!(
                "got the key `{}`",
                crate::util::fsguard::clip(&k, 40)
            )),
        }
    }
}

impl<'de> Deserialize<'de> for InertiaFloor {
    /// A table with exactly one of `fraction`, `inertia` (a number); anything else is refused
    /// naming both forms, not serde's words for an enum.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error as _;
        InertiaFloor::from_value(toml::Value::deserialize(d)?)
            .map_err(|what| D::Error::custom(format!("{what}; {FLOOR_FORMS}")))
    }
}

/// The `gains` key of a PDRF controller: a gains file's path (a string), refused otherwise
/// naming that form and where a rule belongs.
fn gains_path<'de, D: serde::Deserializer<'de>>(d: D) -> Result<PathBuf, D::Error> {
    use serde::de::Error as _;
    match toml::Value::deserialize(d)? {
        toml::Value::String(s) => Ok(PathBuf::from(s)),
        v => Err(D::Error::custom(format!(
            "got {}; type = \"pdrf\" wants a gains file path (string) written by learn (a rule \
             {{ bandwidth, damping_ratio }} is for pd, pdr and computed_torque)",
            super::locate::quoted(&v)
        ))),
    }
}

impl<'de> Deserialize<'de> for GainRule {
    /// A table `{ bandwidth, damping_ratio }`; anything else is refused naming both forms
    /// `gains` takes (a PDRF controller's is a gains file's path), not "expected struct".
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error as _;
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Rule {
            bandwidth: f64,
            damping_ratio: f64,
            #[serde(default)]
            inertia_floor: Option<InertiaFloor>,
        }
        let v = toml::Value::deserialize(d)?;
        if !v.is_table() {
            return Err(D::Error::custom(format!(
                "got {}; give a rule {{ bandwidth, damping_ratio, inertia_floor (optional) }} (a gains file path (string) \
                 is for type = \"pdrf\")",
                super::locate::quoted(&v)
            )));
        }
        let mut v = v;
        // The floor is read here, so that its message names the key before the forms.
        let floor = match v.as_table_mut().and_then(|t| t.remove("inertia_floor")) {
            None => None,
            Some(f) => Some(InertiaFloor::from_value(f).map_err(|what| {
                D::Error::custom(format!("inertia_floor: {what}; {FLOOR_FORMS}"))
            })?),
        };
        let r: Rule = v.try_into().map_err(D::Error::custom)?;
        Ok(GainRule {
            bandwidth: r.bandwidth,
            damping_ratio: r.damping_ratio,
            inertia_floor: floor.or(r.inertia_floor),
        })
    }
}

/// The `bound` key of a PDR / PDRF controller: coefficients `{ d0, d1, d2 }`, or
/// `"derived"`: the bound is derived from the plant's declared perturbations
/// (docs/control.md#derived-bound). A resolved scenario writes the derived case as
/// `{ derived = { ... } }`, recording the ranges that were derived; reading that back derives
/// afresh (the record is informational).
#[derive(Debug, Clone, PartialEq)]
pub enum BoundSpec {
    Coefficients(BoundConfig),
    Derived(Option<DerivedRecord>),
}

/// What `bound = "derived"` derived from the plant: the range of every uncertain parameter,
/// between the nominal model's value and the plant's.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DerivedRecord {
    #[serde(default)]
    pub bodies: Vec<DerivedBody>,
    #[serde(default)]
    pub joints: Vec<DerivedJoint>,
}

/// The range of one body's mass and rotational-inertia scales (plant / nominal).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DerivedBody {
    pub body: String,
    /// Index of the body in the nominal chain (from 0).
    pub index: usize,
    #[serde(deserialize_with = "super::arrays::exactly")]
    pub mass_scale: [f64; 2],
    #[serde(deserialize_with = "super::arrays::exactly")]
    pub inertia_scale: [f64; 2],
}

/// The ranges of one joint's uncertain parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DerivedJoint {
    pub joint: String,
    /// Range of the true viscous damping [N m s/rad].
    #[serde(deserialize_with = "super::arrays::exactly")]
    pub damping: [f64; 2],
    /// Range of the true armature [kg m^2].
    #[serde(deserialize_with = "super::arrays::exactly")]
    pub armature: [f64; 2],
    /// Largest Coulomb friction (MuJoCo frictionloss) [N m].
    pub frictionloss: f64,
    /// Largest |disturbance torque| on the joint [N m].
    pub disturbance: f64,
}

impl Serialize for BoundSpec {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Recorded<'a> {
            derived: &'a DerivedRecord,
        }
        match self {
            BoundSpec::Coefficients(c) => c.serialize(s),
            BoundSpec::Derived(None) => s.serialize_str("derived"),
            BoundSpec::Derived(Some(r)) => Recorded { derived: r }.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for BoundSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error as _;
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Recorded {
            derived: DerivedRecord,
        }
        let v = toml::Value::deserialize(d)?;
        match v {
            toml::Value::String(s) if s == "derived" => Ok(BoundSpec::Derived(None)),
            toml::Value::String(s) => Err(D::Error::custom(format!(
                "got {}; give \"derived\" or a table {{ d0, d1, d2 }}",
                super::locate::quoted(&toml::Value::String(s))
            ))),
            toml::Value::Table(t) if t.contains_key("derived") => {
                let r: Recorded = toml::Value::Table(t).try_into().map_err(D::Error::custom)?;
                Ok(BoundSpec::Derived(Some(r.derived)))
            }
            toml::Value::Table(t) => toml::Value::Table(t)
                .try_into()
                .map(BoundSpec::Coefficients)
                .map_err(D::Error::custom),
            other => Err(D::Error::custom(format!(
                "got {}; give \"derived\" or a table {{ d0, d1, d2 }}",
                super::locate::quoted(&other)
            ))),
        }
    }
}

impl From<BoundConfig> for BoundSpec {
    fn from(c: BoundConfig) -> Self {
        BoundSpec::Coefficients(c)
    }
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
        bound: BoundSpec,
    },
    /// The paper's PDRF: the robust PD law of Eq. 22 with gains learned by extremum seeking,
    /// read from a gains file written by `cobot-track learn`.
    Pdrf {
        name: String,
        /// Gains file, relative to the scenario file.
        #[serde(deserialize_with = "gains_path")]
        gains: PathBuf,
        /// Which gains of the file: the learned estimate (`final`, default) or the cheapest
        /// iteration's (`best`).
        #[serde(default, rename = "use")]
        which: WhichGains,
        s: Vec<f64>,
        kappa: PerJoint,
        bound: BoundSpec,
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
    /// A controller running as its own process, in any language, in lock-step over its
    /// stdin/stdout (external protocol version 1, docs/protocol.md).
    External {
        name: String,
        /// The program and its arguments; it runs in the scenario's folder.
        command: Vec<String>,
        /// Longest wait for one frame's answer [s] (default 1).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        timeout: Option<f64>,
        /// Longest wait for the handshake's answer, start-up included [s] (default 30).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        start_timeout: Option<f64>,
    },
}

impl ControllerConfig {
    pub fn name(&self) -> &str {
        match self {
            ControllerConfig::Pd { name, .. }
            | ControllerConfig::Pdr { name, .. }
            | ControllerConfig::Pdrf { name, .. }
            | ControllerConfig::ComputedTorque { name, .. }
            | ControllerConfig::External { name, .. } => name,
        }
    }
}
