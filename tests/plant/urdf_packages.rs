//! URDF files as ROS users have them, loaded as the MuJoCo plant: `package://` mesh URIs
//! resolved through `--package-path` or `ROS_PACKAGE_PATH`, and meshes that cannot be found
//! dropped with a notice while the dynamics (from the links' inertials) stay exact.

use std::path::Path;

use crate::common::{assert_clean_failure, root, Run};

/// A binary STL tetrahedron (MuJoCo reads binary STL only); `broken` truncates it.
fn stl(broken: bool) -> Vec<u8> {
    let v = [
        [0.0f32, 0.0, 0.0],
        [0.05, 0.0, 0.0],
        [0.0, 0.05, 0.0],
        [0.0, 0.0, 0.05],
    ];
    let faces = [[0usize, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
    let mut b = vec![0u8; 80];
    b.extend_from_slice(&(faces.len() as u32).to_le_bytes());
    for f in faces {
        b.extend_from_slice(&[0u8; 12]);
        for &i in &f {
            for c in v[i] {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        b.extend_from_slice(&[0u8; 2]);
    }
    if broken {
        b.truncate(100);
    }
    b
}

/// The paper arm's URDF with a collision mesh from one package and a visual mesh from a
/// package nobody has, in `dir/urdf/arm.urdf`; the package under `dir/ws/src`.
fn write_arm(dir: &Path, broken_mesh: bool) {
    let meshes = dir.join("ws/src/cobot_test_description/meshes");
    std::fs::create_dir_all(&meshes).unwrap();
    std::fs::write(meshes.join("link2.stl"), stl(broken_mesh)).unwrap();
    let text = std::fs::read_to_string(root("models/two_link.urdf")).unwrap();
    let at = text.find("<link name=\"link2\">").unwrap() + "<link name=\"link2\">".len();
    let geoms = r#"
    <collision><geometry><mesh filename="package://cobot_test_description/meshes/link2.stl"/></geometry></collision>
    <visual><geometry><mesh filename="package://somebody_elses_description/meshes/link2.dae"/></geometry></visual>"#;
    let text = format!("{}{geoms}{}", &text[..at], &text[at..]);
    std::fs::create_dir_all(dir.join("urdf")).unwrap();
    std::fs::write(dir.join("urdf/arm.urdf"), text).unwrap();
}

fn model(dir: &Path, extra: &[&str], ros_package_path: Option<&Path>) -> Run {
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_cobot-track"));
    cmd.args([
        "model",
        "--urdf",
        "urdf/arm.urdf",
        "--q",
        "0.3,-0.7",
        "--qd",
        "1.1,-0.4",
    ])
    .arg("--mujoco")
    .args(extra)
    .current_dir(dir)
    .env_remove("ROS_PACKAGE_PATH");
    if let Some(p) = ros_package_path {
        cmd.env("ROS_PACKAGE_PATH", p);
    }
    let out = cmd.output().unwrap();
    Run {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

fn max_diff(r: &Run) -> f64 {
    let v: serde_json::Value = serde_json::from_str(&r.stdout).expect("JSON on stdout");
    v["max_abs_diff"].as_f64().unwrap()
}

#[test]
fn unresolvable_meshes_are_dropped_with_a_notice_and_the_dynamics_stay_exact() {
    let tmp = tempfile::tempdir().unwrap();
    write_arm(tmp.path(), false);
    let r = model(tmp.path(), &[], None);
    assert_eq!(r.code, 0, "{}", r.stderr);
    // One line for both, naming them, suggesting the flag as none was given.
    let notes: Vec<&str> = r
        .stderr
        .lines()
        .filter(|l| l.contains("mesh(es)"))
        .collect();
    assert_eq!(notes.len(), 1, "{}", r.stderr);
    assert!(notes[0].starts_with("note: "), "{}", r.stderr);
    assert!(
        notes[0].contains("package://cobot_test_description"),
        "{}",
        r.stderr
    );
    assert!(notes[0].contains("give --package-path"), "{}", r.stderr);
    assert!(
        r.stderr.contains("somebody_elses_description"),
        "{}",
        r.stderr
    );
    assert!(notes[0].contains("2 mesh(es) not found"), "{}", r.stderr);
    assert!(max_diff(&r) <= 1e-9);
}

#[test]
fn package_meshes_resolve_through_the_flag_and_the_environment() {
    let tmp = tempfile::tempdir().unwrap();
    write_arm(tmp.path(), false);
    let ws = tmp.path().join("ws/src");
    for r in [
        model(tmp.path(), &["--package-path", "ws/src"], None),
        model(tmp.path(), &[], Some(&ws)),
    ] {
        assert_eq!(r.code, 0, "{}", r.stderr);
        // Only the mesh nobody has is dropped.
        assert!(!r.stderr.contains("cobot_test_description"), "{}", r.stderr);
        assert!(r.stderr.contains("1 mesh(es) not found"), "{}", r.stderr);
        // A folder was given: it is named, and the flag is not suggested.
        assert!(
            r.stderr.contains("package folders searched: "),
            "{}",
            r.stderr
        );
        assert!(r.stderr.contains("ws/src"), "{}", r.stderr);
        assert!(!r.stderr.contains("give --package-path"), "{}", r.stderr);
        assert!(max_diff(&r) <= 1e-9);
    }
    // The resolved mesh is really loaded: a broken one makes MuJoCo fail, naming it.
    let tmp = tempfile::tempdir().unwrap();
    write_arm(tmp.path(), true);
    let r = model(tmp.path(), &["--package-path", "ws/src"], None);
    assert_ne!(r.code, 0);
    let last = r.stderr.lines().last().unwrap_or_default();
    assert!(
        last.starts_with("error: ") && last.contains("link2.stl"),
        "{}",
        r.stderr
    );
    assert!(!r.stderr.contains("panicked"));
    // ...and without the package folder it is dropped instead.
    assert_eq!(model(tmp.path(), &[], None).code, 0);
}

#[test]
fn a_xacro_plant_gets_one_line_saying_what_to_do() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(tmp.path().join("urdf")).unwrap();
    std::fs::write(
        tmp.path().join("urdf/arm.urdf"),
        r#"<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro"><xacro:include filename="x.xacro"/></robot>"#,
    )
    .unwrap();
    let r = model(tmp.path(), &[], None);
    assert_clean_failure(&r, "xacro");
}
