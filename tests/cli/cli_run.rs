//! `cobot-track run`: the files it writes, determinism, divergence, and clean failures on
//! bad scenarios.

use std::path::Path;

use crate::common::{assert_clean_failure, root, run, run_in};

fn paper(name: &str) -> String {
    root(&format!("scenarios/{name}"))
        .to_string_lossy()
        .into_owned()
}

#[test]
fn paper_scenarios_write_every_output_from_any_working_directory() {
    for sc in ["paper_sine.toml", "paper_step.toml"] {
        let cwd = tempfile::tempdir().unwrap();
        let r = run_in(cwd.path(), &["run", &paper(sc), "--out", "res"]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        let out = cwd.path().join("res");
        for f in [
            "metrics.json",
            "PD.csv",
            "PDR.csv",
            "CT.csv",
            "scenario.resolved.toml",
            "inventory.json",
        ] {
            assert!(out.join(f).is_file(), "{sc}: missing {f}");
        }
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap())
                .unwrap();
        for c in ["PD", "PDR", "CT"] {
            let joints = m["controllers"][c]["joints"].as_array().unwrap();
            assert_eq!(joints.len(), 2);
            for key in [
                "rmse_deg",
                "max_abs_deg",
                "ss_mean_abs_deg",
                "ss_max_abs_deg",
                "settling_time_s",
                "overshoot_pct",
                "effort",
                "peak_torque",
            ] {
                assert!(joints[0].get(key).is_some(), "{sc} {c}: no {key}");
            }
            assert!(m["controllers"][c]["diverged"].is_null());
        }
        let csv = std::fs::read_to_string(out.join("PDR.csv")).unwrap();
        let header = csv.lines().next().unwrap();
        assert!(
            header.starts_with("t_s,q1_rad,q2_rad,qd1_rad_per_s"),
            "{header}"
        );
        assert!(header.ends_with("tau1_N_m,tau2_N_m,V_J"), "{header}");
        assert!(csv.lines().count() > 1000);
        let resolved = std::fs::read_to_string(out.join("scenario.resolved.toml")).unwrap();
        for key in [
            "timestep = 0.001",
            "integrator = \"rk4\"",
            "control_period = 0.001",
            "seed = 1",
            "mujoco_version = \"3.17.0\"",
            "crate_version",
        ] {
            assert!(
                resolved.contains(key),
                "{sc}: resolved scenario lacks {key}:\n{resolved}"
            );
        }
        // The comparison table names every controller.
        for c in ["PD ", "PDR ", "CT "] {
            assert!(r.stdout.contains(c), "{}", r.stdout);
        }
    }
}

const NOISY: &str = include_str!("../scenarios/two_link_noisy.toml");

fn write_scenario(dir: &Path, text: &str) -> String {
    let models = root("models").to_string_lossy().into_owned();
    let p = dir.join("s.toml");
    std::fs::write(&p, text.replace("MODELS", &models)).unwrap();
    p.to_string_lossy().into_owned()
}

#[test]
fn same_scenario_and_seed_give_byte_identical_csvs() {
    let dir = tempfile::tempdir().unwrap();
    let sc = write_scenario(dir.path(), NOISY);
    let a = run_in(dir.path(), &["run", &sc, "--out", "a"]);
    let b = run_in(dir.path(), &["run", &sc, "--out", "b"]);
    assert_eq!((a.code, b.code), (0, 0), "{} {}", a.stderr, b.stderr);
    for f in ["PDR.csv", "CT.csv", "metrics.json"] {
        let x = std::fs::read(dir.path().join("a").join(f)).unwrap();
        let y = std::fs::read(dir.path().join("b").join(f)).unwrap();
        assert!(x == y, "{f} differs between two runs");
    }
    // Another seed gives another realisation.
    let sc2 = write_scenario(dir.path(), &NOISY.replace("seed = 42", "seed = 43"));
    let c = run_in(dir.path(), &["run", &sc2, "--out", "c"]);
    assert_eq!(c.code, 0);
    assert_ne!(
        std::fs::read(dir.path().join("a/PDR.csv")).unwrap(),
        std::fs::read(dir.path().join("c/PDR.csv")).unwrap()
    );
}

#[test]
fn a_diverging_controller_is_recorded_and_the_others_still_run() {
    let dir = tempfile::tempdir().unwrap();
    let text = NOISY.replace(
        "[[controllers]]\nname = \"PDR\"",
        "[[controllers]]\nname = \"WILD\"\ntype = \"pd\"\nkp = [1e9, 1e9]\nkd = [1e7, 1e7]\n[[controllers]]\nname = \"PDR\"",
    );
    let sc = write_scenario(dir.path(), &text);
    let r = run_in(dir.path(), &["run", &sc, "--out", "res"]);
    assert_ne!(r.code, 0);
    assert!(r.stderr.contains("diverged: WILD"), "{}", r.stderr);
    assert!(
        r.stdout.contains("WILD         DIVERGED at t ="),
        "{}",
        r.stdout
    );
    let m: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("res/metrics.json")).unwrap(),
    )
    .unwrap();
    let t = m["controllers"]["WILD"]["diverged"]["time"]
        .as_f64()
        .unwrap();
    assert!(t < 1.5);
    assert!(m["controllers"]["PDR"]["diverged"].is_null());
    assert_eq!(m["controllers"]["CT"]["steps"].as_u64().unwrap(), 750);
}

/// Each case: a replacement in the valid scenario and what the message must name.
fn bad(from: &str, to: &str, needle: &str) {
    assert!(NOISY.contains(from), "test case does not apply: {from}");
    let dir = tempfile::tempdir().unwrap();
    let sc = write_scenario(dir.path(), &NOISY.replacen(from, to, 1));
    let r = run_in(dir.path(), &["run", &sc, "--out", "res"]);
    assert_clean_failure(&r, needle);
    assert!(
        !dir.path().join("res").exists(),
        "no output folder after a failure"
    );
    let stray: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(stray.len(), 1, "only the scenario file remains: {stray:?}");
}

#[test]
fn unknown_key() {
    bad("seed = 42", "seed = 42\nsed = 1", "unknown field `sed`");
}

#[test]
fn wrong_type() {
    bad("duration = 1.5", "duration = \"long\"", "duration");
}

#[test]
fn missing_model_file() {
    bad("two_link.xml", "no_such.xml", "no_such.xml");
}

#[test]
fn negative_and_zero_duration() {
    bad("duration = 1.5", "duration = -1.0", "duration = -1");
    bad("duration = 1.5", "duration = 0.0", "duration = 0");
}

#[test]
fn control_period_not_a_multiple_of_the_timestep() {
    bad(
        "control_period = 0.002",
        "control_period = 0.0025",
        "plant.control_period = 0.0025",
    );
}

#[test]
fn nan_and_negative_gains() {
    bad(
        "kp = [50.0, 20.0]",
        "kp = [nan, 20.0]",
        "controllers[0] (PDR).kp, joint 1 = NaN",
    );
    bad(
        "kd = [10.0, 4.0]",
        "kd = [10.0, -4.0]",
        "controllers[0] (PDR).kd, joint 2 = -4",
    );
    bad("kappa = 0.5", "kappa = 0.0", "kappa = 0");
}

#[test]
fn vector_lengths_that_do_not_match_the_arm() {
    bad(
        "kp = [50.0, 20.0]",
        "kp = [50.0, 20.0, 1.0]",
        "controllers[0] (PDR).kp has 3 entries but the arm has 2",
    );
    bad(
        "amplitude = [0.3, 0.2]",
        "amplitude = [0.3]",
        "reference.amplitude has 1 entries",
    );
    bad(
        "q_std = [0.001, 0.001]",
        "q_std = [0.001]",
        "sensor_noise.q_std has 1 entries",
    );
}

#[test]
fn unknown_joint_and_body_names() {
    bad("joint = \"joint1\"", "joint = \"elbow\"", "'elbow'");
}

#[test]
fn malformed_toml_and_missing_scenario() {
    bad("[reference]", "[reference", "s.toml");
    let dir = tempfile::tempdir().unwrap();
    let r = run_in(dir.path(), &["run", "nope.toml", "--out", "res"]);
    assert_clean_failure(&r, "cannot read nope.toml");
}

#[test]
fn non_empty_output_folder_is_refused_unless_forced() {
    let dir = tempfile::tempdir().unwrap();
    let sc = write_scenario(dir.path(), NOISY);
    // A folder of the user's own files is never replaced, not even with --force.
    std::fs::create_dir(dir.path().join("res")).unwrap();
    std::fs::write(dir.path().join("res/keep.txt"), "old").unwrap();
    for force in [false, true] {
        let mut args = vec!["run", sc.as_str(), "--out", "res"];
        if force {
            args.push("--force");
        }
        let r = run_in(dir.path(), &args);
        assert_clean_failure(&r, "not written by cobot-track");
        assert_eq!(
            std::fs::read_to_string(dir.path().join("res/keep.txt")).unwrap(),
            "old"
        );
    }
    // A folder an earlier run wrote is refused without --force and replaced with it.
    let r = run_in(dir.path(), &["run", &sc, "--out", "ours"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let r = run_in(dir.path(), &["run", &sc, "--out", "ours"]);
    assert_clean_failure(&r, "--force");
    let r = run_in(dir.path(), &["run", &sc, "--out", "ours", "--force"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(dir.path().join("ours/metrics.json").exists());
}

#[test]
fn the_resolved_scenario_reruns_to_the_same_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let r = run_in(
        dir.path(),
        &[
            "run",
            &root("scenarios/ci/ci_step.toml").to_string_lossy(),
            "--out",
            "a",
        ],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let r = run_in(
        dir.path(),
        &["run", "a/scenario.resolved.toml", "--out", "b"],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    for f in ["metrics.json", "PDRF.csv", "CT.csv"] {
        assert!(
            std::fs::read(dir.path().join("a").join(f)).unwrap()
                == std::fs::read(dir.path().join("b").join(f)).unwrap(),
            "{f} differs"
        );
    }
}

#[test]
fn an_unknown_payload_costs_every_controller_on_the_6_dof_arm() {
    // cobot_payload is cobot_sine plus a 3 kg payload the controllers do not know.
    let tmp = tempfile::tempdir().unwrap();
    let mut ss = Vec::new();
    for name in ["cobot_sine", "cobot_payload"] {
        let out = tmp.path().join(name);
        let r = run(&[
            "run",
            &root(&format!("scenarios/{name}.toml"))
                .display()
                .to_string(),
            "--out",
            &out.display().to_string(),
        ]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap())
                .unwrap();
        let per: Vec<Vec<f64>> = ["PD", "PDR", "CT"]
            .iter()
            .map(|c| {
                let j = m["controllers"][c]["joints"].as_array().unwrap();
                assert_eq!(j.len(), 6);
                j.iter()
                    .map(|x| x["ss_max_abs_deg"].as_f64().unwrap())
                    .collect()
            })
            .collect();
        ss.push(per);
        if name == "cobot_payload" {
            let inv = std::fs::read_to_string(out.join("inventory.json")).unwrap();
            assert!(inv.contains("link6.mass"), "{inv}");
        }
    }
    // The shoulder and elbow carry the payload's weight: every controller's steady-state error
    // there grows, by more than a degree.
    for c in 0..3 {
        for j in [1, 2] {
            assert!(
                ss[1][c][j] > ss[0][c][j] + 1.0,
                "controller {c} joint {}: {:?}",
                j + 1,
                ss
            );
        }
    }
}

#[cfg(unix)]
#[test]
fn a_symlinked_scenario_resolves_paths_beside_the_file_it_points_to() {
    // A link in a folder whose ../models holds a decoy arm: the run must use the models
    // beside the real scenario, not the decoy.
    let tmp = tempfile::tempdir().unwrap();
    let real = tmp.path().join("project/scenarios");
    std::fs::create_dir_all(&real).unwrap();
    std::fs::create_dir_all(tmp.path().join("project/models")).unwrap();
    for f in ["two_link.urdf", "two_link.xml"] {
        std::fs::copy(
            root(&format!("models/{f}")),
            tmp.path().join("project/models").join(f),
        )
        .unwrap();
    }
    let text = std::fs::read_to_string(root("scenarios/paper_sine.toml"))
        .unwrap()
        .replace("duration = 10.0", "duration = 1.0")
        .replace("steady_state_window = 2.0", "steady_state_window = 0.5");
    std::fs::write(real.join("sine.toml"), &text).unwrap();
    std::fs::copy(
        root("scenarios/paper_gains.toml"),
        real.join("paper_gains.toml"),
    )
    .unwrap();
    let decoy = tmp.path().join("elsewhere/models");
    std::fs::create_dir_all(&decoy).unwrap();
    std::fs::write(decoy.join("two_link.xml"), "<mujoco><worldbody/></mujoco>").unwrap();
    std::fs::write(decoy.join("two_link.urdf"), "<robot name='decoy'/>").unwrap();
    let links = tmp.path().join("elsewhere/s");
    std::fs::create_dir_all(&links).unwrap();
    std::os::unix::fs::symlink(real.join("sine.toml"), links.join("link.toml")).unwrap();
    let out = tmp.path().join("res");
    let r = run_in(
        tmp.path(),
        &[
            "run",
            "elsewhere/s/link.toml",
            "--out",
            &out.display().to_string(),
        ],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let resolved = std::fs::read_to_string(out.join("scenario.resolved.toml")).unwrap();
    assert!(
        resolved.contains("project/scenarios/../models/two_link.xml"),
        "{resolved}"
    );
    assert!(!resolved.contains("elsewhere"), "{resolved}");
}

/// The scenario the README shows under "A scenario" runs as printed (its model paths taken
/// relative to the bundled scenarios folder, where the README's reader would save it).
#[test]
fn the_readme_scenario_runs() {
    let readme = std::fs::read_to_string(root("README.md")).unwrap();
    let section = readme
        .split("## A scenario")
        .nth(1)
        .expect("the README has a section 'A scenario'");
    let toml = section
        .split("```toml\n")
        .nth(1)
        .and_then(|s| s.split("```").next())
        .expect("with a TOML block");
    let models = root("models");
    let text = toml.replace("\"../models/", &format!("\"{}/", models.display()));
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("readme.toml");
    std::fs::write(&file, text).unwrap();
    let r = run_in(dir.path(), &["run", file.to_str().unwrap(), "--out", "res"]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    let metrics = std::fs::read_to_string(dir.path().join("res/metrics.json")).unwrap();
    assert!(metrics.contains("\"PDR\""), "{metrics}");
}

/// The file patterns the README's list of what `run` writes names (NAME a controller, J a
/// joint).
fn readme_run_outputs() -> Vec<String> {
    let readme = std::fs::read_to_string(root("README.md")).unwrap();
    let start = readme
        .find("What `cobot-track run SCENARIO --out DIR` writes")
        .expect("the README lists what run writes");
    let mut out = Vec::new();
    let list = readme[start..].find("\n- ").expect("a list follows") + start + 1;
    for line in readme[list..].lines() {
        if line.trim().is_empty() {
            break;
        }
        if let Some(item) = line.strip_prefix("- ") {
            let names = item.split(": ").next().unwrap();
            out.extend(names.split('`').skip(1).step_by(2).map(String::from));
        }
    }
    out
}

#[test]
fn the_readme_lists_every_file_run_writes_real_arms() {
    let listed = readme_run_outputs();
    assert!(listed.len() >= 10, "{listed:?}");
    let cwd = tempfile::tempdir().unwrap();
    let r = run_in(
        cwd.path(),
        &["run", &paper("paper_sine.toml"), "--out", "res"],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let out = cwd.path().join("res");
    let mut files = Vec::new();
    for dir in [out.clone(), out.join("figures")] {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_file() {
                files.push(p.strip_prefix(&out).unwrap().display().to_string());
            }
        }
    }
    // The file names with controller names and joint numbers replaced by NAME and J.
    let pattern = |f: &str| -> String {
        let f = ["PDRF", "PDR", "PD", "CT"]
            .iter()
            .fold(f.to_string(), |f, c| {
                f.replace(&format!("{c}.csv"), "NAME.csv")
            });
        f.replace("joint1", "jointJ").replace("joint2", "jointJ")
    };
    for f in &files {
        assert!(
            listed.contains(&pattern(f)),
            "run wrote {f}, which the README does not list"
        );
    }
    // Everything the README lists for a tracking run was written (step plots are for steps).
    for l in listed.iter().filter(|l| !l.contains("step_joint")) {
        assert!(
            files.iter().any(|f| pattern(f) == *l),
            "the README lists {l}, which run did not write"
        );
    }
}

/// The bundled 7-DOF arm without the nominal armature, tracked for 0.2 s by a PD whose gains
/// come from a bandwidth rule (`floor`: the rule's `inertia_floor`, or none).
fn arm7_rule(floor: &str) -> String {
    let t = std::fs::read_to_string(root("scenarios/arm7_learn.toml")).unwrap();
    let t = t
        .replace("../models/", &format!("{}/", root("models").display()))
        .replacen("duration = 3.0 ", "duration = 0.2 ", 1);
    let nominal_armature = t.find("\narmature = [").unwrap();
    let end = nominal_armature + 1 + t[nominal_armature + 1..].find('\n').unwrap();
    let t = format!("{}{}", &t[..nominal_armature], &t[end..]);
    let controllers = t.find("[[controllers]]").unwrap();
    format!(
        "{}[[controllers]]\nname = \"PD\"\ntype = \"pd\"\ngains = {{ bandwidth = 10.0, damping_ratio = 1.0{floor} }}\n",
        &t[..controllers]
    )
}

#[test]
fn real_arms_a_gain_rule_warns_about_light_joints_and_floors_them() {
    let dir = tempfile::tempdir().unwrap();
    let plain = write_scenario(dir.path(), &arm7_rule(""));
    let r = run_in(dir.path(), &["run", &plain, "--out", "plain"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    // One line for the three wrist joints, on stderr and in the inventory's notices.
    let warn: Vec<&str> = r
        .stderr
        .lines()
        .filter(|l| l.starts_with("warning:"))
        .collect();
    assert_eq!(warn.len(), 1, "{}", r.stderr);
    assert!(
        warn[0].contains("3 joint(s) see less than 1 % of the largest inertia"),
        "{}",
        warn[0]
    );
    for j in ["joint5", "joint6", "joint7"] {
        assert!(warn[0].contains(j), "{}", warn[0]);
    }
    assert!(warn[0].contains("inertia_floor"), "{}", warn[0]);
    let inv: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("plain/inventory.json")).unwrap(),
    )
    .unwrap();
    let notes = inv["notices"].as_array().unwrap();
    assert!(notes
        .iter()
        .any(|n| n.as_str() == Some(&warn[0]["warning: ".len()..])));

    let floored = arm7_rule(", inertia_floor = { fraction = 0.05 }");
    std::fs::write(dir.path().join("floored.toml"), floored).unwrap();
    let r = run_in(dir.path(), &["run", "floored.toml", "--out", "floored"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stderr.contains("3 joint(s) raised to the inertia floor"),
        "{}",
        r.stderr
    );
    let kp = |dir: &str| -> Vec<f64> {
        let t = std::fs::read_to_string(Path::new(dir).join("scenario.resolved.toml")).unwrap();
        let v: toml::Value = toml::from_str(&t).unwrap();
        v["controllers"][0]["kp"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_float().unwrap())
            .collect()
    };
    let (a, b) = (
        kp(&dir.path().join("plain").display().to_string()),
        kp(&dir.path().join("floored").display().to_string()),
    );
    // The heavy joints keep their gains; the wrist gets 5 % of the largest inertia's.
    let largest = a.iter().fold(0.0f64, |m, k| m.max(*k));
    assert_eq!(a[..4], b[..4]);
    for j in 4..7 {
        assert!(a[j] < 0.01 * largest, "{a:?}");
        assert!((b[j] - 0.05 * largest).abs() < 1e-9 * largest, "{b:?}");
    }
}

#[test]
fn a_closed_stdout_or_stderr_loses_no_run_and_leaves_no_staging() {
    // `cobot-track run .. | head -1`: the reader goes away before the tool prints. The run
    // must still write its results (it printed a panic before, or aborted when stderr was
    // closed too, leaving its staging folder).
    let tmp = tempfile::tempdir().unwrap();
    for (out, close_stderr) in [("o1", false), ("o2", true)] {
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_cobot-track"))
            .args(["run", &paper("ci/ci_sine.toml"), "--out", out])
            .current_dir(tmp.path())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let err = child.stderr.take();
        let mut kept = String::new();
        if close_stderr {
            drop(err);
        } else {
            use std::io::Read;
            err.unwrap().read_to_string(&mut kept).unwrap();
        }
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(0), "{out}: {kept}");
        assert!(!kept.contains("panicked"), "{kept}");
        let d = tmp.path().join(out);
        assert!(d.join("metrics.json").is_file() && d.join(".cobot-track-output").is_file());
    }
    let left: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}
