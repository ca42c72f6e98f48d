//! The derived uncertainty bound, the Eq. 19 check along runs and the `bound` command.

use std::sync::Arc;

use nalgebra::DVector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common::{root, run_in};
use cobot_track::config::controller::{
    BoundSpec, ControllerConfig, DerivedBody, DerivedJoint, DerivedRecord,
};
use cobot_track::config::scenario::ScenarioConfig;
use cobot_track::control::bound::christoffel_torque;
use cobot_track::control::DerivedBound;
use cobot_track::dynamics::{Dynamics, Nominal, TreeModel, TwoLink, UrdfModel};
use cobot_track::pipeline::bound::{analyse, check_kappas};
use cobot_track::scenario::Scenario;

/// A record with every kind of uncertainty the bound covers, for an arm of `chain`'s bodies.
fn record(chain: &UrdfModel) -> DerivedRecord {
    DerivedRecord {
        bodies: chain
            .bodies
            .iter()
            .enumerate()
            .map(|(i, b)| DerivedBody {
                body: b.name.clone(),
                index: i,
                mass_scale: [0.9, 1.3 + 0.1 * i as f64],
                inertia_scale: [1.0, 1.5],
            })
            .collect(),
        joints: chain
            .bodies
            .iter()
            .map(|b| DerivedJoint {
                joint: b.joint.clone(),
                damping: [b.damping, b.damping + 0.3],
                armature: [0.0, 0.05],
                frictionloss: 0.0,
                disturbance: 0.3,
            })
            .collect(),
    }
}

/// A plant inside the record's box: each parameter at a corner (`corner`) or anywhere.
fn draw_plant(
    chain: &UrdfModel,
    rec: &DerivedRecord,
    r: &mut ChaCha8Rng,
    corner: bool,
) -> TreeModel {
    let mut pick = |[lo, hi]: [f64; 2]| {
        let u: f64 = if corner {
            (r.gen::<bool>() as u8) as f64
        } else {
            r.gen()
        };
        lo + (hi - lo) * u
    };
    let mut c = chain.clone();
    for b in &rec.bodies {
        let body = &mut c.bodies[b.index];
        body.mass *= pick(b.mass_scale);
        body.inertia *= pick(b.inertia_scale);
    }
    for (j, body) in rec.joints.iter().zip(c.bodies.iter_mut()) {
        body.damping = pick(j.damping);
        body.armature = pick(j.armature);
    }
    TreeModel::from_urdf_model(&c, &[]).unwrap()
}

/// `|Xi_i| <= d_i` at random states for plants drawn from the box, `Xi = tau^ - tau_true - Xi_ext`.
fn check_covers(chain: &UrdfModel, nominal: Arc<Nominal>, states: usize) {
    let rec = record(chain);
    let bound = DerivedBound::new(chain, nominal.clone(), &rec).unwrap();
    let n = chain.bodies.len();
    let mut r = ChaCha8Rng::seed_from_u64(7);
    let mut d = vec![0.0; n];
    let mut ratio = 0.0_f64;
    for k in 0..states {
        let plant = draw_plant(chain, &rec, &mut r, k % 2 == 0);
        let mut v = || DVector::from_fn(n, |_, _| r.gen_range(-3.0..3.0));
        let (q, qd, qd_r, qdd_r) = (v(), v(), v(), v() * 5.0);
        let ext = DVector::from_fn(n, |i, _| {
            rec.joints[i].disturbance * r.gen_range(-1.0..=1.0)
        });
        let truth =
            christoffel_torque(&plant, &q, &qd, &qd_r, &qdd_r) + Dynamics::damping(&plant) * &qd;
        let xi = nominal.model_torque(&q, &qd, &qd_r, &qdd_r) - truth - ext;
        bound.eval_into(
            q.as_slice(),
            qd.as_slice(),
            qd_r.as_slice(),
            qdd_r.as_slice(),
            &mut d,
        );
        for i in 0..n {
            assert!(
                xi[i].abs() <= d[i] * (1.0 + 1e-12) + 1e-12,
                "state {k}, joint {}: |Xi| = {} > d = {}",
                i + 1,
                xi[i].abs(),
                d[i]
            );
            ratio = ratio.max(xi[i].abs() / d[i]);
        }
    }
    // The bound is not vacuous: somewhere |Xi| comes near it.
    assert!(ratio > 0.25, "|Xi| / d stays below {ratio}");
}

#[test]
fn the_derived_bound_covers_xi_for_every_plant_in_the_declared_box() {
    let urdf = root("models/two_link.urdf");
    let chain = UrdfModel::from_urdf_file(&urdf).unwrap();
    let closed = Arc::new(Nominal::TwoLink(
        TwoLink::from_chain(&chain, &urdf).unwrap(),
    ));
    check_covers(&chain, closed, 2000);
    let tree = Arc::new(Nominal::Tree(
        TreeModel::from_urdf_model(&chain, &[]).unwrap(),
    ));
    check_covers(&chain, tree, 1000);
    let arm7 = UrdfModel::from_urdf_file(&root("tests/models/arm7.urdf")).unwrap();
    let tree7 = Arc::new(Nominal::Tree(
        TreeModel::from_urdf_model(&arm7, &[]).unwrap(),
    ));
    check_covers(&arm7, tree7, 1000);
}

fn paper(file: &str) -> (Scenario, Vec<cobot_track::scenario::ControllerRun>) {
    let mut sc = Scenario::from_file(&root(&format!("scenarios/{file}"))).unwrap();
    let runs = sc.run_all().unwrap();
    (sc, runs)
}

#[test]
fn eq19_holds_with_the_derived_bound_and_fails_with_the_hand_set_one() {
    for file in ["paper_sine.toml", "paper_step.toml"] {
        let (sc, runs) = paper(file);
        let (doc, figs) = analyse(&sc, &runs, &[2.0]).unwrap();
        assert_eq!(figs.len(), 2);
        let pdr = doc["runs"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["controller"] == "PDR")
            .unwrap();
        let hand = pdr["eq19_violation_fraction"]["overall"].as_f64().unwrap();
        assert!(
            hand > 0.1,
            "{file}: the hand-set d is violated on {hand} of the steps"
        );
        let derived = pdr["derived_bound_violation_fraction"]["overall"]
            .as_f64()
            .unwrap();
        assert_eq!(derived, 0.0, "{file}: the derived d along PDR's run");
        let point = &doc["kappa_sweep"][0];
        assert_eq!(
            point["eq19_violation_fraction"]["overall"].as_f64(),
            Some(0.0),
            "{file}"
        );
        let (pred, meas) = (
            point["predicted_ultimate_bound"].as_f64().unwrap(),
            point["measured_final_norm"].as_f64().unwrap(),
        );
        assert!(
            meas.is_finite() && meas <= pred,
            "{file}: measured {meas} vs predicted {pred}"
        );
    }
}

fn sine_with(edit: impl FnOnce(&mut ScenarioConfig)) -> cobot_track::util::error::Result<Scenario> {
    let (mut cfg, dir) = ScenarioConfig::load(&root("scenarios/paper_sine.toml")).unwrap();
    for c in cfg.controllers.iter_mut() {
        if let ControllerConfig::Pdr { bound, .. } = c {
            *bound = BoundSpec::Derived(None);
        }
    }
    edit(&mut cfg);
    cfg.build(&dir)
}

#[test]
fn a_derived_bound_is_recorded_in_the_resolved_scenario_and_reads_back() {
    let sc = sine_with(|_| {}).unwrap();
    let text = sc.resolved_toml().unwrap();
    assert!(
        text.contains("[controllers.bound.derived]") || text.contains("derived"),
        "{text}"
    );
    let back: ScenarioConfig = toml::from_str(&text).unwrap();
    let ControllerConfig::Pdr { bound, .. } = &back.controllers[1] else {
        panic!("PDR is the second controller");
    };
    let BoundSpec::Derived(Some(rec)) = bound else {
        panic!("the derived record is not in the resolved scenario: {bound:?}");
    };
    assert_eq!(rec.bodies.len(), 2);
    // The declared [uncertainty] of paper_sine.toml, not the plant's own +30 % and 0.3 N m.
    assert_eq!(rec.bodies[1].mass_scale, [1.0, 1.6]);
    assert_eq!(rec.joints[0].disturbance, 0.6);
}

#[test]
fn bad_bound_inputs_are_refused_with_a_clear_message() {
    let e = sine_with(|c| c.uncertainty = Some(Default::default()))
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("declared uncertainty is empty") && e.contains("bound"),
        "{e}"
    );
    // Ranges from a [sweep] whose plants carry a payload: not covered.
    let e = sine_with(|c| {
        let (sweep, _) = ScenarioConfig::load(&root("scenarios/paper_sweep.toml")).unwrap();
        c.uncertainty = None;
        c.sweep = sweep.sweep;
        c.plant.perturbation.payload = Some(cobot_track::config::plant::PayloadConfig {
            body: None,
            mass: 0.5,
            offset: [0.2, 0.0, 0.0],
            inertia: [0.0; 3],
        })
    })
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("payload"), "{e}");
    let bad = "name = \"PDR\"\ntype = \"pdr\"\nkp = [1.0]\nkd = [1.0]\ns = [1.0]\nkappa = 1.0\nbound = \"derive\"\n";
    let e = toml::from_str::<ControllerConfig>(bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("\"derived\""), "{e}");
    // The hint names the option as the command line spells it.
    cobot_track::util::opt::spell_options_with(|o| format!("--{}", o.name().replace('_', "-")));
    for ks in [&[1.0, -2.0][..], &[], &[f64::NAN]] {
        let e = check_kappas(ks).unwrap_err().to_string();
        assert!(e.contains("--kappa"), "{e}");
    }
    assert!(check_kappas(&[0.5, 2.0]).is_ok());
}

#[test]
fn the_bound_command_refuses_a_negative_kappa_and_writes_its_files() {
    let tmp = tempfile::tempdir().unwrap();
    let sine = root("scenarios/paper_sine.toml");
    let sine = sine.to_str().unwrap();
    let r = run_in(
        tmp.path(),
        &["bound", sine, "--out", "b", "--kappa", "1,-2"],
    );
    assert_ne!(r.code, 0);
    assert!(r.stderr.contains("--kappa: value 2 = -2"), "{}", r.stderr);
    assert!(!tmp.path().join("b").exists());
    let r = run_in(tmp.path(), &["bound", sine, "--out", "b", "--kappa", "4"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("b/bound.json")).unwrap())
            .unwrap();
    assert_eq!(doc["scenarios"][0]["kappa_sweep"][0]["kappa"], 4.0);
    for f in ["paper_sine_phi_norm.png", "paper_sine_kappa_sweep.svg"] {
        assert!(tmp.path().join("b/figures").join(f).is_file(), "{f}");
    }
    // The output folder is never overwritten without --force.
    let r = run_in(tmp.path(), &["bound", sine, "--out", "b", "--kappa", "4"]);
    assert_ne!(r.code, 0);
}

#[test]
fn without_declared_uncertainty_the_bound_command_checks_eq19_and_skips_the_sweep() {
    // cobot_sine.toml declares neither [uncertainty] nor [sweep]: its PDR's own bound is
    // still checked along the run, and the kappa sweep says why it did not run.
    let tmp = tempfile::tempdir().unwrap();
    let sine = root("scenarios/cobot_sine.toml");
    let r = run_in(tmp.path(), &["bound", sine.to_str().unwrap(), "--out", "b"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("kappa sweep"), "{}", r.stdout);
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("b/bound.json")).unwrap())
            .unwrap();
    let s = &doc["scenarios"][0];
    assert!(s["kappa_sweep"].as_array().unwrap().is_empty());
    assert!(s["kappa_sweep_skipped"]
        .as_str()
        .unwrap()
        .contains("[uncertainty]"));
    let runs = s["runs"].as_array().unwrap();
    assert!(!runs.is_empty(), "{s}");
    for r in runs {
        assert_eq!(r["bound"], "coefficients", "{r}");
        assert!(!r["eq19_violation_fraction"].is_null(), "{r}");
    }
}

#[test]
fn a_diverged_run_is_reported_as_diverged_with_its_time_never_as_a_fraction_alone() {
    // paper_sine at a 10 ms control period: PDRF diverges within 0.1 s, and so do the
    // sweep's PDR with kappa 128.
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root("scenarios/paper_sine.toml"))
        .unwrap()
        .replace("../models/", &format!("{}/", root("models").display()))
        .replace(
            "\"paper_gains.toml\"",
            &format!("\"{}\"", root("scenarios/paper_gains.toml").display()),
        )
        .replacen("control_period = 0.001 ", "control_period = 0.01 ", 1);
    assert!(text.contains("control_period = 0.01 "));
    std::fs::write(tmp.path().join("dv.toml"), text).unwrap();
    let r = run_in(
        tmp.path(),
        &["bound", "dv.toml", "--out", "b", "--kappa", "0.5,128"],
    );
    assert_ne!(r.code, 0, "a diverged run fails the command: {}", r.stdout);
    assert!(r.stderr.contains("diverged"), "{}", r.stderr);
    let line = |what: &str| {
        r.stdout
            .lines()
            .find(|l| l.starts_with(&format!("paper_sine {what}")))
            .unwrap_or_else(|| panic!("no line for {what}: {}", r.stdout))
            .to_string()
    };
    assert!(line("PDRF:").contains("DIVERGED at t = "), "{}", r.stdout);
    assert!(
        line("kappa = 128").contains("DIVERGED at t = "),
        "{}",
        r.stdout
    );
    assert!(!line("PDR:").contains("DIVERGED"), "{}", r.stdout);
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("b/bound.json")).unwrap())
            .unwrap();
    let runs = doc["scenarios"][0]["runs"].as_array().unwrap();
    let pdrf = runs.iter().find(|r| r["controller"] == "PDRF").unwrap();
    assert!(
        pdrf["diverged_at_s"]
            .as_f64()
            .is_some_and(|t| t > 0.0 && t < 1.0),
        "{pdrf}"
    );
    let k128 = &doc["scenarios"][0]["kappa_sweep"][1];
    assert!(k128["diverged"]["time"].as_f64().is_some(), "{k128}");
    assert_eq!(k128["within_prediction"], false, "{k128}");
}
