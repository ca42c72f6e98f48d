//! Monte-Carlo sweeps: identical results for any thread count and any sharding.

use crate::common::{assert_clean_failure, root, run_in};

fn short_sweep(dir: &std::path::Path) -> String {
    let text = std::fs::read_to_string(root("scenarios/paper_sweep.toml"))
        .unwrap()
        .replace("../models/", &format!("{}/", root("models").display()))
        .replace(
            "\"paper_gains.toml\"",
            &format!("\"{}\"", root("scenarios/paper_gains.toml").display()),
        )
        .replace("duration = 10.0 ", "duration = 1.0 ")
        .replace("steady_state_window = 2.0", "steady_state_window = 0.5");
    let p = dir.join("sweep.toml");
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

fn read(dir: &std::path::Path, f: &str) -> String {
    std::fs::read_to_string(dir.join(f)).unwrap()
}

#[test]
fn same_results_at_one_and_two_threads_and_across_shards() {
    let dir = tempfile::tempdir().unwrap();
    let sc = short_sweep(dir.path());
    let d = dir.path();
    for (out, threads) in [("t1", "1"), ("t2", "2")] {
        let r = run_in(
            d,
            &[
                "sweep",
                &sc,
                "--samples",
                "10",
                "--out",
                out,
                "--threads",
                threads,
            ],
        );
        assert_eq!(r.code, 0, "{}", r.stderr);
    }
    assert_eq!(
        read(&d.join("t1"), "samples.csv"),
        read(&d.join("t2"), "samples.csv")
    );
    assert_eq!(
        read(&d.join("t1"), "summary.json"),
        read(&d.join("t2"), "summary.json")
    );
    for i in 0..3 {
        let shard = format!("{i}/3");
        let r = run_in(
            d,
            &[
                "sweep",
                &sc,
                "--samples",
                "10",
                "--out",
                &format!("s{i}"),
                "--shard",
                &shard,
                "--threads",
                "2",
            ],
        );
        assert_eq!(r.code, 0, "{}", r.stderr);
    }
    // Merge in a shuffled order.
    let r = run_in(d, &["sweep-merge", "s2", "s0", "s1", "--out", "merged"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(
        read(&d.join("t1"), "samples.csv"),
        read(&d.join("merged"), "samples.csv")
    );
    assert_eq!(
        read(&d.join("t1"), "summary.json"),
        read(&d.join("merged"), "summary.json")
    );
    // Every controller on every sample, with statistics.
    let s: serde_json::Value = serde_json::from_str(&read(&d.join("t1"), "summary.json")).unwrap();
    for c in ["PD", "PDR", "PDRF", "CT"] {
        assert_eq!(s["controllers"][c]["samples"], 10, "{c}");
        for k in ["mean", "median", "p95", "max"] {
            assert!(s["controllers"][c]["ss_max_abs_deg_1"][k]
                .as_f64()
                .unwrap()
                .is_finite());
        }
    }
    assert!(d.join("t1/figures/sweep_ss_error.png").is_file());
    // Sampled plants differ from each other.
    let csv = read(&d.join("t1"), "samples.csv");
    let masses: std::collections::BTreeSet<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap())
        .collect();
    assert_eq!(masses.len(), 10);
}

#[test]
fn merging_incomplete_or_foreign_shards_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let sc = short_sweep(dir.path());
    let d = dir.path();
    for i in 0..2 {
        let r = run_in(
            d,
            &[
                "sweep",
                &sc,
                "--samples",
                "4",
                "--out",
                &format!("s{i}"),
                "--shard",
                &format!("{i}/3"),
            ],
        );
        assert_eq!(r.code, 0, "{}", r.stderr);
    }
    let r = run_in(d, &["sweep-merge", "s0", "s1", "--out", "m"]);
    assert_clean_failure(&r, "shards missing: 2/3");
    let r = run_in(d, &["sweep-merge", "s0", "s0", "--out", "m"]);
    assert_clean_failure(&r, "given twice");
    let r = run_in(
        d,
        &[
            "sweep",
            &sc,
            "--samples",
            "4",
            "--out",
            "x",
            "--shard",
            "3/3",
        ],
    );
    assert_clean_failure(&r, "--shard 3/3");
    let bad = std::fs::read_to_string(&sc).unwrap().replace(
        "target = \"body.link2.mass_scale\"",
        "target = \"body.link9.mass_scale\"",
    );
    std::fs::write(&sc, bad).unwrap();
    let r = run_in(d, &["sweep", &sc, "--samples", "4", "--out", "y"]);
    assert_clean_failure(&r, "'link9'");
}

#[test]
fn a_sweep_stopped_by_sigterm_resumes_to_the_same_result() {
    let dir = tempfile::tempdir().unwrap();
    let sc = short_sweep(dir.path());
    let d = dir.path();
    let r = run_in(
        d,
        &[
            "sweep",
            &sc,
            "--samples",
            "160",
            "--out",
            "full",
            "--threads",
            "2",
        ],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_cobot-track"))
        .args([
            "sweep",
            &sc,
            "--samples",
            "160",
            "--out",
            "cut",
            "--threads",
            "1",
        ])
        .current_dir(d)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(700));
    let st = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(130),
        "the sweep ended before the signal; stderr: {stderr}"
    );
    assert!(
        stderr.contains("checkpoint written") && !stderr.contains("panicked"),
        "{stderr}"
    );
    assert!(!d.join("cut").exists(), "no half-written output");
    assert!(d.join("cut.checkpoint.json").is_file());
    let r = run_in(
        d,
        &[
            "sweep",
            &sc,
            "--samples",
            "160",
            "--out",
            "cut",
            "--threads",
            "2",
            "--resume",
        ],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stderr.contains("resuming with"), "{}", r.stderr);
    assert_eq!(
        read(&d.join("full"), "samples.csv"),
        read(&d.join("cut"), "samples.csv")
    );
    assert_eq!(
        read(&d.join("full"), "summary.json"),
        read(&d.join("cut"), "summary.json")
    );
    assert!(!d.join("cut.checkpoint.json").exists());
}

#[test]
fn a_wildcard_target_gives_its_one_draw_to_every_body() {
    use cobot_track::config::plant::BodyPerturbation;
    use cobot_track::config::sweep::{Distribution, SweepParameter};
    use cobot_track::scenario::ScenarioConfig;
    let (mut cfg, dir) = ScenarioConfig::load(&root("scenarios/paper_sweep.toml")).unwrap();
    cfg.plant.perturbation.bodies.clear();
    let mut sweep = cfg.sweep.clone().unwrap();
    sweep.parameters.retain(|p| !p.target.starts_with("body."));
    sweep.parameters.insert(
        0,
        SweepParameter {
            target: "body.*.mass_scale".into(),
            distribution: Distribution::Uniform,
            low: Some(1.2),
            high: Some(1.6),
            mean: None,
            std: None,
            min: None,
            max: None,
        },
    );
    let (drawn, values) = cobot_track::sweep::sample_config(&cfg, &sweep, 3).unwrap();
    let scale = values[0];
    assert!((1.2..=1.6).contains(&scale), "{scale}");
    let mut explicit = drawn.clone();
    explicit.plant.perturbation.bodies = ["link1", "link2"]
        .map(|b| BodyPerturbation {
            body: b.into(),
            bodies: Vec::new(),
            mass_scale: scale,
            inertia_scale: 1.0,
            com_shift: [0.0; 3],
        })
        .to_vec();
    let (q, qd) = ([0.3, -0.7], [0.2, 0.1]);
    let hb = |c: &ScenarioConfig| c.plant.build(&dir).unwrap().mass_and_bias(&q, &qd).unwrap();
    let (h_star, b_star) = hb(&drawn);
    assert_eq!((h_star.clone(), b_star), hb(&explicit));
    // and the draw did change the plant
    let mut plain = drawn.clone();
    plain.plant.perturbation.bodies.clear();
    assert_ne!(h_star, hb(&plain).0);
}
