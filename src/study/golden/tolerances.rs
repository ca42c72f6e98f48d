//! Tolerances per metric, their defaults and `tolerances.toml`; the metric names.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::util::error::{Error, Result};
use crate::util::fsguard;

/// Relative and absolute tolerance of one metric.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerance {
    pub rel: f64,
    pub abs: f64,
}

/// Tolerance per metric name; metrics not listed use `default`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerances {
    pub default: Tolerance,
    #[serde(default)]
    pub metrics: BTreeMap<String, Tolerance>,
}

impl Default for Tolerances {
    /// 1 % relative on every metric, with absolute floors that fit each unit: 1e-4 deg
    /// (1.7e-6 rad) on errors, 2 ms on times, 0.1 point on overshoot.
    fn default() -> Self {
        let t = |rel, abs| Tolerance { rel, abs };
        let mut m = BTreeMap::new();
        for k in [
            "rmse_deg",
            "max_abs_deg",
            "ss_mean_abs_deg",
            "ss_max_abs_deg",
        ] {
            m.insert(k.to_string(), t(0.01, 1e-4));
        }
        for k in [
            "rmse_rad",
            "max_abs_rad",
            "ss_mean_abs_rad",
            "ss_max_abs_rad",
        ] {
            m.insert(k.to_string(), t(0.01, 1.7e-6));
        }
        for k in ["settling_time_s", "rise_time_s", "saturation_time_s"] {
            m.insert(k.to_string(), t(0.01, 0.002));
        }
        m.insert("overshoot_pct".into(), t(0.01, 0.1));
        m.insert("iae".into(), t(0.01, 1e-6));
        m.insert("itae".into(), t(0.01, 1e-6));
        m.insert("effort".into(), t(0.01, 1e-6));
        m.insert("peak_torque".into(), t(0.01, 1e-6));
        Tolerances {
            default: t(0.01, 1e-9),
            metrics: m,
        }
    }
}

/// The metrics of one joint in a metrics document, with the names of a revolute joint;
/// a prismatic joint's `*_deg` and `*_rad` are named `*_mm` and `*_m`.
pub(crate) const METRICS: [&str; 16] = [
    "rmse_deg",
    "rmse_rad",
    "max_abs_deg",
    "max_abs_rad",
    "ss_mean_abs_deg",
    "ss_mean_abs_rad",
    "ss_max_abs_deg",
    "ss_max_abs_rad",
    "iae",
    "itae",
    "settling_time_s",
    "rise_time_s",
    "overshoot_pct",
    "effort",
    "peak_torque",
    "saturation_time_s",
];

/// Whether `name` is a metric of a metrics document (either unit of a joint).
pub(crate) fn is_metric(name: &str) -> bool {
    let base = if let Some(b) = name.strip_suffix("_mm") {
        format!("{b}_deg")
    } else if let Some(b) = name.strip_suffix("_m") {
        format!("{b}_rad")
    } else {
        name.to_string()
    };
    METRICS.contains(&base.as_str())
}

impl Tolerances {
    /// `DIR/tolerances.toml` if present (a regular file of at most
    /// [`crate::util::fsguard::MAX_SMALL_STATE_BYTES`]), else the defaults.
    pub fn load(dir: &Path) -> Result<Self> {
        let p = dir.join("tolerances.toml");
        match std::fs::symlink_metadata(&p) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Self::default()),
            Err(e) => return Err(Error::io(&p, e)),
            Ok(_) => {}
        }
        let text = fsguard::read_input_text(&p, "tolerances file", fsguard::MAX_SMALL_STATE_BYTES)?;
        Self::parse(&p, &text)
    }

    /// Parses and checks the text of a tolerances file; `path` names it in messages.
    pub fn parse(path: &Path, text: &str) -> Result<Self> {
        let t: Tolerances = toml::from_str(text).map_err(|e| Error::from_toml(path, text, &e))?;
        t.check()
            .map_err(|m| Error::Config(format!("{}: {m}", path.display())))?;
        Ok(t)
    }

    /// Every tolerance finite and >= 0, every metric named one of [`METRICS`] (in either
    /// unit).
    pub fn check(&self) -> std::result::Result<(), String> {
        let one = |key: &str, t: &Tolerance| {
            for (k, v) in [("rel", t.rel), ("abs", t.abs)] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(format!(
                        "{key}.{k} = {}: must be a finite number >= 0",
                        crate::util::validate::show(v)
                    ));
                }
            }
            Ok(())
        };
        one("default", &self.default)?;
        for (name, t) in &self.metrics {
            if !is_metric(name) {
                return Err(format!(
                    "metrics.{}: not a metric (the metrics are {})",
                    fsguard::clip(name, 60),
                    METRICS.join(", ")
                ));
            }
            one(&format!("metrics.{name}"), t)?;
        }
        Ok(())
    }

    pub(super) fn get(&self, metric: &str) -> Tolerance {
        self.metrics.get(metric).copied().unwrap_or(self.default)
    }
}
