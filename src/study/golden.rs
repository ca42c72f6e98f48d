//! Regression check of tracking metrics against golden files.
//!
//! A golden file is the `metrics.json` of a run (`DIR/<scenario name>.json`). Every metric of
//! every controller and joint is compared under a per-metric tolerance
//! `|now - golden| <= abs + rel |golden|`; metrics that are `null` (a step that never settled)
//! must stay `null`. A run that diverged never passes: it is a failing `diverged` row that
//! gives its divergence time (and the golden run's, where that diverged too), whatever the
//! golden file says; a golden run that diverged where the new one does not fails as well.
//! Tolerances have defaults ([`Tolerances::default`]) and can be overridden by
//! `DIR/tolerances.toml`.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value;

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
pub const METRICS: [&str; 16] = [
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
pub fn is_metric(name: &str) -> bool {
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

    fn get(&self, metric: &str) -> Tolerance {
        self.metrics.get(metric).copied().unwrap_or(self.default)
    }
}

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

/// One compared value.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub scenario: String,
    pub controller: String,
    /// `joint1.rmse_deg`, or `diverged`, `missing`.
    pub metric: String,
    pub golden: Option<f64>,
    pub now: Option<f64>,
    pub allowed: f64,
    pub passed: bool,
    pub note: String,
}

fn num(v: &Value) -> Option<f64> {
    v.as_f64()
}

/// One row of [`compare`] for a value that must not change beyond `allowed` (exact for
/// counts): `None` on one side fails unless both are `None`.
fn fact_row(
    scenario: &str,
    controller: &str,
    metric: &str,
    golden: Option<f64>,
    now: Option<f64>,
    allowed: f64,
) -> Comparison {
    let passed = match (golden, now) {
        (Some(a), Some(b)) => (b - a).abs() <= allowed,
        (None, None) => true,
        _ => false,
    };
    Comparison {
        scenario: scenario.to_string(),
        controller: controller.to_string(),
        metric: metric.to_string(),
        golden,
        now,
        allowed,
        passed,
        note: if passed { "" } else { "changed" }.to_string(),
    }
}

/// What the golden file states about the run beside the per-joint metrics: the joint
/// names, control period and steady-state window (the whole document), and each
/// controller's steps, simulated time, divergence time, Lyapunov values and MuJoCo warning
/// count. Only what the golden file holds is compared (older files lack some keys).
fn compare_facts(scenario: &str, golden: &Value, now: &Value, tol: &Tolerances) -> Vec<Comparison> {
    let mut out = Vec::new();
    if let Some(gj) = golden.get("joints") {
        if Some(gj) != now.get("joints") {
            let mut r = fact_row(scenario, "*", "joint_names", None, Some(0.0), 0.0);
            r.note = format!("joint names {gj} -> {}", now["joints"]);
            out.push(r);
        }
    }
    for k in ["control_period_s", "steady_state_window_s"] {
        if let Some(g) = golden.get(k) {
            let (g, n) = (num(g), num(&now[k]));
            let allowed = 1e-12 * g.unwrap_or(0.0).abs();
            out.push(fact_row(scenario, "*", k, g, n, allowed));
        }
    }
    let empty = serde_json::Map::new();
    let nc_all = now["controllers"].as_object().unwrap_or(&empty);
    for (name, gc) in golden["controllers"].as_object().unwrap_or(&empty) {
        let Some(nc) = nc_all.get(name) else { continue };
        if let Some(g) = gc.get("steps") {
            out.push(fact_row(
                scenario,
                name,
                "steps",
                num(g),
                num(&nc["steps"]),
                0.0,
            ));
        }
        if let Some(g) = gc.get("simulated_time_s") {
            let (g, n) = (num(g), num(&nc["simulated_time_s"]));
            let allowed = 1e-9 * g.unwrap_or(0.0).abs();
            out.push(fact_row(scenario, name, "simulated_time_s", g, n, allowed));
        }
        if let Some(gl) = gc.get("lyapunov").filter(|v| !v.is_null()) {
            for k in ["initial", "max", "final"] {
                let t = tol.get(&format!("lyapunov_{k}"));
                let g = num(&gl[k]);
                let allowed = t.abs + t.rel * g.unwrap_or(0.0).abs();
                let n = num(&nc["lyapunov"][k]);
                out.push(fact_row(
                    scenario,
                    name,
                    &format!("lyapunov.{k}"),
                    g,
                    n,
                    allowed,
                ));
            }
        }
        if let Some(g) = gc.get("mujoco_warnings").and_then(Value::as_array) {
            let n = nc["mujoco_warnings"].as_array().map_or(0, Vec::len);
            let r = fact_row(
                scenario,
                name,
                "mujoco_warnings",
                Some(g.len() as f64),
                Some(n as f64),
                0.0,
            );
            out.push(r);
        }
    }
    out
}

/// Compares a run's metrics document with its golden one: every per-joint metric within
/// its tolerance, and what [`compare_facts`] compares.
pub fn compare(scenario: &str, golden: &Value, now: &Value, tol: &Tolerances) -> Vec<Comparison> {
    let mut out = compare_facts(scenario, golden, now, tol);
    let empty = serde_json::Map::new();
    let g = golden["controllers"].as_object().unwrap_or(&empty);
    let n = now["controllers"].as_object().unwrap_or(&empty);
    let row =
        |controller: &str, metric: String, golden, now, allowed, passed, note: &str| Comparison {
            scenario: scenario.to_string(),
            controller: controller.to_string(),
            metric,
            golden,
            now,
            allowed,
            passed,
            note: note.to_string(),
        };
    for (name, gc) in g {
        let Some(nc) = n.get(name) else {
            out.push(row(
                name,
                "missing".into(),
                None,
                None,
                0.0,
                false,
                "controller no longer in the run",
            ));
            continue;
        };
        let (gd, nd) = (diverged_at(gc), diverged_at(nc));
        if let (Some(g), None) = (gd, nd) {
            let note = format!(
                "no longer diverges; the golden run DIVERGED at t = {}",
                secs(g)
            );
            out.push(row(
                name,
                "diverged".into(),
                Some(g),
                None,
                0.0,
                false,
                &note,
            ));
        }
        let gj = gc["joints"].as_array().map(Vec::as_slice).unwrap_or(&[]);
        let nj = nc["joints"].as_array().map(Vec::as_slice).unwrap_or(&[]);
        if gj.len() != nj.len() {
            out.push(row(
                name,
                "joints".into(),
                Some(gj.len() as f64),
                Some(nj.len() as f64),
                0.0,
                false,
                "joint count changed",
            ));
            continue;
        }
        for (j, (ga, na)) in gj.iter().zip(nj).enumerate() {
            let Some(ga) = ga.as_object() else { continue };
            let empty_now = serde_json::Map::new();
            let na_obj = na.as_object().unwrap_or(&empty_now);
            for (metric, gv) in ga {
                let key = format!("joint{}.{metric}", j + 1);
                let Some(nv) = na_obj.get(metric.as_str()) else {
                    out.push(row(
                        name,
                        key,
                        num(gv),
                        None,
                        0.0,
                        false,
                        "not in the run's metrics",
                    ));
                    continue;
                };
                let t = tol.get(metric);
                match (num(gv), num(nv)) {
                    (Some(a), Some(b)) => {
                        let allowed = t.abs + t.rel * a.abs();
                        let d = (b - a).abs();
                        out.push(row(name, key, Some(a), Some(b), allowed, d <= allowed, ""));
                    }
                    (None, None) => out.push(row(name, key, None, None, 0.0, true, "")),
                    (a, b) => out.push(row(name, key, a, b, 0.0, false, "null on one side")),
                }
            }
            // A metric the run produces must be in the golden file too.
            for (metric, nv) in na_obj.iter().filter(|(m, _)| !ga.contains_key(*m)) {
                let key = format!("joint{}.{metric}", j + 1);
                out.push(row(
                    name,
                    key,
                    None,
                    num(nv),
                    0.0,
                    false,
                    "missing in the golden file",
                ));
            }
        }
    }
    out.extend(divergences(scenario, g, n));
    for name in n.keys().filter(|k| !g.contains_key(*k)) {
        out.push(row(
            name,
            "new".into(),
            None,
            None,
            0.0,
            false,
            "controller not in the golden file",
        ));
    }
    out
}

/// A run that diverged fails, also where the golden run diverged too (at whatever time):
/// one failing `diverged` row per diverged controller of `now`, with both times.
fn divergences(
    scenario: &str,
    g: &serde_json::Map<String, Value>,
    n: &serde_json::Map<String, Value>,
) -> Vec<Comparison> {
    let mut out = Vec::new();
    for (name, nc) in n {
        let Some(t) = diverged_at(nc) else { continue };
        let gd = g.get(name).map(diverged_at);
        let note = match gd {
            Some(Some(gt)) => format!(
                "{name} DIVERGED at t = {}; the golden run too, at t = {}",
                secs(t),
                secs(gt)
            ),
            Some(None) => format!("{name} DIVERGED at t = {}; the golden run did not", secs(t)),
            None => format!("{name} DIVERGED at t = {}", secs(t)),
        };
        out.push(Comparison {
            scenario: scenario.to_string(),
            controller: name.to_string(),
            metric: "diverged".into(),
            golden: gd.flatten(),
            now: Some(t),
            allowed: 0.0,
            passed: false,
            note,
        });
    }
    out
}

/// A controller's divergence time in a metrics document: `Some` when it diverged (a time
/// that is not a number reads as NaN, still a divergence).
pub fn diverged_at(controller: &Value) -> Option<f64> {
    let d = &controller["diverged"];
    (!d.is_null()).then(|| num(&d["time"]).unwrap_or(f64::NAN))
}

/// Seconds as every command prints a divergence time.
fn secs(t: f64) -> String {
    format!("{t:.4} s")
}

fn fmt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.6e}"))
        .unwrap_or_else(|| "null".into())
}

/// A table of what moved (every failing value, and passing ones that changed at all).
pub fn table(rows: &[Comparison]) -> String {
    let moved: Vec<&Comparison> = rows
        .iter()
        .filter(|r| !r.passed || matches!((r.golden, r.now), (Some(a), Some(b)) if a != b))
        .collect();
    let mut s = format!(
        "{:<14} {:<10} {:<26} {:>14} {:>14} {:>11} {:>11}  {}\n",
        "scenario", "controller", "metric", "golden", "now", "|delta|", "allowed", "status"
    );
    for r in &moved {
        let delta = match (r.golden, r.now) {
            (Some(a), Some(b)) => format!("{:.3e}", (b - a).abs()),
            _ => "-".into(),
        };
        s.push_str(&format!(
            "{:<14} {:<10} {:<26} {:>14} {:>14} {:>11} {:>11.3e}  {}{}\n",
            r.scenario,
            r.controller,
            r.metric,
            fmt(r.golden),
            fmt(r.now),
            delta,
            r.allowed,
            if r.passed { "ok" } else { "FAIL" },
            if r.note.is_empty() {
                String::new()
            } else {
                format!(" ({})", r.note)
            }
        ));
    }
    let failed = rows.iter().filter(|r| !r.passed).count();
    s.push_str(&format!(
        "{} values compared, {} moved, {} outside tolerance\n",
        rows.len(),
        moved.len(),
        failed
    ));
    s
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// How every JUnit report of [`junit`] begins: an existing file that begins so was written
/// by `check` and may be replaced by the next one.
pub const JUNIT_HEAD: &str = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites>\n  <testsuite name=\"cobot-track check\" ";

/// JUnit XML: one test case per compared value.
pub fn junit(rows: &[Comparison]) -> String {
    let failures = rows.iter().filter(|r| !r.passed).count();
    let mut s = format!(
        "{JUNIT_HEAD}tests=\"{}\" failures=\"{failures}\" errors=\"0\">\n",
        rows.len()
    );
    for r in rows {
        let class = xml_escape(&format!("{}.{}", r.scenario, r.controller));
        let name = xml_escape(&r.metric);
        if r.passed {
            s.push_str(&format!(
                "    <testcase classname=\"{class}\" name=\"{name}\"/>\n"
            ));
        } else {
            let msg = xml_escape(&format!(
                "golden {} now {} allowed {:.3e} {}",
                fmt(r.golden),
                fmt(r.now),
                r.allowed,
                r.note
            ));
            s.push_str(&format!(
                "    <testcase classname=\"{class}\" name=\"{name}\">\n      <failure message=\"{msg}\"/>\n    </testcase>\n"
            ));
        }
    }
    s.push_str("  </testsuite>\n</testsuites>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn doc(rmse: f64, settle: Option<f64>, diverged: bool) -> Value {
        json!({"controllers": {"PD": {"diverged": if diverged { json!({"time": 1.0, "reason": "x"}) } else { Value::Null },
            "joints": [{"rmse_deg": rmse, "settling_time_s": settle}]}}})
    }

    #[test]
    fn values_within_tolerance_pass_and_others_fail_by_name() {
        let tol = Tolerances::default();
        let rows = compare(
            "s",
            &doc(1.0, Some(0.5), false),
            &doc(1.005, Some(0.501), false),
            &tol,
        );
        assert!(rows.iter().all(|r| r.passed), "{rows:?}");
        let rows = compare(
            "s",
            &doc(1.0, Some(0.5), false),
            &doc(1.2, None, false),
            &tol,
        );
        let failed: Vec<&str> = rows
            .iter()
            .filter(|r| !r.passed)
            .map(|r| r.metric.as_str())
            .collect();
        assert_eq!(failed, vec!["joint1.rmse_deg", "joint1.settling_time_s"]);
        let rows = compare("s", &doc(1.0, None, false), &doc(1.0, None, true), &tol);
        assert!(rows.iter().any(|r| r.metric == "diverged" && !r.passed));
        let t = table(&rows);
        assert!(
            t.contains("PD DIVERGED at t = 1.0000 s; the golden run did not"),
            "{t}"
        );
        let x = junit(&rows);
        assert!(x.contains("failures=\"1\"") && x.contains("<failure"));
        assert!(x.contains("DIVERGED at t = 1.0000 s"), "{x}");
    }

    #[test]
    fn a_diverged_run_never_passes_even_against_a_diverged_golden_run() {
        let tol = Tolerances::default();
        let d = doc(1.0, None, true);
        // The golden file was made from the same diverged run: still a failure, with both times.
        let rows = compare("s", &d, &d, &tol);
        let failed: Vec<&Comparison> = rows.iter().filter(|r| !r.passed).collect();
        assert_eq!(failed.len(), 1, "{rows:?}");
        let r = failed[0];
        assert_eq!(
            (r.controller.as_str(), r.metric.as_str()),
            ("PD", "diverged")
        );
        assert_eq!((r.golden, r.now), (Some(1.0), Some(1.0)));
        assert!(
            r.note
                .contains("PD DIVERGED at t = 1.0000 s; the golden run too, at t = 1.0000 s"),
            "{}",
            r.note
        );
        assert!(junit(&rows).contains("failures=\"1\""));
        // The golden run diverged and this one does not: a failure naming the golden time.
        let rows = compare("s", &d, &doc(1.0, None, false), &tol);
        let r = rows.iter().find(|r| !r.passed).unwrap();
        assert!(r.note.contains("no longer diverges"), "{}", r.note);
        assert_eq!(r.golden, Some(1.0));
        // A new controller that diverged says so too.
        let mut n = doc(1.0, None, false);
        n["controllers"]["X"] = json!({"diverged": {"time": 0.25, "reason": "x"}, "joints": []});
        let rows = compare("s", &doc(1.0, None, false), &n, &tol);
        assert!(rows
            .iter()
            .any(|r| r.controller == "X" && r.note == "X DIVERGED at t = 0.2500 s"));
    }

    fn full_doc() -> Value {
        json!({"scenario": "s", "joints": ["a", "b"], "control_period_s": 0.001,
            "steady_state_window_s": 1.0,
            "controllers": {"PDR": {"joints": [{"rmse_deg": 1.0}], "diverged": null,
                "steps": 3000, "simulated_time_s": 3.0,
                "lyapunov": {"initial": 2.0, "max": 2.0, "final": 0.5},
                "mujoco_warnings": []}}})
    }

    #[test]
    fn every_fact_the_golden_file_states_is_compared() {
        let tol = Tolerances::default();
        let g = full_doc();
        assert!(compare("s", &g, &g, &tol).iter().all(|r| r.passed));
        type Edit = fn(&mut Value);
        let cases: [(&str, Edit); 9] = [
            ("joint_names", |d| d["joints"] = json!(["a", "c"])),
            ("control_period_s", |d| d["control_period_s"] = json!(0.002)),
            ("steady_state_window_s", |d| {
                d["steady_state_window_s"] = json!(0.5)
            }),
            ("steps", |d| d["controllers"]["PDR"]["steps"] = json!(2999)),
            ("simulated_time_s", |d| {
                d["controllers"]["PDR"]["simulated_time_s"] = json!(2.9)
            }),
            ("lyapunov.initial", |d| {
                d["controllers"]["PDR"]["lyapunov"]["initial"] = json!(3.0)
            }),
            ("lyapunov.final", |d| {
                d["controllers"]["PDR"]["lyapunov"] = Value::Null
            }),
            ("mujoco_warnings", |d| {
                d["controllers"]["PDR"]["mujoco_warnings"] = json!([{"time": 1.0, "warning": "w"}])
            }),
            ("diverged", |d| {
                d["controllers"]["PDR"]["diverged"] = json!({"time": 1.0, "reason": "x"})
            }),
        ];
        for (metric, change) in cases {
            let mut now = full_doc();
            change(&mut now);
            let failed: Vec<String> = compare("s", &g, &now, &tol)
                .into_iter()
                .filter(|r| !r.passed)
                .map(|r| r.metric)
                .collect();
            assert!(
                failed.iter().any(|m| m == metric),
                "{metric}: failed rows {failed:?}"
            );
        }
        // Both diverged: a failure that states both times.
        let (mut a, mut b) = (full_doc(), full_doc());
        a["controllers"]["PDR"]["diverged"] = json!({"time": 1.0, "reason": "x"});
        b["controllers"]["PDR"]["diverged"] = json!({"time": 1.5, "reason": "x"});
        let rows = compare("s", &a, &b, &tol);
        assert!(rows.iter().any(|r| r.metric == "diverged"
            && !r.passed
            && (r.golden, r.now) == (Some(1.0), Some(1.5))));
        // A golden file without these keys (an older one) compares the metrics alone.
        let old = json!({"controllers": {"PDR": {"joints": [{"rmse_deg": 1.0}]}}});
        assert!(compare("s", &old, &full_doc(), &tol)
            .iter()
            .all(|r| r.passed));
    }
}
