//! `[reference]` of a scenario file: declarations only; `build()` lives in the reference
//! module.

use serde::{Deserialize, Serialize};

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
        start: Option<Vec<f64>>,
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
        offset: Option<Vec<f64>>,
    },
    /// `offset + sum_k amplitude_k sin(frequency_k t + phase_k)`.
    SumOfSines {
        components: Vec<SineComponent>,
        #[serde(default)]
        offset: Option<Vec<f64>>,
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
