//! Data safety, class 13: messages.

use super::harness::*;

pub fn cases() -> Vec<Case> {
    let kappa = {
        let b = base();
        // The second [[controllers]] table's kappa.
        let i = b.find("kappa = 0.5").unwrap();
        format!(
            "{}kappa = \"big\"{}",
            &b[..i],
            &b[i + "kappa = 0.5".len()..]
        )
    };
    let second_body = edit(
        "[[plant.perturbation.joints]]",
        "[[plant.perturbation.bodies]]\nbody = \"link1\"\nmass_scale = \"heavy\"\n[[plant.perturbation.joints]]",
    );
    let long_line = edit(
        "duration = 1.0",
        &format!("duration = \"{}\"", "x".repeat(400 * 1024)),
    );
    let long_key = edit(
        "duration = 1.0",
        &format!("duration = 1.0\n{} = 1", "k".repeat(400 * 1024)),
    );
    let digits = edit(
        "steady_state_window = 0.5",
        &format!("steady_state_window = 1{}.0", "0".repeat(308)),
    );
    let mjcf = repo_text("models/two_link.xml");
    let geom_line = mjcf
        .lines()
        .position(|l| l.contains("<geom name=\"link1\""))
        .unwrap()
        + 1;
    let bad_attr = rep(
        &mjcf,
        "<geom name=\"link1\" type=\"capsule\"",
        "<geom name=\"link1\" bogusattribute_with_a_long_name=\"1\" type=\"capsule\"",
    );
    let torque = r#"name = "jt"
duration = 0.5
[nominal]
urdf = "two_link.urdf"
[plant]
model = "two_link.xml"
[reference]
type = "step"
amplitude = [10.0, 0.0]
[[controllers]]
name = "PD"
type = "pd"
kp = [1e308, 10.0]
kd = [5.0, 5.0]
"#;
    let long_out = "o".repeat(250);
    let long_q = "a".repeat(100 * 1024);
    vec![
        Case::new(
            "type error in the 2nd [[controllers]] names kappa and the table",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", kappa.as_bytes()))
        .fails(&[&["kappa"], &["controllers[1]", "controllers #2", "2nd"]]),
        Case::new(
            "type error in the 2nd [[plant.perturbation.bodies]] names the key and the table",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", second_body.as_bytes()))
        .fails(&[&["mass_scale"], &["bodies[1]", "bodies #2", "2nd"]]),
        Case::new(
            "a 400 KB source line is not echoed whole",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", long_line.as_bytes()))
        .fails_short(&[&["duration"]]),
        Case::new(
            "a 400 KB key is not echoed whole",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", long_key.as_bytes()))
        .fails_short(&[&["unknown"]]),
        Case::new(
            "a 309-digit number is not echoed whole",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", digits.as_bytes()))
        .fails_short(&[&["steady_state_window"]]),
        Case::new("a 100 KB command-line value is not echoed whole", &[])
            .in_project()
            .args_from(move |_| {
                strings(&[
                    "model",
                    "--urdf",
                    "two_link.urdf",
                    "--q",
                    &long_q,
                    "--qd",
                    "0,0",
                ])
            })
            .fails_short(&[&["--q"]]),
        Case::new(
            "MuJoCo's load error is read in full",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .file("arm.xml", bad_attr)
        .prep(|d| {
            put(
                d,
                "s.toml",
                edit("model = \"two_link.xml\"", "model = \"arm.xml\"").as_bytes(),
            )
        })
        .fails_with(vec![
            vec!["bogusattribute_with_a_long_name".to_string()],
            vec![format!("line {geom_line}")],
        ]),
        Case::new("no arguments", &[]).fails(&[&["command"]]),
        Case::new(
            "--out through a regular file",
            &["run", "s.toml", "--out", "f.txt/res"],
        )
        .in_project()
        .file("f.txt", "mine\n")
        .fails(&[
            &["f.txt"],
            &["not a folder", "not a directory", "is a file"],
        ]),
        Case::new("a long but valid --out name", &[])
            .in_project()
            .args_from({
                let o = long_out.clone();
                move |_| strings(&["run", "s.toml", "--out", &o])
            })
            .succeeds()
            .outputs(&[&long_out]),
        Case::new(
            "joints are numbered from 1 in a divergence reason",
            &["run", "jt.toml", "--out", "res"],
        )
        .in_project()
        .file("jt.toml", torque)
        .check(|d, _| {
            let m = metrics(d, "res")?;
            let why = m["controllers"]["PD"]["diverged"]["reason"]
                .as_str()
                .ok_or("PD did not diverge")?
                .to_string();
            if why.contains("joint 1") && !why.contains("joint 0") {
                Ok(())
            } else {
                Err(format!("reason: {why}"))
            }
        })
        .outputs(&["res"]),
    ]
}

#[test]
fn class13_messages() {
    super::class(13);
}
