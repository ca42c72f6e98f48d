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

mod check;
mod compare;
mod report;
mod tolerances;

pub use check::check_golden;
pub use compare::compare;
pub(crate) use compare::Comparison;
pub(crate) use report::JUNIT_HEAD;
pub use report::{junit, table};
pub use tolerances::Tolerances;

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;
    use serde_json::Value;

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
