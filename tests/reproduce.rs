//! The main job end to end: `reproduce` writes the claims, the paper's figures, the report
//! and the render of the PDRF sine run.
#![cfg(feature = "mujoco")]

mod common;

use common::{assert_clean_failure, root, run, run_in};

#[test]
fn reproduce_writes_claims_figures_report_and_render() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("paper");
    let r = run(&["reproduce", "--out", out.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    let claims: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("claims.json")).unwrap()).unwrap();
    let claims = claims.as_array().unwrap();
    assert_eq!(claims.len(), 5);
    for (i, c) in claims.iter().enumerate() {
        assert_eq!(c["id"].as_u64().unwrap(), i as u64 + 1);
        assert!(c["holds"].is_boolean());
        assert!(!c["measured"].is_null(), "claim {} measured nothing", i + 1);
    }
    // Claim 1 is the learning acceptance: the cost falls below a fifth of the first.
    let m1 = &claims[0]["measured"];
    assert!(m1["last_over_first"].as_f64().unwrap() <= 0.2, "{m1}");
    assert!(std::fs::read_to_string(out.join("claims.md"))
        .unwrap()
        .contains("| 3 |"));
    for f in [
        "fig01_learning_cost",
        "fig02_step_joint1",
        "fig03_step_joint2",
        "fig04_sine_joint1",
        "fig05_sine_joint2",
        "fig09_sine_panels_joint1",
        "fig10_sine_panels_joint2",
        "gains_vs_iteration",
        "lyapunov_sine",
    ] {
        assert!(
            out.join(format!("figures/{f}.png")).is_file(),
            "missing {f}"
        );
        assert!(
            out.join(format!("figures/{f}.svg")).is_file(),
            "missing {f}"
        );
    }
    let gif = std::fs::read(out.join("render/animation.gif")).unwrap();
    assert_eq!(&gif[..6], b"GIF89a");
    assert!(out.join("render/frames/frame_00000.png").is_file());
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("The paper&#39;s claims") || html.contains("The paper's claims"));
    assert!(html.matches("data:image/png;base64,").count() >= 9);
    for sub in [
        "learn/gains.toml",
        "learn/learning.csv",
        "step/metrics.json",
        "sine/PDRF.csv",
        "sine/report.html",
    ] {
        assert!(out.join(sub).is_file(), "missing {sub}");
    }
    assert!(!dir.path().join("paper.checkpoint.json").exists());
}

#[test]
fn render_command_writes_frames_and_a_gif() {
    let dir = tempfile::tempdir().unwrap();
    let sc = root("scenarios/ci/ci_step.toml");
    let r = run_in(
        dir.path(),
        &[
            "render",
            sc.to_str().unwrap(),
            "--controller",
            "PDRF",
            "--out",
            "v",
            "--fps",
            "4",
            "--width",
            "160",
            "--height",
            "120",
        ],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("rendered 8 frames"), "{}", r.stdout);
    assert_eq!(
        &std::fs::read(dir.path().join("v/animation.gif")).unwrap()[..6],
        b"GIF89a"
    );
    let r = run_in(
        dir.path(),
        &[
            "render",
            sc.to_str().unwrap(),
            "--controller",
            "XX",
            "--out",
            "w",
        ],
    );
    assert_clean_failure(&r, "--controller XX: the scenario has PD, PDR, CT, PDRF");
    assert!(!dir.path().join("w").exists());
    let r = run_in(
        dir.path(),
        &[
            "render",
            sc.to_str().unwrap(),
            "--controller",
            "PD",
            "--out",
            "w",
            "--width",
            "5000",
        ],
    );
    assert_clean_failure(&r, "exceeds the offscreen buffer");
    assert!(!dir.path().join("w").exists());
}
