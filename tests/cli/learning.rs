//! Gain learning on the MuJoCo plant: the paper's learning scenario, resuming, interruption.

use std::path::Path;

use crate::common::{assert_clean_failure, root, run_in};
use crate::learner::{learner_from, shortened, straight_and_resumed, Resumed};
use cobot_track::control::FeedbackGains;
use cobot_track::learning::{read_checkpoint, Learner};
use cobot_track::scenario::{Scenario, ScenarioConfig};
use cobot_track::tune::{Scheme, SpsaConfig};

/// The paper's learning scenario with a shorter iteration, for the tests that need many runs.
fn short(iterations: u64, tf: f64) -> (ScenarioConfig, std::path::PathBuf) {
    shortened("scenarios/paper_learn.toml", iterations, tf)
}

#[test]
#[ignore = "slow tier: run by .ci/run (cargo test --release -- --ignored)"]
fn paper_learning_cuts_the_cost_below_a_fifth_and_beats_the_nominal_gains() {
    let sc = Scenario::from_file(&root("scenarios/paper_learn.toml")).unwrap();
    let mut l = Learner::new(sc).unwrap();
    while l.done() < 500 {
        l.step().unwrap();
    }
    let g = l.gains_file();
    println!(
        "Q_1 = {}, Q_500 = {}, final gains {:?}",
        g.first_cost, g.last_cost, g.final_gains
    );
    assert!(
        g.last_cost <= 0.2 * g.first_cost,
        "{} vs {}",
        g.last_cost,
        g.first_cost
    );
    assert!(l
        .rows()
        .iter()
        .all(|r| !r.diverged && r.gains.iter().all(|k| k.is_finite() && *k > 0.0)));
    // Learned against nominal gains, without dither, on the same plant.
    let nominal = FeedbackGains {
        kp: vec![10.0, 10.0],
        kd: vec![5.0, 5.0],
    };
    let q_nominal = l.evaluate(&nominal).unwrap().unwrap();
    let q_learned = l.evaluate(&g.final_gains).unwrap().unwrap();
    println!("Q nominal {q_nominal}, Q learned {q_learned}");
    assert!(q_learned < 0.2 * q_nominal);
}

#[test]
fn a_resumed_run_ends_with_the_same_gains_as_an_uninterrupted_one() {
    let (cfg, dir) = short(30, 1.0);
    // Through the serialised form, as a checkpoint file would carry it.
    let Resumed {
        straight,
        resumed,
        text,
        ..
    } = straight_and_resumed(&cfg, &dir, 13, 30);
    assert_eq!(
        toml::to_string(&straight.gains_file()).unwrap(),
        toml::to_string(&resumed.gains_file()).unwrap()
    );
    assert_eq!(straight.csv(), resumed.csv());
    // A checkpoint of another scenario is refused.
    let (mut other, _) = short(30, 1.0);
    other.learning.as_mut().unwrap().c1 = vec![1.0, 1.0];
    let mut l = learner_from(&other, &dir);
    let e = l.restore(serde_json::from_str(&text).unwrap()).unwrap_err();
    assert!(
        e.to_string()
            .contains("the scenario's learning.c1 changed since it was written"),
        "{e}"
    );
}

/// The short paper scenario learned by SPSA instead of sinusoidal dithers.
fn short_spsa(iterations: u64, tf: f64) -> (ScenarioConfig, std::path::PathBuf) {
    let (mut cfg, dir) = short(iterations, tf);
    let es = &mut cfg.learning.as_mut().unwrap().es;
    es.scheme = Scheme::Spsa;
    es.amplitudes.clear();
    es.frequencies = None;
    es.adaptation_gain.clear();
    es.washout = None;
    es.spsa = Some(SpsaConfig::default());
    (cfg, dir)
}

#[test]
fn an_spsa_run_resumed_between_its_plus_and_minus_runs_ends_like_an_uninterrupted_one() {
    let (cfg, dir) = short_spsa(30, 1.0);
    let Resumed {
        straight,
        resumed,
        checkpoint: cp,
        ..
    } = straight_and_resumed(&cfg, &dir, 13, 30);
    assert!(
        cp.state.pending.is_some(),
        "cut after a + run: its cost waits for the - run"
    );
    assert_eq!(
        toml::to_string(&straight.gains_file()).unwrap(),
        toml::to_string(&resumed.gains_file()).unwrap()
    );
    assert_eq!(straight.csv(), resumed.csv());
    assert_eq!(straight.tuner().state(), resumed.tuner().state());
    // The estimate moved: SPSA stepped 15 times.
    assert_ne!(straight.gains_file().final_gains.kp, vec![10.0, 10.0]);
    let r = straight.report();
    assert_eq!(r.tuner.spsa.as_ref().unwrap().seed, 1, "the plant seed");
    assert_eq!(
        r.tuner.spsa.as_ref().unwrap().stability,
        1.5,
        "iterations / 20"
    );
}

fn short_scenario_file(dir: &Path, iterations: u64, every: u64) -> String {
    let text = std::fs::read_to_string(root("scenarios/paper_learn.toml"))
        .unwrap()
        .replace("../models/", &format!("{}/", root("models").display()))
        .replace("duration = 4.0 ", "duration = 0.5 ")
        .replace("steady_state_window = 1.0", "steady_state_window = 0.25")
        .replace("iterations = 500 ", &format!("iterations = {iterations} "))
        .replace(
            "checkpoint_every = 50",
            &format!("checkpoint_every = {every}"),
        );
    let p = dir.join("learn.toml");
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

#[test]
fn learning_killed_midway_and_resumed_matches_an_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let sc = short_scenario_file(dir.path(), 400, 5);
    let r = run_in(dir.path(), &["learn", &sc, "--out", "straight"]);
    assert_eq!(r.code, 0, "{}", r.stderr);

    let child = std::process::Command::new(env!("CARGO_BIN_EXE_cobot-track"))
        .args(["learn", &sc, "--out", "cut"])
        .current_dir(dir.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let cp = dir.path().join("cut.checkpoint.json");
    let t0 = std::time::Instant::now();
    while !cp.exists() && t0.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert!(cp.exists(), "no checkpoint appeared");
    let killed = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    if out.status.code() == Some(0) {
        // The run finished before the signal arrived: nothing to resume, nothing to compare.
        panic!("the learning run ended before it could be interrupted; make it longer");
    }
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("checkpoint written"), "{stderr}");
    assert!(!stderr.contains("panicked"));
    assert!(!dir.path().join("cut").exists(), "no half-written output");
    let stopped_at = read_checkpoint(&cp).unwrap().state.iteration;
    assert!(
        stopped_at > 0 && stopped_at < 400,
        "stopped at {stopped_at}"
    );

    let r = run_in(dir.path(), &["learn", &sc, "--out", "cut", "--resume"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(
        !cp.exists(),
        "the checkpoint is removed after a completed run"
    );
    for f in ["gains.toml", "learning.csv"] {
        let a = std::fs::read(dir.path().join("straight").join(f)).unwrap();
        let b = std::fs::read(dir.path().join("cut").join(f)).unwrap();
        assert!(
            a == b,
            "{f} differs after resuming from iteration {stopped_at}"
        );
    }
}

#[test]
fn learn_refuses_bad_learning_settings() {
    let dir = tempfile::tempdir().unwrap();
    let sc = short_scenario_file(dir.path(), 10, 5);
    let text = std::fs::read_to_string(&sc).unwrap();
    let cases = [
        (
            "frequencies = [1.97, 1.19, 2.75, 0.39]",
            "frequencies = [1.97, 1.19, 2.75, 1.19]",
            "equal frequencies",
        ),
        (
            "frequencies = [1.97, 1.19, 2.75, 0.39]",
            "frequencies = [8.5, 6.3, 10.0, 5.7]\nseconds_per_iteration = 1.0",
            "aliased near 0",
        ),
        (
            "controller = \"PDRF\"",
            "controller = \"XYZ\"",
            "learning.controller = 'XYZ'",
        ),
        (
            "c1 = [500.0, 100.0]",
            "c1 = [500.0]",
            "learning.c1 has 1 entries",
        ),
        (
            "amplitudes = [0.1, 0.1, 0.1, 0.1]",
            "amplitudes = [0.1, 0.1, 0.1]",
            "learning.es.amplitudes has 3 entries",
        ),
        (
            "washout = 0.3",
            "washout = 1.5",
            "learning.es.washout = 1.5",
        ),
        (
            "parametrization = \"log\"",
            "scheme = \"spsa\"\nparametrization = \"log\"",
            "learning.es.amplitudes: only with scheme = \"sinusoid\"",
        ),
        (
            "frequencies = [1.97, 1.19, 2.75, 0.39]",
            "frequencies = \"auto\"\nseconds_per_iteration = 1.0",
            "automatic frequencies are per iteration already",
        ),
    ];
    for (from, to, needle) in cases {
        assert!(text.contains(from), "{from}");
        std::fs::write(&sc, text.replace(from, to)).unwrap();
        let r = run_in(dir.path(), &["learn", &sc, "--out", "res"]);
        assert_clean_failure(&r, needle);
        assert!(!dir.path().join("res").exists());
    }
}

#[test]
fn pdrf_gains_file_from_another_arm_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let gains = std::fs::read_to_string(root("scenarios/paper_gains.toml"))
        .unwrap()
        .replace(
            "joints = [\"joint1\", \"joint2\"]",
            "joints = [\"j1\", \"j2\", \"j3\"]",
        );
    std::fs::write(dir.path().join("g.toml"), gains).unwrap();
    let sc = std::fs::read_to_string(root("scenarios/paper_sine.toml"))
        .unwrap()
        .replace("../models/", &format!("{}/", root("models").display()))
        .replace("gains = \"paper_gains.toml\"", "gains = \"g.toml\"");
    std::fs::write(dir.path().join("s.toml"), sc).unwrap();
    let r = run_in(dir.path(), &["run", "s.toml", "--out", "res"]);
    assert_clean_failure(&r, "the gains are for joints [\"j1\", \"j2\", \"j3\"]");
}

#[test]
fn diverging_iterations_on_the_plant_are_penalised_and_learning_carries_on() {
    // Start kd2 at the edge of the 1 ms hold's stability on this plant (between 250 and 280
    // N m s/rad): the +-10 % dither pushes some iterations over it.
    let (mut cfg, dir) = short(40, 0.5);
    if let cobot_track::control::ControllerConfig::Pdr { kd, .. } = &mut cfg.controllers[0] {
        *kd = vec![5.0, 262.0];
    }
    cfg.learning.as_mut().unwrap().es.max = vec![2000.0, 200.0, 500.0, 2000.0];
    let mut l = learner_from(&cfg, &dir);
    while l.done() < 40 {
        l.step().unwrap();
    }
    let rows = l.rows();
    let diverged: Vec<&cobot_track::learning::LearnRow> =
        rows.iter().filter(|r| r.diverged).collect();
    assert!(
        !diverged.is_empty(),
        "no iteration diverged; the test needs a harsher start"
    );
    assert!(
        diverged.len() < rows.len(),
        "learning must also have healthy iterations"
    );
    let first_ok = rows.iter().position(|r| !r.diverged).unwrap();
    let q1 = rows[first_ok].cost;
    for r in &diverged {
        if (r.iteration as usize) > first_ok + 1 {
            assert_eq!(r.cost, 10.0 * q1, "a diverged iteration scores the penalty");
        } else {
            assert!(
                r.cost.is_infinite(),
                "before any finite cost there is no penalty scale"
            );
        }
    }
    assert!(rows
        .iter()
        .all(|r| r.gains.iter().chain(&r.theta).all(|v| v.is_finite())));
    assert_eq!(l.done(), 40);
}
