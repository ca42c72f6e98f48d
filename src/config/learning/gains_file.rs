//! The gains file that learning writes (`gains.toml`), read back checked.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::MAX_LEARN_PLANTS;
use crate::config::controller::FeedbackGains;
use crate::config::locate;
use crate::util::error::{Error, Result};
use crate::util::fsguard::{self, MAX_ITERATIONS, MAX_SMALL_STATE_BYTES};
use crate::util::validate::{self, Kind, Sign};

/// `gains.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainsFile {
    /// Joint names of the arm the gains were learned on.
    pub joints: Vec<String>,
    pub scenario: String,
    pub iterations: u64,
    pub first_cost: f64,
    pub last_cost: f64,
    /// The learned estimate (without dither) after the last iteration.
    #[serde(rename = "final")]
    pub final_gains: FeedbackGains,
    /// The gains of the cheapest iteration.
    pub best: FeedbackGains,
    pub best_cost: f64,
    /// Why learning ended: `converged` (the stopping rule held) or `budget` (the iterations
    /// ran out). Absent in files written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped: Option<Stopped>,
    /// Whether the stopping rule (the scenario's, or the default one that judges a run
    /// without `stop`) holds at the last iteration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub converged: Option<bool>,
    /// The price of effort `rho` the gains were learned with.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub effort_weight: Option<f64>,
    /// How many plants each iteration was scored on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plants: Option<u64>,
    /// Where each final gain sits in its box, in log space.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub position: Vec<GainPosition>,
}

/// Why a learning run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Stopped {
    Converged,
    Budget,
}

impl Stopped {
    /// The name written in files (`converged`, `budget`), printed the same way.
    pub fn name(self) -> &'static str {
        match self {
            Stopped::Converged => "converged",
            Stopped::Budget => "budget",
        }
    }
}

/// Where a final gain sits relative to its bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BoundSide {
    Inside,
    Lower,
    Upper,
}

impl BoundSide {
    /// The name written in files (`inside`, `lower`, `upper`), printed the same way.
    pub fn name(self) -> &'static str {
        match self {
            BoundSide::Inside => "inside",
            BoundSide::Lower => "lower",
            BoundSide::Upper => "upper",
        }
    }
}

/// A final gain and its place in the box `[min, max]`: `fraction` =
/// `ln(k / min) / ln(max / min)` (0 at the lower bound, 1 at the upper), `at` = `lower`
/// below [`AT_BOUND`], `upper` above `1 - AT_BOUND`, else `inside`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainPosition {
    pub gain: String,
    pub value: f64,
    pub min: f64,
    pub max: f64,
    pub fraction: f64,
    pub at: BoundSide,
}

/// A gain within this fraction of its box (in log space) from a bound is at that bound.
pub(crate) const AT_BOUND: f64 = 0.01;

impl GainPosition {
    /// The position of `value` in `[min, max]`.
    pub fn of(gain: &str, value: f64, min: f64, max: f64) -> Self {
        let fraction = if max > min {
            ((value / min).ln() / (max / min).ln()).clamp(0.0, 1.0)
        } else {
            0.5
        };
        GainPosition {
            gain: gain.to_string(),
            value,
            min,
            max,
            fraction,
            at: side(fraction),
        }
    }
}

fn side(fraction: f64) -> BoundSide {
    if fraction <= AT_BOUND {
        BoundSide::Lower
    } else if fraction >= 1.0 - AT_BOUND {
        BoundSide::Upper
    } else {
        BoundSide::Inside
    }
}

/// Most joints a gains file may name.
const MAX_GAIN_JOINTS: usize = 1000;

impl GainsFile {
    /// Reads a gains file (a regular file of at most
    /// [`crate::util::fsguard::MAX_SMALL_STATE_BYTES`]) for an arm with these joints, and checks
    /// every field ([`Self::check`]).
    pub fn read_checked(path: &Path, joints: &[String]) -> Result<Self> {
        let text = fsguard::read_input_text(path, "gains file", MAX_SMALL_STATE_BYTES)?;
        Self::parse(path, &text, joints)
    }

    /// Parses and checks the text of a gains file for an arm with these joints; `path`
    /// names it in messages.
    pub fn parse(path: &Path, text: &str, joints: &[String]) -> Result<Self> {
        let g: GainsFile = locate::parse(path, text)?;
        if g.joints != joints {
            return Err(Error::Config(format!(
                "{}: the gains are for joints {}, but the arm has {:?}",
                path.display(),
                fsguard::clip(&format!("{:?}", g.joints), 120),
                joints
            )));
        }
        g.check()
            .map_err(|e| Error::Config(format!("{}: {}", path.display(), plain(e))))?;
        Ok(g)
    }

    /// Checks every field as strictly as a scenario: joint names present and distinct,
    /// 1..=[`MAX_ITERATIONS`] iterations, costs finite and >= 0, gains one per joint, finite
    /// and > 0.
    pub fn check(&self) -> Result<()> {
        let n = self.joints.len();
        if n == 0 || n > MAX_GAIN_JOINTS {
            return Err(validate::config(format!(
                "joints: {n} names; must be 1..={MAX_GAIN_JOINTS}"
            )));
        }
        for (i, j) in self.joints.iter().enumerate() {
            if j.is_empty() || self.joints[..i].contains(j) {
                return Err(validate::config(format!(
                    "joints, entry {} = '{}': empty or named twice",
                    i + 1,
                    fsguard::clip(j, 40)
                )));
            }
        }
        if self.iterations == 0 || self.iterations > MAX_ITERATIONS {
            return Err(validate::config(format!(
                "iterations = {}: must be in 1..={MAX_ITERATIONS}",
                self.iterations
            )));
        }
        for (k, v) in [
            ("first_cost", self.first_cost),
            ("last_cost", self.last_cost),
            ("best_cost", self.best_cost),
        ] {
            validate::number(k, v, Sign::NonNegative)?;
        }
        for (k, g) in [("final", &self.final_gains), ("best", &self.best)] {
            validate::vector(
                &format!("{k}.kp"),
                &g.kp,
                Some(n),
                Sign::Positive,
                Kind::Config,
            )?;
            validate::vector(
                &format!("{k}.kd"),
                &g.kd,
                Some(n),
                Sign::Positive,
                Kind::Config,
            )?;
        }
        self.check_summary()
    }

    /// Checks the learning summary: the stop reason against `converged`, the effort weight
    /// and plant count, and each position against the final gain it describes.
    fn check_summary(&self) -> Result<()> {
        if self.stopped == Some(Stopped::Converged) && self.converged == Some(false) {
            return Err(validate::config(
                "stopped = \"converged\" but converged = false",
            ));
        }
        if let Some(rho) = self.effort_weight {
            validate::number("effort_weight", rho, Sign::NonNegative)?;
        }
        if let Some(k) = self.plants {
            if k == 0 || k > MAX_LEARN_PLANTS {
                return Err(validate::config(format!(
                    "plants = {k}: must be in 1..={MAX_LEARN_PLANTS}"
                )));
            }
        }
        if self.position.is_empty() {
            return Ok(());
        }
        let n = self.joints.len();
        if self.position.len() != 2 * n {
            return Err(validate::config(format!(
                "position: {} entries; must be one per gain ({})",
                self.position.len(),
                2 * n
            )));
        }
        for (i, p) in self.position.iter().enumerate() {
            let (kind, j) = (if i % 2 == 0 { "kp" } else { "kd" }, i / 2);
            let name = format!("{kind}{}", j + 1);
            let key = format!("position, entry {} ({name})", i + 1);
            let value = if i % 2 == 0 {
                self.final_gains.kp[j]
            } else {
                self.final_gains.kd[j]
            };
            let ok_bounds = p.min.is_finite() && p.min > 0.0 && p.max.is_finite() && p.max >= p.min;
            if p.gain != name || !ok_bounds || p.value.to_bits() != value.to_bits() {
                return Err(validate::config(format!(
                    "{key}: must name {name}, hold the final gain {value} and finite bounds 0 < min <= max"
                )));
            }
            let want = GainPosition::of(&name, value, p.min, p.max);
            if (p.fraction - want.fraction).abs() > 1e-9 || p.at != want.at {
                return Err(validate::config(format!(
                    "{key}: fraction = {}, at = {:?} do not follow from the gain and its bounds (fraction {}, {:?})",
                    p.fraction, p.at, want.fraction, want.at
                )));
            }
        }
        Ok(())
    }
}

/// The message of a configuration error, without the variant's prefix.
fn plain(e: Error) -> String {
    match e.map_config(|m| m) {
        Error::Config(m) => m,
        other => other.to_string(),
    }
}
