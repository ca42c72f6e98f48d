//! Data safety, class 11: divergence time.

use std::path::Path;

use super::harness::*;

pub fn cases() -> Vec<Case> {
    let diverged_time = |d: &Path| -> Result<f64, String> {
        let m = metrics(d, "res")?;
        m["controllers"]["PD"]["diverged"]["time"]
            .as_f64()
            .ok_or_else(|| "PD did not diverge".to_string())
    };
    vec![
        Case::new(
            "PD with an absurd gain, step at 0.5 s: diverged.time >= 0.5",
            &["run", "div.toml", "--out", "res"],
        )
        .in_project()
        .prep(weightless)
        .file("div.toml", absurd_pd(0.5))
        .check(move |d, _| {
            let t = diverged_time(d)?;
            if t < 0.5 {
                return Err(format!("diverged.time = {t} s, before the step at 0.5 s"));
            }
            Ok(())
        })
        .outputs(&["res"]),
        Case::new(
            "divergence time not before the last logged step (step at 0.3 s)",
            &["run", "div.toml", "--out", "res"],
        )
        .in_project()
        .prep(weightless)
        .file("div.toml", absurd_pd(0.3))
        .check(move |d, _| {
            let t = diverged_time(d)?;
            let csv = read(d, "res/PD.csv")?;
            let last: f64 = csv
                .lines()
                .last()
                .and_then(|l| l.split(',').next())
                .and_then(|s| s.parse().ok())
                .unwrap_or(0.0);
            if t < last {
                return Err(format!(
                    "diverged.time = {t} s but the log runs to {last} s"
                ));
            }
            Ok(())
        })
        .outputs(&["res"]),
    ]
}

#[test]
fn class11_divergence_time() {
    super::class(11);
}
