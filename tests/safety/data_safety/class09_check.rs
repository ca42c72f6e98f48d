//! Data safety, class 9: the regression gate compares everything.

use std::path::Path;

use super::harness::*;

pub fn cases() -> Vec<Case> {
    let check = ["check", "s.toml", "--baseline", "golden"];
    let tol =
        |text: &'static str| move |d: &Path| put(d, "golden/tolerances.toml", text.as_bytes());
    vec![
        Case::new("golden file lacking a metric", &check)
            .in_project()
            .prep(golden)
            .prep(|d| {
                edit_golden(d, |v| {
                    v["controllers"]["PD"]["joints"][0]
                        .as_object_mut()
                        .unwrap()
                        .remove("rmse_deg");
                })
            })
            .fails(&[&["rmse_deg"]]),
        Case::new("golden file with every metric removed", &check)
            .in_project()
            .prep(golden)
            .prep(|d| {
                edit_golden(d, |v| {
                    for (_, c) in v["controllers"].as_object_mut().unwrap() {
                        for j in c["joints"].as_array_mut().unwrap() {
                            *j = serde_json::json!({});
                        }
                    }
                })
            })
            .fails(&[&["rmse_deg", "metric", "missing"]]),
        Case::new("golden file with an extra metric", &check)
            .in_project()
            .prep(golden)
            .prep(|d| {
                edit_golden(d, |v| {
                    v["controllers"]["PD"]["joints"][0]["wobble_deg"] = serde_json::json!(1.0);
                })
            })
            .fails(&[&["wobble_deg"]]),
        Case::new("negative relative tolerance", &check)
            .in_project()
            .prep(golden)
            .prep(tol(
                "[default]\nrel = 0.01\nabs = 1e-9\n[metrics.rmse_deg]\nrel = -0.5\nabs = 0.0\n",
            ))
            .fails(&[&["tolerances.toml"], &["rel", "rmse_deg"]]),
        Case::new("negative default tolerance", &check)
            .in_project()
            .prep(golden)
            .prep(tol("[default]\nrel = 0.01\nabs = -1.0\n"))
            .fails(&[&["tolerances.toml"], &["abs", "default"]]),
        Case::new("NaN tolerance", &check)
            .in_project()
            .prep(golden)
            .prep(tol("[default]\nrel = nan\nabs = 1e-9\n"))
            .fails(&[&["tolerances.toml"], &["rel", "NaN", "nan"]]),
        Case::new("infinite tolerance", &check)
            .in_project()
            .prep(golden)
            .prep(tol(
                "[default]\nrel = 0.01\nabs = 1e-9\n[metrics.effort]\nrel = inf\nabs = 0.0\n",
            ))
            .fails(&[&["tolerances.toml"], &["effort", "inf"]]),
        Case::new("tolerance naming an unknown metric", &check)
            .in_project()
            .prep(golden)
            .prep(tol(
                "[default]\nrel = 0.01\nabs = 1e-9\n[metrics.rmse_dge]\nrel = 0.1\nabs = 0.0\n",
            ))
            .fails(&[&["rmse_dge"]]),
        Case::new("unchanged golden files pass (control)", &check)
            .in_project()
            .prep(golden)
            .succeeds(),
    ]
}

#[test]
fn class09_check_compares_everything() {
    super::class(9);
}
