//! Data safety: a payload or a body perturbation on a body welded to a moving one is accepted.

use super::harness::*;

/// arm7_sine.toml with `table` put before its reference.
fn arm7_with(table: &str) -> Vec<Prep> {
    vec![
        test_model("arm7.xml", Vec::new()),
        test_model("arm7.urdf", Vec::new()),
        test_scenario(
            "arm7_sine.toml",
            vec![(
                ARM7_REFERENCE.to_string(),
                format!("{table}\n\n{ARM7_REFERENCE}"),
            )],
        ),
    ]
}

fn welded_cases() -> Vec<Case> {
    let payload = |body: &str| {
        format!(
            "[plant.perturbation.payload]\nbody = \"{body}\"\nmass = 1.5\noffset = [0.0, 0.0, 0.05]"
        )
    };
    let bodies =
        |body: &str| format!("[[plant.perturbation.bodies]]\nbody = \"{body}\"\nmass_scale = 1.4");
    vec![
        arm_case(
            "a payload on the tool (welded to link7) runs, the note naming link7",
            "arm7_sine.toml",
            arm7_with(&payload("tool")),
        )
        .outputs(&["out"])
        .limit(120)
        .check(|d, o| {
            if o.code != Some(0) {
                return Err(format!("exit {:?}: {}", o.code, clip(&o.stderr)));
            }
            if !(o.stderr.contains("'tool'") && o.stderr.contains("'link7'")) {
                return Err(format!(
                    "no note naming the moving body: {}",
                    clip(&o.stderr)
                ));
            }
            read(d, "out/metrics.json").map(|_| ())
        }),
        arm_case(
            "a body perturbation on the tool (welded to link7) runs",
            "arm7_sine.toml",
            arm7_with(&bodies("tool")),
        )
        .outputs(&["out"])
        .limit(120)
        .succeeds(),
        arm_case(
            "a payload on the base (welded to the world) is refused",
            "arm7_sine.toml",
            arm7_with(&payload("base")),
        )
        .fails(&[
            &["plant.perturbation.payload.body"],
            &["'base'"],
            &["world"],
        ]),
        arm_case(
            "a body perturbation on the base (welded to the world) is refused",
            "arm7_sine.toml",
            arm7_with(&bodies("base")),
        )
        .fails(&[
            &["plant.perturbation.bodies[1].body"],
            &["'base'"],
            &["world"],
        ]),
    ]
}

#[test]
fn a_payload_on_a_welded_body_rides_on_the_body_it_is_welded_to() {
    run_class(
        19,
        "payloads and perturbations on welded bodies",
        welded_cases(),
    );
}
