//! `[plant]` of a scenario file: the MuJoCo model and its declared perturbations (TOML/serde,
//! unknown keys rejected). Declarations only; the plant module builds and checks them.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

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
    pub fn is_ideal(&self) -> bool {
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
    pub fn is_measured(&self) -> bool {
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

/// Perturbation of one body's inertial parameters.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyPerturbation {
    /// Body name in the model (URDF link name).
    pub body: String,
    /// Multiplies the mass only; the rotational inertia is scaled by `inertia_scale`.
    #[serde(default = "one")]
    pub mass_scale: f64,
    /// Multiplies the rotational inertia about the centre of mass.
    #[serde(default = "one")]
    pub inertia_scale: f64,
    /// Added to the centre of mass, body frame [m].
    #[serde(default)]
    pub com_shift: [f64; 3],
}

/// Perturbation of one joint.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointPerturbation {
    pub joint: String,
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

/// A payload rigidly fixed to a body (by default the last one, the tip link).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadConfig {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub body: Option<String>,
    /// Mass [kg].
    pub mass: f64,
    /// Position of the payload's centre of mass in the body frame [m].
    pub offset: [f64; 3],
    /// Principal inertia of the payload about its own centre, body axes [kg m^2]; default a
    /// point mass.
    #[serde(default)]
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
    pub fn has_random_streams(&self) -> bool {
        let p = &self.perturbation;
        p.sensor_noise.is_some()
            || p.disturbance
                .iter()
                .any(|d| matches!(d, DisturbanceConfig::Noise { .. }))
    }

    /// The model path resolved against the folder of the file that declared it.
    pub fn model_path(&self, base: &Path) -> PathBuf {
        base.join(&self.model)
    }
}
