//! `check` against the committed golden files, and the figures and reports of `run`.

use crate::common::{root, run, run_in};

#[test]
fn check_passes_on_the_committed_ci_scenarios() {
    let dir = tempfile::tempdir().unwrap();
    let junit = dir.path().join("j.xml");
    let r = run(&[
        "check",
        "scenarios/ci/ci_sine.toml",
        "scenarios/ci/ci_step.toml",
        "--baseline",
        "scenarios/ci/golden",
        "--junit",
        junit.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert!(r.stdout.contains("0 outside tolerance"), "{}", r.stdout);
    let x = std::fs::read_to_string(junit).unwrap();
    assert!(
        x.contains("failures=\"0\"") && x.contains("ci_sine.PDRF"),
        "{x}"
    );
}

#[test]
fn check_fails_and_names_the_metric_when_gains_change() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root("scenarios/ci/ci_sine.toml"))
        .unwrap()
        .replace("../../models/", &format!("{}/", root("models").display()))
        .replace(
            "\"../paper_gains.toml\"",
            &format!("\"{}\"", root("scenarios/paper_gains.toml").display()),
        );
    // PDR's Kp from 10 to 12 on both joints.
    let changed = text.replacen(
        "kp = [10.0, 10.0]\nkd = [5.0, 5.0]\ns = [5.0, 5.0]",
        "kp = [12.0, 12.0]\nkd = [5.0, 5.0]\ns = [5.0, 5.0]",
        1,
    );
    assert_ne!(changed, text, "the test must change PDR's gains");
    std::fs::write(dir.path().join("ci_sine.toml"), changed).unwrap();
    let golden = root("scenarios/ci/golden");
    let junit = dir.path().join("j.xml");
    let r = run_in(
        dir.path(),
        &[
            "check",
            "ci_sine.toml",
            "--baseline",
            golden.to_str().unwrap(),
            "--junit",
            "j.xml",
        ],
    );
    assert_eq!(r.code, 1, "{}\n{}", r.stdout, r.stderr);
    assert!(
        r.stderr.contains("ci_sine/PDR/joint1.rmse_deg"),
        "{}",
        r.stderr
    );
    assert!(r.stdout.contains("FAIL"), "{}", r.stdout);
    // Only PDR moved.
    assert!(
        !r.stderr.contains("ci_sine/PD/") && !r.stderr.contains("ci_sine/CT/"),
        "{}",
        r.stderr
    );
    let x = std::fs::read_to_string(junit).unwrap();
    assert!(x.contains("<failure"), "{x}");
}

#[test]
fn check_update_with_junit_writes_both_and_the_new_golden_file_checks() {
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("golden");
    let junit = dir.path().join("j.xml");
    let args = |update: bool| {
        let mut a = vec![
            "check".to_string(),
            "scenarios/ci/ci_step.toml".into(),
            "--baseline".into(),
            base.to_string_lossy().into_owned(),
            "--junit".into(),
            junit.to_string_lossy().into_owned(),
        ];
        if update {
            a.push("--update".into());
        }
        a
    };
    // A report into a folder that does not exist is refused before anything is written.
    let missing = dir.path().join("no/such/j.xml");
    let mut bad = args(true);
    bad[5] = missing.to_string_lossy().into_owned();
    let r = run(&bad.iter().map(String::as_str).collect::<Vec<_>>());
    crate::common::assert_clean_failure(&r, "does not exist");
    assert!(
        !base.exists(),
        "no golden file may be written before the refusal"
    );
    let r = run(&args(true).iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert!(base.join("ci_step.json").is_file());
    let x = std::fs::read_to_string(&junit).expect("--update --junit writes the JUnit file");
    assert!(
        x.contains("failures=\"0\"") && x.contains("ci_step.PDR"),
        "{x}"
    );
    // The new golden file states steps, time and Lyapunov values, and the rerun checks them.
    let g = std::fs::read_to_string(base.join("ci_step.json")).unwrap();
    assert!(g.contains("\"steps\"") && g.contains("\"lyapunov\""), "{g}");
    let r = run(&args(false).iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    let x = std::fs::read_to_string(&junit).unwrap();
    assert!(
        x.contains("classname=\"ci_step.PDR\" name=\"steps\""),
        "{x}"
    );
}

#[test]
fn check_without_a_golden_file_says_how_to_make_one() {
    let dir = tempfile::tempdir().unwrap();
    let r = run(&[
        "check",
        "scenarios/ci/ci_sine.toml",
        "--baseline",
        dir.path().to_str().unwrap(),
    ]);
    crate::common::assert_clean_failure(&r, "--update");
}

#[test]
fn run_writes_figures_and_a_self_contained_report() {
    let dir = tempfile::tempdir().unwrap();
    let r = run_in(
        dir.path(),
        &[
            "run",
            root("scenarios/ci/ci_step.toml").to_str().unwrap(),
            "--out",
            "res",
        ],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let out = dir.path().join("res");
    for f in [
        "step_joint1",
        "step_joint2",
        "panels_joint1",
        "panels_joint2",
        "lyapunov",
    ] {
        for ext in ["png", "svg"] {
            let p = out.join(format!("figures/{f}.{ext}"));
            assert!(p.is_file(), "missing {}", p.display());
        }
    }
    let png = std::fs::read(out.join("figures/step_joint1.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let svg = std::fs::read_to_string(out.join("figures/step_joint1.svg")).unwrap();
    for label in ["time [s]", "q1 [deg]", "reference", "PDRF", "PD"] {
        assert!(svg.contains(label), "the step figure lacks {label}");
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("Nominal model vs plant")
            && md.contains("![step joint1](figures/step_joint1.png)")
    );
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("data:image/png;base64,") && !html.contains("src=\"figures/"));
    assert!(
        html.contains("link2.mass [kg]"),
        "the inventory is in the report"
    );
}
