//! Learning many gains: SPSA on the 6-DOF arm (scenarios/cobot_learn.toml), its 12 gains
//! against the bandwidth-derived start gains, on the learning runs and from rest
//! (scenarios/cobot_learned_check.toml); and the automatic dither set on the same arm.

use crate::common::{root, run_in};
use cobot_track::config::learning::GainsFile;
use cobot_track::control::{ControllerConfig, FeedbackGains};
use cobot_track::learning::Learner;
use cobot_track::scenario::{Scenario, ScenarioConfig};

fn start_gains(cfg: &ScenarioConfig) -> FeedbackGains {
    match &cfg.controllers[0] {
        ControllerConfig::Pdr { kp, kd, .. } => FeedbackGains {
            kp: kp.clone(),
            kd: kd.clone(),
        },
        _ => panic!("cobot_learn.toml's first controller is PDR"),
    }
}

#[test]
#[ignore = "slow tier: run by .ci/run (cargo test --release -- --ignored)"]
fn spsa_learns_the_cobots_twelve_gains_and_they_beat_the_start_gains_from_rest() {
    let path = root("scenarios/cobot_learn.toml");
    let (cfg, dir) = ScenarioConfig::load(&path).unwrap();
    let iterations = cfg.learning.as_ref().unwrap().iterations;
    assert_eq!(iterations, 300);
    let start = start_gains(&cfg);
    let t0 = std::time::Instant::now();
    let mut l = Learner::new(Scenario::from_file(&path).unwrap()).unwrap();
    while l.done() < iterations {
        l.step().unwrap();
    }
    let secs = t0.elapsed().as_secs_f64();
    let g = l.gains_file();
    let costs: Vec<f64> = l.rows().iter().map(|r| r.cost).collect();
    let reached = costs
        .iter()
        .position(|q| *q <= 0.2 * costs[0])
        .map(|i| i + 1);
    println!(
        "Q_1 = {:.4}; Q at 50/100/200/300: {:.4} {:.4} {:.4} {:.4}; first <= 20 % at {reached:?}; \
         {:.0} simulated steps/s",
        costs[0],
        costs[49],
        costs[99],
        costs[199],
        costs[299],
        iterations as f64 * cfg.duration / 0.001 / secs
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

    // Without perturbation, on the learning runs.
    let q_start = l.evaluate(&start).unwrap().unwrap();
    let q_learned = l.evaluate(&g.final_gains).unwrap().unwrap();
    println!("learning runs: Q start gains {q_start:.4}, learned {q_learned:.4}");
    assert!(q_learned <= 0.2 * q_start);

    // From rest, 0.1 rad off a moving reference, for 5 s: the check scenario's start and
    // reference, scored with the learning's weights.
    let (check, _) = ScenarioConfig::load(&root("scenarios/cobot_learned_check.toml")).unwrap();
    let mut rest_cfg = cfg.clone();
    rest_cfg.initial = check.initial.clone();
    rest_cfg.reference = check.reference.clone();
    rest_cfg.duration = check.duration;
    rest_cfg.metrics = check.metrics.clone();
    let mut rest = Learner::new(rest_cfg.build(&dir).unwrap()).unwrap();
    let r_start = rest.evaluate(&start).unwrap().unwrap();
    let r_learned = rest.evaluate(&g.final_gains).unwrap().unwrap();
    println!("from rest: Q start gains {r_start:.4}, learned {r_learned:.4}");
    assert!(r_learned < r_start);

    // The bundled gains file is what this learning writes.
    let text = std::fs::read_to_string(root("scenarios/cobot_gains.toml")).unwrap();
    let bundled: GainsFile = toml::from_str(&text).unwrap();
    let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x / y - 1.0).abs() < 1e-9);
    assert!(
        close(&bundled.final_gains.kp, &g.final_gains.kp)
            && close(&bundled.final_gains.kd, &g.final_gains.kd),
        "scenarios/cobot_gains.toml is stale: {:?} vs {:?}",
        bundled.final_gains,
        g.final_gains
    );
}

#[test]
fn the_check_scenario_runs_pdr_against_pdrf_with_the_learned_gains() {
    let mut sc = Scenario::from_file(&root("scenarios/cobot_learned_check.toml")).unwrap();
    let runs = sc.run_all().unwrap();
    let rmse = |name: &str| -> Vec<f64> {
        let r = runs.iter().find(|r| r.name == name).unwrap();
        assert!(r.diverged.is_none(), "{name} diverged");
        r.metrics.iter().map(|j| j.rmse_deg).collect()
    };
    let (pdr, pdrf) = (rmse("PDR"), rmse("PDRF"));
    println!("rmse [deg] PDR {pdr:?}\n          PDRF {pdrf:?}");
    let sum = |v: &[f64]| v.iter().sum::<f64>();
    assert!(sum(&pdrf) < 0.5 * sum(&pdr), "{pdrf:?} vs {pdr:?}");
}

#[test]
fn the_automatic_dither_set_is_chosen_reported_and_refused_when_too_tight() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root("scenarios/cobot_learn.toml"))
        .unwrap()
        .replace("../models/", &format!("{}/", root("models").display()))
        .replace("duration = 3.0 ", "duration = 0.2 ");
    let spsa_tail = text.find("[learning.es.spsa]").unwrap();
    let sinusoid = text[..spsa_tail].replace(
        "scheme = \"spsa\"\n",
        "frequencies = \"auto\"\namplitudes = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]\n\
         adaptation_gain = [0.05]\nwashout = 0.05\n",
    );
    std::fs::write(dir.path().join("auto.toml"), &sinusoid).unwrap();
    let r = run_in(
        dir.path(),
        &["learn", "auto.toml", "--out", "res", "--iterations", "4"],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stdout
            .contains("dither: 12 frequencies chosen automatically"),
        "{}",
        r.stdout
    );
    assert!(
        r.stdout.contains("separation 0.1308 rad/iteration"),
        "{}",
        r.stdout
    );
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("res/learning.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(json["tuner"]["dither"]["chosen"], "auto");
    assert_eq!(json["tuner"]["dither"]["separation"], 0.1308);
    assert_eq!(
        json["tuner"]["dither"]["frequencies"]
            .as_array()
            .unwrap()
            .len(),
        12
    );
    // The paper scenario's washout 0.3 (corner 0.264) would attenuate the lowest of the 12:
    // no set of 12 can keep more than pi / 13 = 0.2417, so it is refused without a search.
    std::fs::write(
        dir.path().join("auto.toml"),
        sinusoid.replace("washout = 0.05", "washout = 0.3"),
    )
    .unwrap();
    let r = run_in(dir.path(), &["learn", "auto.toml", "--out", "res2"]);
    assert_ne!(r.code, 0);
    assert!(
        r.stderr
            .contains("more than pi / (n + 1) = 0.2417 rad/iteration apart")
            && r.stderr.contains("use scheme = \"spsa\""),
        "{}",
        r.stderr
    );
    assert!(!dir.path().join("res2").exists());
}
