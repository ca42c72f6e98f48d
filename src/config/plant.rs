//! `[plant]` of a scenario file: the MuJoCo model and its declared perturbations (TOML/serde,
//! unknown keys rejected). Declarations only; the plant module builds and checks them.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::util::error::{Error, Result};

/// MuJoCo integrator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    Euler,
    Rk4,
    Implicit,
    Implicitfast,
}

impl Integrator {
    /// The name used in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Euler => "euler",
            Integrator::Rk4 => "rk4",
            Integrator::Implicit => "implicit",
            Integrator::Implicitfast => "implicitfast",
        }
    }
}

/// The simulated plant: a MuJoCo model file plus declared perturbations.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantConfig {
    /// MJCF (.xml) or URDF (.urdf) file, relative to the scenario file.
    pub model: PathBuf,
    /// Seed of every random stream of the plant (sensor noise, noise disturbances).
    #[serde(default)]
    pub seed: u64,
    /// Physics timestep [s]; default: the model file's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timestep: Option<f64>,
    /// Integrator; default: the model file's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub integrator: Option<Integrator>,
    /// Control period [s], a whole multiple of the timestep (zero-order hold); default: one
    /// timestep.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control_period: Option<f64>,
    /// `[plant.sampling]`: computation delay, encoder quantisation and the velocity the
    /// controller sees (docs/sampled_data.md); default: none of them, today's ideal sampling.
    #[serde(default, skip_serializing_if = "SamplingConfig::is_ideal")]
    pub sampling: SamplingConfig,
    #[serde(default)]
    pub perturbation: PerturbationConfig,
}

/// `[plant.sampling]`: how a digital controller sees the arm and when its torque arrives, on
/// top of the zero-order hold of `control_period` (docs/sampled_data.md).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SamplingConfig {
    /// Computation delay [s]: the torque computed from the sample at t is applied from
    /// t + delay (the previous torque, zero at first, is held until then). A whole multiple
    /// of the physics timestep; 0 or absent: applied at t, as without this table.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay: Option<f64>,
    /// Encoder resolution: counts per revolution (revolute joints) or per metre (slide
    /// joints), one number for every joint or one per joint. The controller sees the
    /// position rounded to the nearest count; absent: not quantised.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub encoder_counts: Option<EncoderCounts>,
    /// Where the controller's velocity comes from: `"measured"` (the true velocity plus any
    /// `sensor_noise.qd_std`, the default) or `"filtered"` (the backward difference of the
    /// sensed position through a first-order low-pass of cut-off `velocity_cutoff_hz`).
    #[serde(default, skip_serializing_if = "VelocitySource::is_measured")]
    pub velocity: VelocitySource,
    /// Cut-off of the velocity filter [Hz], below the Nyquist rate 1 / (2 control_period);
    /// required by (and only by) `velocity = "filtered"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity_cutoff_hz: Option<f64>,
}

impl SamplingConfig {
    /// No delay, no quantisation, measured velocity: the loop as without `[plant.sampling]`.
    pub(crate) fn is_ideal(&self) -> bool {
        *self == SamplingConfig::default()
    }
}

/// Encoder counts: one number for every joint or a list with one per joint.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum EncoderCounts {
    All(f64),
    PerJoint(Vec<f64>),
}

impl<'de> Deserialize<'de> for EncoderCounts {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        super::locate::one_of(
            d,
            "a number of counts for every joint, or a list with one per joint",
            |v| match v {
                toml::Value::Integer(i) => Ok(EncoderCounts::All(i as f64)),
                toml::Value::Float(f) => Ok(EncoderCounts::All(f)),
                v => v
                    .clone()
                    .try_into()
                    .map(EncoderCounts::PerJoint)
                    .map_err(|_| v),
            },
        )
    }
}

/// The source of the velocity the controller sees.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VelocitySource {
    /// The simulator's velocity, plus any declared sensor noise.
    #[default]
    Measured,
    /// Differentiated from the sensed (quantised) position and low-pass filtered.
    Filtered,
}

impl VelocitySource {
    pub(crate) fn is_measured(&self) -> bool {
        *self == VelocitySource::Measured
    }
}

/// Everything by which the plant differs from its model file.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerturbationConfig {
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bodies: Vec<BodyPerturbation>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub joints: Vec<JointPerturbation>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub payload: Option<PayloadConfig>,
    /// External disturbance torques Xi(t), entering as in the paper's Eq. 6:
    /// `H qdd + C qd + G + D qd + Xi(t) = tau`. Terms on the same joint add up.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub disturbance: Vec<DisturbanceConfig>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor_noise: Option<SensorNoiseConfig>,
}

fn one() -> f64 {
    1.0
}

/// Perturbation of one body's inertial parameters (or of several bodies alike).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyPerturbation {
    /// Body name in the model (URDF link name), or `"*"`: every body that carries a
    /// controlled joint. Not together with `bodies`.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub body: String,
    /// Several bodies perturbed alike (instead of `body`); expanded, one entry per body, in
    /// the resolved scenario.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bodies: Vec<String>,
    /// Multiplies the mass only; the rotational inertia is scaled by `inertia_scale`.
    #[serde(default = "one")]
    pub mass_scale: f64,
    /// Multiplies the rotational inertia about the centre of mass.
    #[serde(default = "one")]
    pub inertia_scale: f64,
    /// Added to the centre of mass, body frame [m].
    #[serde(default, deserialize_with = "super::arrays::exactly")]
    pub com_shift: [f64; 3],
}

/// Perturbation of one joint (or of several joints alike).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointPerturbation {
    /// Joint name in the model, or `"*"`: every controlled joint. Not together with `joints`.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub joint: String,
    /// Several joints perturbed alike (instead of `joint`); expanded, one entry per joint, in
    /// the resolved scenario.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub joints: Vec<String>,
    /// Viscous damping [N m s/rad], replacing the model file's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping: Option<f64>,
    /// Multiplies the model file's damping (not together with `damping`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping_scale: Option<f64>,
    /// Coulomb friction (MuJoCo frictionloss) [N m].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frictionloss: Option<f64>,
    /// Rotor inertia added to the joint (MuJoCo armature) [kg m^2].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub armature: Option<f64>,
    /// Symmetric torque limit [N m]; commanded torques are clipped to it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque_limit: Option<f64>,
}

impl JointPerturbation {
    /// The entry of joint `name` in `joints`, appended with nothing perturbed when absent.
    pub fn entry<'a>(joints: &'a mut Vec<JointPerturbation>, name: &str) -> &'a mut Self {
        let i = match joints.iter().position(|j| j.joint == name) {
            Some(i) => i,
            None => {
                joints.push(JointPerturbation {
                    joint: name.to_string(),
                    joints: Vec::new(),
                    damping: None,
                    damping_scale: None,
                    frictionloss: None,
                    armature: None,
                    torque_limit: None,
                });
                joints.len() - 1
            }
        };
        &mut joints[i]
    }
}

/// The names a wildcard `"*"` stands for and the names an entry may list, for one kind of
/// entry (bodies or joints).
pub struct Names<'a> {
    /// What `"*"` covers: the bodies of the controlled joints, or the controlled joints.
    pub every: &'a [String],
    /// Whether a listed name exists (a body or joint of the model).
    pub known: &'a dyn Fn(&str) -> bool,
    /// The names the refusal of an unknown one offers.
    pub offer: &'a [String],
}

/// Entries naming one thing each or several (`field = "*"`, `fields = [...]`), expanded to one
/// entry per name so that everything downstream reads one name. A name covered by two entries
/// is refused: a wildcard plus an exception would silently drop the wildcard's other values
/// for that name, so an exception is written by listing the others instead of `"*"`. Tables
/// without a wildcard or a list are returned as they are (their own checks name their keys).
pub(crate) fn expand_names<T: Clone>(
    table: &str,
    (field, fields): (&str, &str),
    entries: &[T],
    get: impl Fn(&T) -> (&str, &[String]),
    set: impl Fn(&mut T, String),
    names: &Names,
) -> Result<Vec<T>> {
    let grouped = entries.iter().any(|e| {
        let (one, many) = get(e);
        one.is_empty() || one == "*" || !many.is_empty()
    });
    if !grouped {
        return Ok(entries.to_vec());
    }
    let mut out: Vec<T> = Vec::new();
    let mut owner: Vec<(String, usize)> = Vec::new();
    for (i, e) in entries.iter().enumerate() {
        let key = format!("{table}[{i}]");
        for name in covered(&key, (field, fields), get(e), names)? {
            if let Some((_, j)) = owner.iter().find(|(n, _)| *n == name) {
                return Err(Error::Config(format!(
                    "{key}: {field} '{}' is also covered by {table}[{j}]; each {field} takes one \
                     entry (for an exception to \"*\", list the others in {fields} = [...])",
                    clip(&name)
                )));
            }
            owner.push((name.clone(), i));
            let mut one = e.clone();
            set(&mut one, name);
            out.push(one);
        }
    }
    Ok(out)
}

fn clip(s: &str) -> String {
    crate::util::fsguard::clip(s, 40)
}

/// The names one entry covers: `"*"` every one, a list those (each known, none twice), else
/// the one name.
fn covered(
    key: &str,
    (field, fields): (&str, &str),
    (one, many): (&str, &[String]),
    names: &Names,
) -> Result<Vec<String>> {
    match (one, many.is_empty()) {
        ("", true) => Err(Error::Config(format!(
            "{key}: give {field} = \"NAME\" (or \"*\" for every one) or {fields} = [...]"
        ))),
        (_, false) if !one.is_empty() => Err(Error::Config(format!(
            "{key}: give {field} or {fields}, not both"
        ))),
        ("*", true) => Ok(names.every.to_vec()),
        (_, true) => Ok(vec![one.to_string()]),
        _ => {
            for (k, n) in many.iter().enumerate() {
                if !(names.known)(n) {
                    return Err(Error::Config(format!(
                        "{key}.{fields}[{k}] = '{}': no such {field} (known: {})",
                        clip(n),
                        clip(&names.offer.join(", "))
                    )));
                }
                if many[..k].contains(n) {
                    return Err(Error::Config(format!(
                        "{key}.{fields}[{k}] = '{}' is listed twice",
                        clip(n)
                    )));
                }
            }
            Ok(many.to_vec())
        }
    }
}

impl PerturbationConfig {
    /// `[[plant.perturbation.bodies]]` and `[[plant.perturbation.joints]]` with every `"*"`
    /// and list expanded to one entry per body or joint.
    pub fn expanded(&self, bodies: &Names, joints: &Names) -> Result<Self> {
        let mut out = self.clone();
        (out.bodies, out.joints) = expand_tables(
            "plant.perturbation",
            (&self.bodies, &self.joints),
            bodies,
            joints,
        )?;
        Ok(out)
    }
}

/// An entry of a per-body or per-joint table: the one name it gives (`body = "..."`) and the
/// names it lists (`bodies = [...]`).
pub(crate) trait NamedEntry: Clone {
    fn names(&self) -> (&str, &[String]);
    /// The entry made to name `name` alone.
    fn name_one(&mut self, name: String);
}

/// [`NamedEntry`] for a table entry type with the one-name field `$one` and the list `$many`.
macro_rules! named_entry {
    ($t:ty, $one:ident, $many:ident) => {
        impl $crate::config::plant::NamedEntry for $t {
            fn names(&self) -> (&str, &[String]) {
                (self.$one.as_str(), self.$many.as_slice())
            }
            fn name_one(&mut self, name: String) {
                self.$one = name;
                self.$many.clear();
            }
        }
    };
}
pub(crate) use named_entry;

named_entry!(BodyPerturbation, body, bodies);
named_entry!(JointPerturbation, joint, joints);

/// The `bodies` and `joints` arrays of `table` expanded by [`expand_names`], bodies first.
pub(crate) fn expand_tables<B: NamedEntry, J: NamedEntry>(
    table: &str,
    (b, j): (&[B], &[J]),
    bodies: &Names,
    joints: &Names,
) -> Result<(Vec<B>, Vec<J>)> {
    let b = expand_names(
        &format!("{table}.bodies"),
        ("body", "bodies"),
        b,
        B::names,
        B::name_one,
        bodies,
    )?;
    let j = expand_names(
        &format!("{table}.joints"),
        ("joint", "joints"),
        j,
        J::names,
        J::name_one,
        joints,
    )?;
    Ok((b, j))
}

/// A payload rigidly fixed to a body (by default the last one, the tip link).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadConfig {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub body: Option<String>,
    /// Mass [kg].
    pub mass: f64,
    /// Position of the payload's centre of mass in the body frame [m].
    #[serde(deserialize_with = "super::arrays::exactly")]
    pub offset: [f64; 3],
    /// Principal inertia of the payload about its own centre, body axes [kg m^2]; default a
    /// point mass.
    #[serde(default, deserialize_with = "super::arrays::exactly")]
    pub inertia: [f64; 3],
}

/// One term of the disturbance torque on one joint.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum DisturbanceConfig {
    /// `Xi = value`.
    Constant { joint: String, value: f64 },
    /// `Xi = amplitude sin(frequency t + phase)`, frequency in rad/s.
    Sine {
        joint: String,
        amplitude: f64,
        frequency: f64,
        #[serde(default)]
        phase: f64,
    },
    /// Band-limited noise with standard deviation `std`: a sum of `components` sines with
    /// frequencies uniform in (0, cutoff_hz] and random phases, drawn from the plant seed.
    Noise {
        joint: String,
        std: f64,
        cutoff_hz: f64,
        #[serde(default = "default_components")]
        components: usize,
    },
}

fn default_components() -> usize {
    32
}

impl DisturbanceConfig {
    pub fn joint(&self) -> &str {
        match self {
            DisturbanceConfig::Constant { joint, .. }
            | DisturbanceConfig::Sine { joint, .. }
            | DisturbanceConfig::Noise { joint, .. } => joint,
        }
    }
}

/// Gaussian measurement noise on q and qd (standard deviations per joint).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorNoiseConfig {
    #[serde(default)]
    pub q_std: Vec<f64>,
    #[serde(default)]
    pub qd_std: Vec<f64>,
}

impl PlantConfig {
    /// Whether the plant draws random numbers (sensor noise, a noise disturbance): the only
    /// uses of `seed`, so a plant without them runs the same whatever its seed.
    pub(crate) fn has_random_streams(&self) -> bool {
        let p = &self.perturbation;
        p.sensor_noise.is_some()
            || p.disturbance
                .iter()
                .any(|d| matches!(d, DisturbanceConfig::Noise { .. }))
    }

    /// The model path resolved against the folder of the file that declared it.
    pub(crate) fn model_path(&self, base: &Path) -> PathBuf {
        base.join(&self.model)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body(name: &str, list: &[&str], mass: f64) -> BodyPerturbation {
        BodyPerturbation {
            body: name.into(),
            bodies: list.iter().map(|s| s.to_string()).collect(),
            mass_scale: mass,
            inertia_scale: 1.0,
            com_shift: [0.0; 3],
        }
    }

    fn expand(bodies: Vec<BodyPerturbation>) -> Result<Vec<(String, f64)>> {
        let every: Vec<String> = ["link1", "link2", "link3"].map(String::from).to_vec();
        let known = |n: &str| n == "tool" || every.iter().any(|b| b == n);
        let names = Names {
            every: &every,
            known: &known,
            offer: &every,
        };
        let p = PerturbationConfig {
            bodies,
            ..PerturbationConfig::default()
        };
        let out = p.expanded(&names, &names)?;
        Ok(out
            .bodies
            .into_iter()
            .map(|b| (b.body, b.mass_scale))
            .collect())
    }

    #[test]
    fn wildcards_and_lists_expand_to_one_entry_per_name() {
        let got = expand(vec![body("*", &[], 1.2)]).unwrap();
        let names: Vec<&str> = got.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["link1", "link2", "link3"]);
        assert!(got.iter().all(|(_, m)| *m == 1.2));
        // A list may name any body of the model; an exception to "*" is a list of the others.
        let got = expand(vec![
            body("", &["link1", "tool"], 1.1),
            body("link2", &[], 2.0),
        ]);
        assert_eq!(
            got.unwrap(),
            [
                ("link1".into(), 1.1),
                ("tool".into(), 1.1),
                ("link2".into(), 2.0)
            ]
        );
        // Plain tables pass through as they are.
        assert_eq!(
            expand(vec![body("x", &[], 1.0)]).unwrap(),
            [("x".into(), 1.0)]
        );
    }

    #[test]
    fn a_name_covered_twice_or_an_unclear_entry_is_refused() {
        for (bodies, needle) in [
            (
                vec![body("*", &[], 1.2), body("link2", &[], 1.3)],
                "bodies[1]: body 'link2' is also covered by plant.perturbation.bodies[0]",
            ),
            (
                vec![body("link1", &["link2"], 1.0)],
                "give body or bodies, not both",
            ),
            (
                vec![body("", &[], 1.0), body("*", &[], 1.0)],
                "bodies[0]: give body",
            ),
            (
                vec![body("", &["link1", "nope"], 1.0)],
                "bodies[1] = 'nope': no such body",
            ),
            (
                vec![body("", &["link1", "link1"], 1.0)],
                "'link1' is listed twice",
            ),
        ] {
            let e = expand(bodies).unwrap_err().to_string();
            assert!(e.contains(needle), "{e}");
        }
    }
}
