//! Learning that states what it found: the cost with effort, the stopping rule, robust
//! learning over plants drawn from `[sweep]`, held-out plants, and their bad inputs.

use std::path::{Path, PathBuf};

use crate::common::root;
use crate::learner::{learn_all, learner_from, shortened};
use cobot_track::config::learning::{BoundSide, GainsFile, Stopped};
use cobot_track::control::FeedbackGains;
use cobot_track::learning::Learner;
use cobot_track::scenario::{Scenario, ScenarioConfig};
use cobot_track::study::holdout::evaluate_held_out;

fn load(rel: &str) -> (ScenarioConfig, PathBuf) {
    ScenarioConfig::load(&root(rel)).unwrap()
}

/// The effort scenario with a short iteration and budget.
fn short_effort(iterations: u64, tf: f64) -> (ScenarioConfig, PathBuf) {
    shortened("scenarios/paper_learn_effort.toml", iterations, tf)
}

#[test]
#[ignore = "slow tier: run by .ci/run (cargo test --release -- --ignored)"]
fn rho_zero_leaves_the_paper_learning_bit_identical() {
    let (mut cfg, dir) = load("scenarios/paper_learn.toml");
    assert_eq!(cfg.learning.as_ref().unwrap().effort_weight, 0.0);
    cfg.learning.as_mut().unwrap().effort_weight = 0.0;
    // The defaults do not enter the resolved settings (nor the checkpoints' fingerprint).
    let text = toml::to_string(&cfg).unwrap();
    for key in ["effort_weight", "plants", "risk", "stop"] {
        assert!(!text.contains(key), "{key} in {text}");
    }
    let mut l = learner_from(&cfg, &dir);
    learn_all(&mut l, 500);
    let g = l.gains_file();
    // The bundled gains are a copy of the paper learning before effort existed.
    let bundled = GainsFile::read_checked(
        &root("scenarios/paper_gains.toml"),
        &["joint1".to_string(), "joint2".to_string()],
    )
    .unwrap();
    assert_eq!(bundled.stopped, None, "written before the summary existed");
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(g.first_cost.to_bits(), bundled.first_cost.to_bits());
    assert_eq!(g.last_cost.to_bits(), bundled.last_cost.to_bits());
    assert_eq!(g.best_cost.to_bits(), bundled.best_cost.to_bits());
    assert_eq!(bits(&g.final_gains.kp), bits(&bundled.final_gains.kp));
    assert_eq!(bits(&g.final_gains.kd), bits(&bundled.final_gains.kd));
    assert_eq!(bits(&g.best.kp), bits(&bundled.best.kp));
    assert_eq!(g.stopped, Some(Stopped::Budget));
    assert_eq!(g.iterations, 500);
    // Without a price of effort the gains end at their bounds (the audit's finding).
    assert_eq!(g.position[0].at, BoundSide::Upper, "{:?}", g.position);
    // The summary round-trips through the checked reader.
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("gains.toml");
    std::fs::write(&p, toml::to_string(&g).unwrap()).unwrap();
    let back = GainsFile::read_checked(&p, &bundled.joints).unwrap();
    assert_eq!(back, g);
}

#[test]
#[ignore = "slow tier: run by .ci/run (cargo test --release -- --ignored)"]
fn with_a_price_of_effort_a_gain_ends_strictly_inside_its_bounds_at_an_optimum() {
    let (cfg, dir) = load("scenarios/paper_learn_effort.toml");
    let mut l = learner_from(&cfg, &dir);
    learn_all(&mut l, 500);
    let g = l.gains_file();
    println!("{:?}\n{:?}", g.position, l.effort_price());
    let inside: Vec<_> = g
        .position
        .iter()
        .filter(|p| p.fraction > 0.05 && p.fraction < 0.95)
        .collect();
    assert!(!inside.is_empty(), "{:?}", g.position);
    assert!(inside.iter().all(|p| p.at == BoundSide::Inside));
    // An optimum, not a learner that stopped short: moving an inside gain to either of its
    // bounds costs more under the same price, for at least one gain (the others are
    // printed: on this flat landscape some end inside without being optimal along their
    // own axis). The corner where the paper's cost ends (every gain at its upper bound)
    // costs more too.
    let es = &cfg.learning.as_ref().unwrap().es;
    let j_final = l.evaluate(&g.final_gains).unwrap().unwrap();
    let corner = FeedbackGains {
        kp: vec![es.max[0], es.max[2]],
        kd: vec![es.max[1], es.max[3]],
    };
    let j_corner = l.evaluate(&corner).unwrap().unwrap();
    println!("J final {j_final}, corner {j_corner}");
    assert!(j_final < j_corner);
    let mut optimal = Vec::new();
    for p in &inside {
        let i = g.position.iter().position(|q| q.gain == p.gain).unwrap();
        let mut worse = true;
        for bound in [es.min[i], es.max[i]] {
            let mut moved = g.final_gains.to_flat();
            moved[i] = bound;
            let j = l
                .evaluate(&FeedbackGains::from_flat(&moved))
                .unwrap()
                .unwrap();
            println!("{} at {bound}: J {j}", p.gain);
            worse &= j > j_final;
        }
        if worse {
            optimal.push(p.gain.clone());
        }
    }
    println!("inside and optimal along their axis: {optimal:?}");
    assert!(!optimal.is_empty());
}

#[test]
fn the_stop_rule_stops_a_converging_run_before_its_budget_and_not_a_falling_one() {
    // The effort scenario settles: a rule of 10 iterations and 0.5 % stops it early.
    let (mut cfg, dir) = short_effort(400, 1.0);
    cfg.learning.as_mut().unwrap().stop = Some(cobot_track::config::learning::StopRule {
        window: 10,
        rel_tol: 5e-3,
    });
    let mut l = learner_from(&cfg, &dir);
    learn_all(&mut l, 400);
    println!("effort scenario stopped after {} iterations", l.done());
    assert!(l.done() < 400, "did not stop");
    assert!(l.should_stop() && l.converged());
    let g = l.gains_file();
    assert_eq!(g.stopped, Some(Stopped::Converged));
    assert_eq!(g.converged, Some(true));
    // The paper learning, still falling after 60 iterations, does not stop.
    let (mut cfg, dir) = load("scenarios/paper_learn.toml");
    cfg.duration = 1.0;
    cfg.metrics.steady_state_window = None;
    let lc = cfg.learning.as_mut().unwrap();
    lc.iterations = 60;
    lc.stop = Some(cobot_track::config::learning::StopRule {
        window: 10,
        rel_tol: 1e-3,
    });
    let mut l = learner_from(&cfg, &dir);
    learn_all(&mut l, 60);
    assert_eq!(l.done(), 60);
    assert_eq!(l.gains_file().stopped, Some(Stopped::Budget));
    assert_eq!(l.gains_file().converged, Some(false));
    // Every row records the gradient estimate, one per gain, in learning.csv.
    assert!(l.rows().iter().all(|r| r.gradient.len() == 4));
    assert!(l
        .rows()
        .iter()
        .any(|r| r.gradient.iter().any(|g| *g != 0.0)));
    let csv = l.csv();
    assert!(csv
        .lines()
        .next()
        .unwrap()
        .ends_with("tracking,effort,grad_kp1,grad_kd1,grad_kp2,grad_kd2"));
}

/// The short effort scenario scoring each iteration on `k` plants.
fn robust(k: u64, iterations: u64) -> (ScenarioConfig, PathBuf) {
    let (mut cfg, dir) = short_effort(iterations, 0.5);
    let l = cfg.learning.as_mut().unwrap();
    l.plants = k;
    l.stop = None;
    (cfg, dir)
}

#[test]
fn robust_learning_gives_the_same_files_on_one_and_two_threads() {
    let (mut cfg, dir) = robust(3, 12);
    cfg.learning.as_mut().unwrap().risk = toml::from_str::<toml::Value>("r = { cvar = 0.5 }")
        .unwrap()["r"]
        .clone()
        .try_into()
        .unwrap();
    let mut outs = Vec::new();
    for threads in [1, 2] {
        let mut l = learner_from(&cfg, &dir);
        l.set_threads(threads).unwrap();
        learn_all(&mut l, 12);
        let report = serde_json::to_string(&l.report()).unwrap();
        outs.push((l.csv(), toml::to_string(&l.gains_file()).unwrap(), report));
        assert_eq!(l.plants().len(), 3);
    }
    assert_eq!(outs[0], outs[1]);
    // Three plants, not one: the cost differs from the single-plant learning.
    let (single, dir1) = robust(1, 12);
    let mut l = learner_from(&single, &dir1);
    learn_all(&mut l, 12);
    assert_ne!(l.csv(), outs[0].0);
}

#[test]
fn held_out_plants_never_share_a_seed_with_learning_plants_and_report_per_plant_metrics() {
    let (cfg, dir) = robust(4, 1);
    let l = learner_from(&cfg, &dir);
    let learn: Vec<(u64, u64)> = l.plants().iter().map(|p| (p.sample, p.seed)).collect();
    let gains = FeedbackGains {
        kp: vec![100.0, 30.0],
        kd: vec![15.0, 8.0],
    };
    let a = evaluate_held_out(&cfg, &dir, &gains, 5, Some(1)).unwrap();
    let b = evaluate_held_out(&cfg, &dir, &gains, 5, Some(2)).unwrap();
    assert_eq!(a, b, "the same at any thread count");
    assert_eq!(a.len(), 5);
    for (k, p) in a.iter().enumerate() {
        assert_eq!(p.k, k as u64);
        assert!(!learn
            .iter()
            .any(|(s, seed)| *s == p.sample || *seed == p.seed));
        assert!(!p.diverged && p.cost > 0.0 && p.effort > 0.0);
        assert_eq!(p.rmse_deg.len(), 2);
        assert!(p.rmse_deg.iter().all(|x| x.is_finite() && *x > 0.0));
    }
    // The plants differ from each other (drawn values), and so do their costs.
    assert_ne!(a[0].values, a[1].values);
    assert_ne!(a[0].cost, a[1].cost);
    // Held-out plants need [sweep] and a count within the cap.
    let e = evaluate_held_out(&cfg, &dir, &gains, 0, None).unwrap_err();
    assert!(e.to_string().contains("held-out plants: 0"), "{e}");
    let (plain, pdir) = load("scenarios/paper_learn.toml");
    let e = evaluate_held_out(&plain, &pdir, &gains, 3, None).unwrap_err();
    assert!(e.to_string().contains("[sweep]"), "{e}");
}

fn learner_error(cfg: &ScenarioConfig, dir: &Path) -> String {
    match Learner::new(cfg.build(dir).unwrap()) {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_effort_stop_and_plant_settings_are_refused_with_the_key() {
    let (base, dir) = short_effort(10, 0.5);
    let with = |f: &dyn Fn(&mut cobot_track::config::learning::LearningConfig)| {
        let mut c = base.clone();
        f(c.learning.as_mut().unwrap());
        learner_error(&c, &dir)
    };
    let e = with(&|l| l.effort_weight = -0.1);
    assert!(
        e.contains("learning.effort_weight = -0.1: must be a finite number >= 0"),
        "{e}"
    );
    let e = with(&|l| l.stop.as_mut().unwrap().window = 0);
    assert!(e.contains("learning.stop.window = 0"), "{e}");
    let e = with(&|l| l.stop.as_mut().unwrap().rel_tol = 0.0);
    assert!(e.contains("learning.stop.rel_tol = 0"), "{e}");
    let e = with(&|l| l.plants = 100_000);
    assert!(
        e.contains("learning.plants = 100000: must be in 1..=256"),
        "{e}"
    );
    let e = with(&|l| l.plants = 0);
    assert!(e.contains("learning.plants = 0"), "{e}");
    for a in [0.0, 1.5, -0.2] {
        let e = with(&|l| {
            l.risk =
                cobot_track::config::learning::Risk::Cvar(cobot_track::config::learning::Cvar {
                    cvar: a,
                })
        });
        assert!(e.contains("alpha must be in (0, 1]"), "{a}: {e}");
    }
    // Robust learning needs plant ranges.
    let (mut plain, pdir) = load("scenarios/paper_learn.toml");
    plain.learning.as_mut().unwrap().plants = 2;
    let e = learner_error(&plain, &pdir);
    assert!(
        e.contains("learning.plants = 2") && e.contains("[sweep]"),
        "{e}"
    );
    // In a scenario file, too, with the file named.
    let d = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root("scenarios/paper_learn_effort.toml"))
        .unwrap()
        .replace("../models/", &format!("{}/", root("models").display()))
        .replace(
            "effort_weight = 0.3",
            "effort_weight = 0.3\nrisk = { cvar = 2.0 }",
        );
    let p = d.path().join("s.toml");
    std::fs::write(&p, text).unwrap();
    let r = crate::common::run_in(d.path(), &["learn", p.to_str().unwrap(), "--out", "o"]);
    crate::common::assert_clean_failure(&r, "cvar = 2");
}

#[test]
fn a_checkpoint_of_another_price_or_plant_count_is_refused_with_the_setting_named() {
    let (cfg, dir) = robust(2, 6);
    let mut l = learner_from(&cfg, &dir);
    learn_all(&mut l, 3);
    let cp = serde_json::to_string(&l.checkpoint()).unwrap();
    // The same settings resume, and end like an uninterrupted run.
    let mut resumed = learner_from(&cfg, &dir);
    resumed.restore(serde_json::from_str(&cp).unwrap()).unwrap();
    learn_all(&mut resumed, 6);
    let mut straight = learner_from(&cfg, &dir);
    learn_all(&mut straight, 6);
    assert_eq!(resumed.csv(), straight.csv());
    for (what, f) in [
        ("learning.effort_weight = 0.3, the scenario now has 0.5", 0),
        ("learning.plants = 2, the scenario now has 3", 1),
    ] {
        let mut c = cfg.clone();
        let lc = c.learning.as_mut().unwrap();
        if f == 0 {
            lc.effort_weight = 0.5;
        } else {
            lc.plants = 3;
        }
        let mut other = learner_from(&c, &dir);
        let e = other
            .restore(serde_json::from_str(&cp).unwrap())
            .unwrap_err()
            .to_string();
        assert!(e.contains(what), "{e}");
    }
}

#[test]
fn gains_files_with_a_summary_that_does_not_add_up_are_refused() {
    let sc = Scenario::from_file(&root("scenarios/paper_learn_effort.toml")).unwrap();
    let mut l = Learner::new(sc).unwrap();
    learn_all(&mut l, 4);
    let text = toml::to_string(&l.gains_file()).unwrap();
    let joints = vec!["joint1".to_string(), "joint2".to_string()];
    let p = Path::new("gains.toml");
    GainsFile::parse(p, &text, &joints).unwrap();
    for (from, to, needle) in [
        ("at = \"upper\"", "at = \"inside\"", "do not follow"),
        ("at = \"inside\"", "at = \"lower\"", "do not follow"),
        ("gain = \"kd1\"", "gain = \"kd9\"", "must name kd1"),
        ("converged = false", "converged = maybe", "converged"),
        ("stopped = \"budget\"", "stopped = \"tired\"", "stopped"),
        ("plants = 1", "plants = 0", "plants = 0"),
        (
            "effort_weight = 0.3",
            "effort_weight = -1.0",
            "effort_weight",
        ),
    ] {
        if !text.contains(from) {
            continue;
        }
        let bad = text.replacen(from, to, 1);
        let e = GainsFile::parse(p, &bad, &joints).unwrap_err().to_string();
        assert!(e.contains(needle), "{from} -> {to}: {e}");
    }
    let bad = text.replacen("stopped = \"budget\"", "stopped = \"converged\"", 1);
    let e = GainsFile::parse(p, &bad, &joints).unwrap_err().to_string();
    assert!(e.contains("converged = false"), "{e}");
}
