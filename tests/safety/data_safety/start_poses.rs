//! Data safety: start poses outside the joint ranges (initial q, keyframes) are refused before
//! any run.

use super::harness::*;

/// arm7_sine.toml starting at `[initial] lines`.
fn arm7_start(lines: &str) -> Prep {
    test_scenario(
        "arm7_sine.toml",
        vec![(
            ARM7_REFERENCE.to_string(),
            format!("[initial]\n{lines}\n\n{ARM7_REFERENCE}"),
        )],
    )
}

fn start_range_cases() -> Vec<Case> {
    let arm7 = |model: Edits, start: &str| {
        vec![
            test_model("arm7.xml", model),
            test_model("arm7.urdf", Vec::new()),
            arm7_start(start),
        ]
    };
    let home = (
        "qpos=\"0 0.5 0 -1.2 0 0.8 0\"",
        "qpos=\"0 2.6 0 -1.2 0 0.8 0\"",
    );
    let fingers = (
        "0 0.5 0 -1.2 0 0.8 0 0.02 0.02\"",
        "0 0.5 0 -1.2 0 0.8 0 0.05 0.02\"",
    );
    vec![
        arm_case(
            "arm7 [initial] q with joint2 = 2.5 (range +-2.094)",
            "arm7_sine.toml",
            arm7(Vec::new(), "q = [0.0, 2.5, 0.0, -1.2, 0.0, 0.8, 0.0]"),
        )
        .fails(&[
            &["initial.q"],
            &["joint 2 (joint2)"],
            &["2.5"],
            &["[-2.094, 2.094]"],
        ]),
        arm_case(
            "arm7 [initial] q with joint7 = -3.06 (range +-3.054)",
            "arm7_sine.toml",
            arm7(Vec::new(), "q = [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, -3.06]"),
        )
        .fails(&[
            &["initial.q"],
            &["joint 7 (joint7)"],
            &["-3.06"],
            &["[-3.054, 3.054]"],
        ]),
        arm_case(
            "arm7 [initial] keyframe with joint2 = 2.6 in the MJCF",
            "arm7_sine.toml",
            arm7(edits(&[home]), "keyframe = \"home\""),
        )
        .fails(&[
            &["initial.keyframe = \"home\""],
            &["joint 2 (joint2)"],
            &["2.6"],
            &["[-2.094, 2.094]"],
        ]),
        arm_case(
            "gripper keyframe holding finger_left at 0.05 (range [0, 0.04])",
            "arm7_gripper_sine.toml",
            vec![
                test_model("arm7_gripper.xml", edits(&[fingers])),
                test_model("arm7_gripper.urdf", Vec::new()),
                test_scenario("arm7_gripper_sine.toml", Vec::new()),
            ],
        )
        .fails(&[
            &["initial.keyframe = \"home\""],
            &["finger_left"],
            &["0.05"],
            &["[0, 0.04]"],
        ]),
        arm_case(
            "arm7 [initial] q at the end of joint2's range (2.094) runs",
            "arm7_sine.toml",
            arm7(Vec::new(), "q = [0.0, 2.094, 0.0, -1.2, 0.0, 0.8, 0.0]"),
        )
        .outputs(&["out"])
        .limit(120)
        .succeeds(),
        arm_case(
            "arm7 [initial] q 1e-12 past joint2's range (round-off) runs",
            "arm7_sine.toml",
            arm7(
                Vec::new(),
                "q = [0.0, 2.094000000001, 0.0, -1.2, 0.0, 0.8, 0.0]",
            ),
        )
        .outputs(&["out"])
        .limit(120)
        .succeeds(),
    ]
}

#[test]
fn start_poses_outside_joint_ranges_are_refused() {
    run_class(
        17,
        "start poses outside the joint ranges",
        start_range_cases(),
    );
}
