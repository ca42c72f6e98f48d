//! `[uncertainty]` of a scenario file: the declared ranges of the plant's parameters that
//! `bound = "derived"` covers (docs/control.md#derived-bound). Declarations only; the plant
//! module checks them against the arm and turns them into the bound's ranges.
//!
//! Every range is a pair `[lo, hi]`. Scales are relative to the controller's nominal model
//! (true value / nominal value); damping, armature and friction loss are the true values; the
//! disturbance is a bound on the magnitude of the external torque on the joint. What the
//! table does not list is taken to be exactly the nominal model's (and no disturbance).

use serde::{Deserialize, Deserializer, Serialize};

use super::plant::{expand_tables, named_entry, Names};
use crate::util::error::Result;

/// Reads an optional `[lo, hi]`: exactly two numbers.
fn pair<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[f64; 2]>, D::Error> {
    use serde::de::Error as _;
    let v: Option<Vec<f64>> = Option::deserialize(d)?;
    match v {
        None => Ok(None),
        Some(v) if v.len() == 2 => Ok(Some([v[0], v[1]])),
        Some(v) => Err(D::Error::custom(format!(
            "a range is [lo, hi], two numbers; got {} numbers",
            v.len()
        ))),
    }
}

/// `[uncertainty]`: per body and per joint ranges.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UncertaintyConfig {
    /// `[[uncertainty.bodies]]`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bodies: Vec<BodyUncertainty>,
    /// `[[uncertainty.joints]]`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub joints: Vec<JointUncertainty>,
    /// Where the ranges came from (`"uncertainty"` or `"sweep"`); written into the resolved
    /// scenario, ignored on input.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
}

/// The ranges of one body (named as in the nominal model and the plant file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyUncertainty {
    /// The body, or `"*"`: every body of the controlled arm. Not together with `bodies`.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub body: String,
    /// Several bodies with the same ranges (instead of `body`); expanded in the resolved
    /// scenario.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bodies: Vec<String>,
    /// True mass / nominal mass, `0 < lo <= hi`; default `[1, 1]`.
    #[serde(
        default,
        deserialize_with = "pair",
        skip_serializing_if = "Option::is_none"
    )]
    pub mass_scale: Option<[f64; 2]>,
    /// True rotational inertia about the centre of mass / nominal, `0 < lo <= hi`; default
    /// `[1, 1]`.
    #[serde(
        default,
        deserialize_with = "pair",
        skip_serializing_if = "Option::is_none"
    )]
    pub inertia_scale: Option<[f64; 2]>,
}

/// The ranges of one joint (named as in the plant file or the nominal model).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointUncertainty {
    /// The joint, or `"*"`: every controlled joint. Not together with `joints`.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub joint: String,
    /// Several joints with the same ranges (instead of `joint`); expanded in the resolved
    /// scenario.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub joints: Vec<String>,
    /// True viscous damping [N m s/rad or N s/m], `0 <= lo <= hi`; default the nominal's.
    #[serde(
        default,
        deserialize_with = "pair",
        skip_serializing_if = "Option::is_none"
    )]
    pub damping: Option<[f64; 2]>,
    /// True armature (rotor inertia on H's diagonal) [kg m^2 or kg], `0 <= lo <= hi`;
    /// default the nominal's.
    #[serde(
        default,
        deserialize_with = "pair",
        skip_serializing_if = "Option::is_none"
    )]
    pub armature: Option<[f64; 2]>,
    /// Coulomb friction (MuJoCo frictionloss) [N m or N], `0 <= lo <= hi`; default none.
    #[serde(
        default,
        deserialize_with = "pair",
        skip_serializing_if = "Option::is_none"
    )]
    pub frictionloss: Option<[f64; 2]>,
    /// Magnitude of the external disturbance torque on the joint [N m or N],
    /// `0 <= lo <= hi`; default none.
    #[serde(
        default,
        deserialize_with = "pair",
        skip_serializing_if = "Option::is_none"
    )]
    pub disturbance: Option<[f64; 2]>,
}

impl UncertaintyConfig {
    /// The table with every `"*"` and list expanded to one entry per body or joint (a name
    /// covered twice refused, as in `[[plant.perturbation.bodies]]`).
    pub fn expanded(&self, bodies: &Names, joints: &Names) -> Result<Self> {
        let mut out = self.clone();
        (out.bodies, out.joints) =
            expand_tables("uncertainty", (&self.bodies, &self.joints), bodies, joints)?;
        Ok(out)
    }
}

named_entry!(BodyUncertainty, body, bodies);
named_entry!(JointUncertainty, joint, joints);
