//! `cobot-track model`: the JSON it prints, and clean failures on bad input.
#![cfg(feature = "mujoco")]

mod common;

use common::{assert_clean_failure, run, run_in};

const TWO_LINK: &str = include_str!("../models/two_link.urdf");

#[test]
fn model_matches_mujoco_on_the_paper_arm() {
    let r = run(&[
        "model",
        "--urdf",
        "models/two_link.urdf",
        "--q",
        "0.3,-0.7",
        "--qd",
        "1.1,-0.4",
        "--mujoco",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    for key in ["H", "C", "G", "bias"] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["H"].as_array().unwrap().len(), 2);
    assert_eq!(v["mujoco"]["M"].as_array().unwrap().len(), 2);
    let d = v["max_abs_diff"].as_f64().unwrap();
    assert!(d <= 1e-9, "max_abs_diff {d}");
    // The MJCF twin gives the same numbers.
    let r = run(&[
        "model",
        "--urdf",
        "models/two_link.urdf",
        "--q",
        "0.3,-0.7",
        "--qd",
        "1.1,-0.4",
        "--mjcf",
        "models/two_link.xml",
    ]);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    assert!(v["max_abs_diff"].as_f64().unwrap() <= 1e-9);
}

fn bad_urdf(text: &str, needle: &str) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("arm.urdf"), text).unwrap();
    let r = run_in(
        dir.path(),
        &[
            "model", "--urdf", "arm.urdf", "--q", "0,0", "--qd", "0,0", "--mujoco",
        ],
    );
    assert_clean_failure(&r, needle);
    assert!(r.stdout.is_empty(), "no output on failure: {}", r.stdout);
}

#[test]
fn missing_urdf() {
    bad_urdf_path("nope.urdf", "cannot read nope.urdf");
}

fn bad_urdf_path(p: &str, needle: &str) {
    let r = run(&["model", "--urdf", p, "--q", "0,0", "--qd", "0,0"]);
    assert_clean_failure(&r, needle);
}

#[test]
fn malformed_urdf() {
    bad_urdf("<robot name='x'><link name='a'>", "malformed URDF");
}

#[test]
fn negative_mass() {
    bad_urdf(
        &TWO_LINK.replace(r#"<mass value="0.7134"/>"#, r#"<mass value="-0.7134"/>"#),
        "mass -0.7134",
    );
}

#[test]
fn zero_mass_moving_link() {
    bad_urdf(
        &TWO_LINK.replace(r#"<mass value="0.7134"/>"#, r#"<mass value="0"/>"#),
        "non-positive mass",
    );
}

#[test]
fn inertia_breaking_the_triangle_inequality() {
    bad_urdf(
        &TWO_LINK.replace(
            r#"iyy="0.116" iyz="0" izz="0.116""#,
            r#"iyy="0.116" iyz="0" izz="0.001""#,
        ),
        "triangle inequality",
    );
}

#[test]
fn nan_in_the_urdf() {
    bad_urdf(
        &TWO_LINK.replace(r#"<mass value="4.8152"/>"#, r#"<mass value="NaN"/>"#),
        "link 'link1'",
    );
}

#[test]
fn state_of_the_wrong_length() {
    let r = run(&[
        "model",
        "--urdf",
        "models/two_link.urdf",
        "--q",
        "0.3,0.1,0.2",
        "--qd",
        "0,0",
    ]);
    assert_clean_failure(&r, "q has 3 entries but the arm has 2 joints");
}

#[test]
fn nan_in_the_state() {
    let r = run(&[
        "model",
        "--urdf",
        "models/two_link.urdf",
        "--q",
        "0.3,0.1",
        "--qd",
        "0,NaN",
    ]);
    assert_clean_failure(&r, "qd, joint 2 = NaN");
}

#[test]
fn missing_and_malformed_mjcf() {
    let r = run(&[
        "model",
        "--urdf",
        "models/two_link.urdf",
        "--q",
        "0,0",
        "--qd",
        "0,0",
        "--mjcf",
        "nope.xml",
    ]);
    assert_clean_failure(&r, "cannot read nope.xml");
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("bad.xml"),
        "<mujoco><worldbody><body></mujoco>",
    )
    .unwrap();
    let urdf = common::root("models/two_link.urdf");
    let r = run_in(
        dir.path(),
        &[
            "model",
            "--urdf",
            urdf.to_str().unwrap(),
            "--q",
            "0,0",
            "--qd",
            "0,0",
            "--mjcf",
            "bad.xml",
        ],
    );
    assert_clean_failure(&r, "MuJoCo could not load bad.xml");
}

#[test]
fn mjcf_with_a_different_number_of_joints() {
    let r = run(&[
        "model",
        "--urdf",
        "tests/models/spatial4.urdf",
        "--q",
        "0,0,0,0",
        "--qd",
        "0,0,0,0",
        "--mjcf",
        "models/two_link.xml",
    ]);
    assert_clean_failure(&r, "has 2 joints but the nominal model");
}
