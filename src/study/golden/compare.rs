//! A run's metrics document compared with its golden one.

use serde::Serialize;
use serde_json::Value;

use super::tolerances::Tolerances;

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
pub(crate) fn diverged_at(controller: &Value) -> Option<f64> {
    let d = &controller["diverged"];
    (!d.is_null()).then(|| num(&d["time"]).unwrap_or(f64::NAN))
}

/// Seconds as every command prints a divergence time.
fn secs(t: f64) -> String {
    format!("{t:.4} s")
}

pub(super) fn fmt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.6e}"))
        .unwrap_or_else(|| "null".into())
}
