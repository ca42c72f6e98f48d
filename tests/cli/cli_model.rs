//! `cobot-track model`: the JSON it prints, and clean failures on bad input.

use crate::common::{assert_clean_failure, run, run_in};

const TWO_LINK: &str = include_str!("../../models/two_link.urdf");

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
    let urdf = crate::common::root("models/two_link.urdf");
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

fn json(r: &crate::common::Run) -> serde_json::Value {
    assert_eq!(r.code, 0, "{}", r.stderr);
    serde_json::from_str(&r.stdout).unwrap()
}

const UR5E_Q: &str = "0.1,-1.2,1.3,-1,-1.5,0.3";
const UR5E_QD: &str = "0.2,0.1,-0.3,0.4,0.5,-0.2";

/// `--nominal` takes an MJCF: H includes the file's armature and equals MuJoCo's M on the
/// same file; the plant's file, when the same arm, agrees to rounding.
#[test]
fn nominal_mjcf_matches_mujoco_on_the_same_file() {
    let v = json(&run(&[
        "model",
        "--nominal",
        "models/ur5e_class.xml",
        "--q",
        UR5E_Q,
        "--qd",
        UR5E_QD,
        "--mujoco",
    ]));
    let d = v["max_abs_diff"].as_f64().unwrap();
    assert!(d <= 1e-9, "max_abs_diff {d}");
    assert_eq!(v["difference_sources"][0], "none: the two models agree");
    // The damping and the armature are the file's.
    assert_eq!(v["D"], serde_json::json!([1.0, 1.0, 1.0, 0.3, 0.3, 0.3]));
    assert_eq!(
        v["breakdown"]["armature"]["nominal"],
        serde_json::json!([0.15, 0.15, 0.15, 0.03, 0.03, 0.03])
    );
    // The URDF nominal against the MJCF plant: armature is named as the only source.
    let v = json(&run(&[
        "model",
        "--nominal",
        "models/ur5e_class.urdf",
        "--plant",
        "models/ur5e_class.xml",
        "--q",
        UR5E_Q,
        "--qd",
        UR5E_QD,
    ]));
    assert!(v["max_abs_diff"].as_f64().unwrap() > 0.1);
    let s = v["difference_sources"].as_array().unwrap();
    assert_eq!(s.len(), 1, "{s:?}");
    assert!(
        s[0].as_str()
            .unwrap()
            .starts_with("armature (H's diagonal): nominal [0.0"),
        "{s:?}"
    );
    let rest = v["breakdown"]["with_plant_armature"]["max_abs_diff_H"]
        .as_f64()
        .unwrap();
    assert!(rest <= 1e-9, "{rest}");
}

/// A plant with other damping, armature and link masses: each source is named, and the
/// bodies that differ are listed.
#[test]
fn plant_differences_are_named_by_source() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(crate::common::root("models/two_link.xml")).unwrap();
    std::fs::write(dir.path().join("nominal.xml"), &text).unwrap();
    let plant = text
        .replace("mass=\"0.7134\"", "mass=\"0.9\"")
        .replace("damping=\"0.1\"", "damping=\"0.7\" armature=\"0.02\"");
    assert_ne!(plant, text);
    std::fs::write(dir.path().join("plant.xml"), plant).unwrap();
    let v = json(&run_in(
        dir.path(),
        &[
            "model",
            "--nominal",
            "nominal.xml",
            "--plant",
            "plant.xml",
            "--q",
            "0.3,-0.7",
            "--qd",
            "1.1,-0.4",
        ],
    ));
    let s: Vec<String> = v["difference_sources"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap().to_string())
        .collect();
    assert_eq!(s.len(), 3, "{s:?}");
    assert!(s[0].starts_with("armature"), "{s:?}");
    assert!(s[1].starts_with("damping") && s[1].contains("0.7"), "{s:?}");
    assert!(
        s[2].starts_with("masses, inertias or kinematics") && s[2].contains("mass"),
        "{s:?}"
    );
    assert_eq!(
        v["breakdown"]["damping"]["plant"],
        serde_json::json!([0.2, 0.7])
    );
    assert_eq!(
        v["breakdown"]["armature"]["plant"],
        serde_json::json!([0.0, 0.02])
    );
    assert_eq!(v["breakdown"]["bodies"][0]["joint"], 2);
    assert_eq!(
        v["breakdown"]["bodies"][0]["mass"],
        serde_json::json!([0.7134, 0.9])
    );
    assert_eq!(v["breakdown"]["bodies"].as_array().unwrap().len(), 1);
}

/// The old flags keep working with an MJCF too, and `--states` takes an MJCF nominal.
#[test]
fn old_flags_and_states_with_an_mjcf() {
    let v = json(&run(&[
        "model",
        "--urdf",
        "models/two_link.urdf",
        "--mjcf",
        "models/two_link.xml",
        "--q",
        "0.3,-0.7",
        "--qd",
        "1.1,-0.4",
    ]));
    assert!(v["max_abs_diff"].as_f64().unwrap() <= 1e-9);
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("s.json"),
        r#"[{"q": [0.3, -0.7], "qd": [1.1, -0.4]}]"#,
    )
    .unwrap();
    let xml = crate::common::root("models/two_link.xml");
    let r = run_in(
        dir.path(),
        &[
            "model",
            "--nominal",
            xml.to_str().unwrap(),
            "--states",
            "s.json",
        ],
    );
    let v = json(&r);
    assert_eq!(v.as_array().unwrap().len(), 1);
    assert_eq!(v[0]["H"].as_array().unwrap().len(), 2);
}

/// A nominal MJCF whose visual mesh is missing loads, and the output says what was left out.
#[test]
fn missing_visual_mesh_is_a_notice() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(crate::common::root("models/two_link.xml"))
        .unwrap()
        .replace("<asset>", "<asset>\n    <mesh name=\"shell\" file=\"meshes/shell.stl\"/>")
        .replace(
            "<joint name=\"joint2\"",
            "<geom type=\"mesh\" mesh=\"shell\" contype=\"0\" conaffinity=\"0\"/>\n<joint name=\"joint2\"",
        );
    assert!(text.contains("shell.stl") && text.contains("mesh=\"shell\""));
    std::fs::write(dir.path().join("arm.xml"), text).unwrap();
    let v = json(&run_in(
        dir.path(),
        &[
            "model",
            "--nominal",
            "arm.xml",
            "--q",
            "0.3,-0.7",
            "--qd",
            "1.1,-0.4",
        ],
    ));
    let n = v["notices"][0].as_str().unwrap();
    assert!(n.contains("shell.stl") && n.contains("1 geom(s)"), "{n}");
    let plain = json(&run(&[
        "model",
        "--nominal",
        "models/two_link.xml",
        "--q",
        "0.3,-0.7",
        "--qd",
        "1.1,-0.4",
    ]));
    assert_eq!(v["H"], plain["H"]);
    assert_eq!(v["bias"], plain["bias"]);
}

#[test]
fn a_state_whose_dynamics_overflow_is_an_error_not_nulls() {
    // qd = 1e200: C is finite (about 1e198) but the bias C qd overflows to infinity.
    let r = run(&[
        "model",
        "--nominal",
        "models/two_link.urdf",
        "--q",
        "0.3,0.5",
        "--qd",
        "1e200,0",
    ]);
    assert_clean_failure(&r, "not finite");
    assert!(r.stdout.is_empty(), "{}", r.stdout);
}

#[test]
fn a_xacro_plant_is_refused_like_a_xacro_nominal() {
    let tmp = tempfile::tempdir().unwrap();
    let f = tmp.path().join("arm.urdf.xacro");
    std::fs::write(&f, TWO_LINK).unwrap();
    let r = run(&[
        "model",
        "--nominal",
        "models/two_link.urdf",
        "--q",
        "0.3,0.5",
        "--qd",
        "0,0",
        "--plant",
        &f.display().to_string(),
    ]);
    assert_clean_failure(&r, "xacro");
}

#[test]
fn real_arms_joints_flag_keeps_the_armature_and_damping_breakdown() {
    // A 7-DOF arm with a gripper: --joints controls the arm, the fingers are held. The
    // breakdown (armature, damping, gravity per controlled joint) is there all the same.
    let r = run(&[
        "model",
        "--nominal",
        "models/arm7.urdf",
        "--plant",
        "tests/models/arm7_gripper.xml",
        "--joints",
        "joint1,joint2,joint3,joint4,joint5,joint6,joint7",
        "--q",
        "0,0.5,0,-1.2,0,0.8,0",
        "--qd",
        "0.1,0,0,0,0,0,0",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    let b = &v["breakdown"];
    assert!(b.is_object(), "no breakdown: {}", r.stdout);
    let damping = b["damping"]["plant"].as_array().unwrap();
    assert_eq!(damping.len(), 7);
    assert_eq!(damping[0].as_f64(), Some(0.8));
    assert_eq!(b["armature"]["plant"][6].as_f64(), Some(0.01));
    let sources = v["difference_sources"].as_array().unwrap();
    assert!(
        sources[0].as_str().unwrap().starts_with("armature"),
        "{sources:?}"
    );
    assert!(
        sources.iter().any(|s| s
            .as_str()
            .unwrap()
            .contains("not compared on a reduced arm")),
        "{sources:?}"
    );
}
