//! `[reference]` of a scenario file: declarations only; `build()` lives in the reference
//! module.

use serde::{Deserialize, Serialize};

/// A joint-space pose: one value per joint, or the name of a keyframe of the plant's model
/// file (an MJCF `<key name="home" qpos="...">`), e.g. `offset = "home"`.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Pose {
    Values(Vec<f64>),
    Keyframe(String),
}

impl<'de> Deserialize<'de> for Pose {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        super::locate::one_of(
            d,
            "a list of joint values (numbers) or the name of a keyframe (string)",
            |v| match v {
                toml::Value::String(s) => Ok(Pose::Keyframe(s)),
                v => v.clone().try_into().map(Pose::Values).map_err(|_| v),
            },
        )
    }
}

impl ReferenceConfig {
    /// Replaces keyframe names by their joint values (`lookup` reads the plant's keyframes).
    pub(crate) fn resolve_keyframes<E>(
        &mut self,
        mut lookup: impl FnMut(&str, &str) -> Result<Vec<f64>, E>,
    ) -> Result<(), E> {
        let pose = match self {
            ReferenceConfig::Step { start, .. } => start.as_mut().map(|p| ("reference.start", p)),
            ReferenceConfig::Sine { offset, .. } | ReferenceConfig::SumOfSines { offset, .. } => {
                offset.as_mut().map(|p| ("reference.offset", p))
            }
            _ => None,
        };
        if let Some((key, p)) = pose {
            if let Pose::Keyframe(name) = p {
                *p = Pose::Values(lookup(key, name)?);
            }
        }
        Ok(())
    }
}

/// A reference, as declared in a scenario file (`[reference]`, `type = ...`). Angles in rad
/// (m for prismatic joints), frequencies in rad/s, times in s; vectors have one entry per
/// joint.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ReferenceConfig {
    /// From `start` to `start + amplitude` at `time`; with `smoothing = T > 0` the step is a
    /// quintic ramp of duration T (rest to rest), otherwise an ideal step (zero velocity).
    Step {
        amplitude: Vec<f64>,
        #[serde(default)]
        start: Option<Pose>,
        #[serde(default)]
        time: f64,
        #[serde(default)]
        smoothing: f64,
    },
    /// `offset + amplitude sin(frequency t + phase)`.
    Sine {
        amplitude: Vec<f64>,
        frequency: Vec<f64>,
        #[serde(default)]
        phase: Option<Vec<f64>>,
        #[serde(default)]
        offset: Option<Pose>,
    },
    /// `offset + sum_k amplitude_k sin(frequency_k t + phase_k)`.
    SumOfSines {
        components: Vec<SineComponent>,
        #[serde(default)]
        offset: Option<Pose>,
    },
    /// Quintic point-to-point from `from` at `t0` to `to` at `t1`, rest to rest.
    Quintic {
        from: Vec<f64>,
        to: Vec<f64>,
        #[serde(default)]
        t0: f64,
        t1: f64,
    },
    /// Waypoints joined by rest-to-rest quintics; held before the first and after the last.
    Waypoints { points: Vec<Waypoint> },
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SineComponent {
    pub amplitude: Vec<f64>,
    pub frequency: Vec<f64>,
    #[serde(default)]
    pub phase: Option<Vec<f64>>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    pub time: f64,
    pub q: Vec<f64>,
}
