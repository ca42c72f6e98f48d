//! `[sweep]` of a scenario file (Monte-Carlo ranges) and the shard notation `I/K`.
//! Declarations only; drawing and applying samples lives in the sweep module.

use serde::{Deserialize, Serialize};

use crate::util::error::{Error, Result};
use crate::util::opt::Opt;

/// Distribution of a swept parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Distribution {
    /// Uniform on [low, high].
    Uniform,
    /// Normal(mean, std), clipped to [min, max] when given.
    Normal,
}

/// One swept parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepParameter {
    /// What is drawn: `body.<name>.mass_scale | inertia_scale | com_shift_x | com_shift_y |
    /// com_shift_z`, `joint.<name>.damping | damping_scale | frictionloss | armature |
    /// torque_limit`, `payload.mass`, `disturbance.<index>.amplitude | value | std | frequency`.
    /// A `<name>` of `*` gives one drawn value to every moving body / controlled joint.
    pub target: String,
    pub distribution: Distribution,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub low: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub high: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub std: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
}

/// `[sweep]` of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepConfig {
    #[serde(default)]
    pub seed: u64,
    pub parameters: Vec<SweepParameter>,
}

/// Which samples a shard runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// Parses `I/K`.
    pub fn parse(s: &str) -> Result<Self> {
        let bad = || {
            Error::Config(format!(
                "{opt_shard} {s}: expected I/K with 0 <= I < K",
                opt_shard = Opt::Shard
            ))
        };
        let (a, b) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    pub fn samples(&self, total: usize) -> Vec<usize> {
        (self.index..total).step_by(self.count).collect()
    }
}
