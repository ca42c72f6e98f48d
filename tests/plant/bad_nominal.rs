//! Bad nominal model files, through `cobot-track model --nominal` and a scenario's
//! `[nominal] model`: each fails with one clear line and a non-zero exit.

use crate::common::{assert_clean_failure, root, run_in};

const ARM: &str = r#"<mujoco model="arm">
  <worldbody>
    <body name="link1" pos="0 0 0.1">
      JOINT1
      <inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      <body name="link2" pos="0.2 0 0">
        <joint name="j2" axis="0 1 0"/>
        <inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"#;

/// Writes `files` into a fresh folder and runs `model --nominal FILE` there.
fn model_fails(files: &[(&str, &str)], file: &str, needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    for (name, text) in files {
        std::fs::write(dir.path().join(name), text).unwrap();
    }
    let r = run_in(
        dir.path(),
        &["model", "--nominal", file, "--q", "0,0", "--qd", "0,0"],
    );
    for n in needles {
        assert_clean_failure(&r, n);
    }
    assert_eq!(r.stderr.lines().count(), 1, "one line: {}", r.stderr);
    assert!(r.stdout.is_empty());
}

#[test]
fn ball_joint() {
    let t = ARM.replace("JOINT1", r#"<joint name="j1" type="ball"/>"#);
    model_fails(
        &[("arm.xml", &t)],
        "arm.xml",
        &["body 'link1'", "'j1'", "ball", "hinge and slide"],
    );
}

#[test]
fn free_joint() {
    let t = ARM.replace("JOINT1", r#"<freejoint name="float"/>"#);
    model_fails(&[("arm.xml", &t)], "arm.xml", &["body 'link1'", "free"]);
}

#[test]
fn body_with_two_joints() {
    let t = ARM.replace(
        "JOINT1",
        r#"<joint name="j1a" axis="0 0 1"/><joint name="j1b" axis="0 1 0"/>"#,
    );
    model_fails(
        &[("arm.xml", &t)],
        "arm.xml",
        &["body 'link1' has 2 joints", "j1a, j1b"],
    );
}

#[test]
fn neither_format() {
    let t = ARM.replace("JOINT1", r#"<joint name="j1"/>"#);
    model_fails(
        &[("arm.stl", &t)],
        "arm.stl",
        &["arm.stl", "'.stl'", "MJCF (.xml) or a URDF (.urdf)"],
    );
    model_fails(&[("arm", &t)], "arm", &["no extension", "MJCF (.xml)"]);
}

#[test]
fn missing_file() {
    model_fails(&[], "gone.xml", &["cannot read gone.xml"]);
}

#[test]
fn xacro_keeps_its_hint() {
    model_fails(
        &[("arm.xacro", "<robot/>")],
        "arm.xacro",
        &["expand it to a URDF first"],
    );
}

#[test]
fn mesh_inertia_with_the_mesh_missing() {
    let t = ARM
        .replace(
            "<worldbody>",
            r#"<asset><mesh name="shell" file="shell.stl"/></asset><worldbody>"#,
        )
        .replace(
            "JOINT1",
            r#"<joint name="j1"/><geom type="mesh" mesh="shell"/>"#,
        )
        .replacen(
            r#"<inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>"#,
            "",
            1,
        );
    model_fails(
        &[("arm.xml", &t)],
        "arm.xml",
        &[
            "body 'link1'",
            "mesh 'shell'",
            "shell.stl",
            "missing",
            "<inertial>",
        ],
    );
}

/// In a scenario the message names the key.
#[test]
fn scenario_with_a_ball_joint_nominal() {
    let dir = tempfile::tempdir().unwrap();
    let t = ARM.replace("JOINT1", r#"<joint name="j1" type="ball"/>"#);
    std::fs::write(dir.path().join("arm.xml"), t).unwrap();
    let scenario = std::fs::read_to_string(root("scenarios/paper_sine.toml")).unwrap();
    let plant = root("models/two_link.xml");
    let gains = root("scenarios/paper_gains.toml");
    let mut out = String::new();
    for line in scenario.lines() {
        let key = line.split('=').next().unwrap_or("").trim();
        let l = match key {
            "urdf" | "model" if line.contains(".urdf") => "model = \"arm.xml\"".to_string(),
            "model" => format!("model = {:?}", plant.display().to_string()),
            "gains" => format!("gains = {:?}", gains.display().to_string()),
            _ => line.to_string(),
        };
        out.push_str(&l);
        out.push('\n');
    }
    std::fs::write(dir.path().join("s.toml"), out).unwrap();
    let r = run_in(dir.path(), &["run", "s.toml", "--out", "res"]);
    assert_clean_failure(&r, "body 'link1'");
    assert!(!dir.path().join("res").exists());
}
