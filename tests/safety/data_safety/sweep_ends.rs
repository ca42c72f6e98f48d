//! Data safety: every end of every sweep range is checked before sample 0.

use super::harness::*;

fn sweep_end_cases() -> Vec<Case> {
    let sweep = |from: &str, to: &str| rep(&sweep_text(), from, to);
    let args = &["sweep", "w.toml", "--samples", "40", "--out", "res"];
    vec![
        Case::new("a uniform mass_scale on [-0.05, 1.5]", args)
            .in_project()
            .file(
                "w.toml",
                sweep("low = 1.0\nhigh = 1.6", "low = -0.05\nhigh = 1.5"),
            )
            .quick(15.0)
            .fails(&[
                &["sweep.parameters[0]"],
                &["body.link2.mass_scale"],
                &["low end -0.05"],
            ]),
        Case::new("a uniform joint damping on [-0.1, 0.8]", args)
            .in_project()
            .file(
                "w.toml",
                sweep("low = 0.1\nhigh = 0.8", "low = -0.1\nhigh = 0.8"),
            )
            .quick(15.0)
            .fails(&[
                &["sweep.parameters[2]"],
                &["joint.joint1.damping"],
                &["low end -0.1"],
            ]),
        Case::new("a clipped normal whose min is 0 on a mass_scale", args)
            .in_project()
            .file("w.toml", sweep("min = 0.9\n", "min = 0.0\n"))
            .quick(15.0)
            .fails(&[&["sweep.parameters[1]"], &["min end 0"]]),
        Case::new("a normal without min on a mass_scale", args)
            .in_project()
            .file("w.toml", sweep("min = 0.9\nmax = 1.2\n", ""))
            .quick(15.0)
            .fails(&[
                &["sweep.parameters[1]"],
                &["body.link1.mass_scale"],
                &["without min"],
            ]),
    ]
}

#[test]
fn every_end_of_every_sweep_range_is_checked_before_sample_0() {
    run_class(20, "sweep range ends", sweep_end_cases());
}
