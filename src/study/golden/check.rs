//! A golden file checked as strictly as a scenario.

use std::path::Path;

use serde_json::Value;

use crate::util::error::{Error, Result};
use crate::util::fsguard;

use super::tolerances::is_metric;

fn golden_err(path: &Path, at: &str, m: impl std::fmt::Display) -> Error {
    Error::Config(format!("golden file {}: {at}: {m}", path.display()))
}

/// Checks a golden file (a metrics document) as strictly as a scenario: only the keys a
/// metrics document has, of their types; the scenario named as the file is; every
/// controller with its joints, whose metrics are known names with numbers >= 0 or null.
pub fn check_golden(path: &Path, doc: &Value, scenario: &str) -> Result<()> {
    let top = doc
        .as_object()
        .ok_or_else(|| golden_err(path, "the document", "must be a JSON object"))?;
    const TOP: [&str; 5] = [
        "scenario",
        "joints",
        "control_period_s",
        "steady_state_window_s",
        "controllers",
    ];
    if let Some(k) = top.keys().find(|k| !TOP.contains(&k.as_str())) {
        return Err(golden_err(
            path,
            &fsguard::clip(k, 60),
            "not a key of a metrics document",
        ));
    }
    if let Some(v) = top.get("scenario") {
        if v.as_str() != Some(scenario) {
            return Err(golden_err(
                path,
                "scenario",
                format!("must be \"{scenario}\", the scenario it is the golden file of"),
            ));
        }
    }
    if let Some(v) = top.get("joints") {
        if !v.as_array().is_some_and(|a| a.iter().all(Value::is_string)) {
            return Err(golden_err(path, "joints", "must be a list of joint names"));
        }
    }
    for k in ["control_period_s", "steady_state_window_s"] {
        if let Some(v) = top.get(k) {
            if !v.as_f64().is_some_and(|x| x.is_finite() && x > 0.0) {
                return Err(golden_err(path, k, "must be a number > 0"));
            }
        }
    }
    let controllers = top
        .get("controllers")
        .and_then(Value::as_object)
        .ok_or_else(|| golden_err(path, "controllers", "must be an object of controllers"))?;
    if controllers.is_empty() {
        return Err(golden_err(path, "controllers", "names no controller"));
    }
    for (name, c) in controllers {
        check_golden_controller(path, &format!("controllers.{}", fsguard::clip(name, 60)), c)?;
    }
    Ok(())
}

fn check_golden_controller(path: &Path, key: &str, c: &Value) -> Result<()> {
    const KEYS: [&str; 6] = [
        "joints",
        "diverged",
        "mujoco_warnings",
        "steps",
        "simulated_time_s",
        "lyapunov",
    ];
    let c = c
        .as_object()
        .ok_or_else(|| golden_err(path, key, "must be an object"))?;
    if let Some(k) = c.keys().find(|k| !KEYS.contains(&k.as_str())) {
        return Err(golden_err(
            path,
            &format!("{key}.{}", fsguard::clip(k, 60)),
            "not a key of a controller's metrics",
        ));
    }
    match c.get("diverged") {
        None | Some(Value::Null) => {}
        Some(Value::Object(d))
            if d.get("time").and_then(Value::as_f64).is_some()
                && d.get("reason").is_some_and(Value::is_string) => {}
        Some(_) => {
            return Err(golden_err(
                path,
                &format!("{key}.diverged"),
                "must be null or {time, reason}",
            ))
        }
    }
    if let Some(v) = c.get("steps") {
        if v.as_u64().is_none() {
            return Err(golden_err(
                path,
                &format!("{key}.steps"),
                "must be a whole number >= 0",
            ));
        }
    }
    let joints = c
        .get("joints")
        .and_then(Value::as_array)
        .ok_or_else(|| golden_err(path, &format!("{key}.joints"), "must be a list of joints"))?;
    for (j, m) in joints.iter().enumerate() {
        let at = format!("{key}.joint{}", j + 1);
        let m = m
            .as_object()
            .ok_or_else(|| golden_err(path, &at, "must be an object of metrics"))?;
        for (k, v) in m {
            let at = format!("{at}.{}", fsguard::clip(k, 60));
            if !is_metric(k) {
                return Err(golden_err(path, &at, "not a metric"));
            }
            let ok = v.is_null() || v.as_f64().is_some_and(|x| x.is_finite() && x >= 0.0);
            if !ok {
                return Err(golden_err(path, &at, "must be a number >= 0 or null"));
            }
        }
    }
    Ok(())
}
