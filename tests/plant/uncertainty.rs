//! `bound = "derived"` from declared uncertainty: the `[uncertainty]` table, the `[sweep]`
//! fallback, the refusals, the resolved scenario, and the in-range / out-of-range study.

use std::path::Path;

use crate::common::{assert_clean_failure, root, run_in};
use cobot_track::config::controller::{BoundSpec, ControllerConfig};
use cobot_track::config::plant::DisturbanceConfig;
use cobot_track::config::scenario::ScenarioConfig;
use cobot_track::config::uncertainty::UncertaintyConfig;
use cobot_track::control::{DerivedInputs, RobustBound};
use cobot_track::pipeline::uncertainty::uncertainty_study;
use cobot_track::scenario::Scenario;
use cobot_track::util::output::Staging;

/// A bundled scenario with every `pdr` controller switched to `bound = "derived"`, edited.
fn derived(
    file: &str,
    edit: impl FnOnce(&mut ScenarioConfig),
) -> cobot_track::util::error::Result<Scenario> {
    let (mut cfg, dir) = ScenarioConfig::load(&root(&format!("scenarios/{file}"))).unwrap();
    for c in cfg.controllers.iter_mut() {
        if let ControllerConfig::Pdr { bound, .. } = c {
            *bound = BoundSpec::Derived(None);
        }
    }
    edit(&mut cfg);
    cfg.build(&dir)
}

/// d of the scenario's first PDR at a fixed set of states (bits).
fn d_bits(sc: &Scenario) -> Vec<u64> {
    let c = sc
        .config
        .controllers
        .iter()
        .find(|c| matches!(c, ControllerConfig::Pdr { .. }))
        .unwrap();
    let inputs = sc.derived.as_ref().map(|r| DerivedInputs {
        chain: &sc.chain,
        record: r,
    });
    let (_, _, bound) = c.robust_parts(&sc.nominal, "PDR", inputs).unwrap().unwrap();
    assert!(matches!(bound, RobustBound::Derived(_)));
    let mut out = Vec::new();
    let mut d = [0.0; 2];
    for k in 0..20 {
        let x = k as f64 * 0.37 - 3.0;
        let (q, qd, v, a) = ([x, -0.5 * x], [0.3 * x, 1.0], [x.sin(), 0.2], [2.0 * x, -x]);
        bound.eval_into(&q, &qd, &v, &a, &mut d);
        out.extend(d.iter().map(|x| x.to_bits()));
    }
    out
}

#[test]
fn the_derived_d_does_not_depend_on_the_plant_inside_the_declared_ranges() {
    let base = derived("paper_sine.toml", |_| {}).unwrap();
    let moved = derived("paper_sine.toml", |c| {
        let p = &mut c.plant.perturbation;
        p.bodies[0].mass_scale = 0.95; // declared [0.9, 1.2]
        p.bodies[1].mass_scale = 1.55; // declared [1.0, 1.6]
        p.joints[0].damping = Some(0.7); // declared [0.1, 0.8]
        p.joints[1].damping = Some(0.06); // declared [0.05, 0.8]
        if let DisturbanceConfig::Sine { amplitude, .. } = &mut p.disturbance[0] {
            *amplitude = 0.55; // declared [0, 0.6]
        }
    })
    .unwrap();
    assert_eq!(base.derived, moved.derived);
    assert_eq!(d_bits(&base), d_bits(&moved));
    let rec = base.derived.as_ref().unwrap();
    assert_eq!(rec.bodies[1].mass_scale, [1.0, 1.6]);
    assert_eq!(rec.joints[0].damping, [0.1, 0.8]);
    assert_eq!(rec.joints[0].disturbance, 0.6);
    assert_eq!(rec.joints[1].disturbance, 0.1);
}

#[test]
fn without_an_uncertainty_table_the_ranges_come_from_the_sweep() {
    let sc = derived("paper_sweep.toml", |c| assert!(c.uncertainty.is_none())).unwrap();
    let u = sc.config.uncertainty.as_ref().unwrap();
    assert_eq!(u.source.as_deref(), Some("sweep"));
    let rec = sc.derived.as_ref().unwrap();
    // link1: normal(1.05, 0.05) clipped to [0.9, 1.2]; link2: uniform [1.0, 1.6].
    let scale = |i: usize| rec.bodies.iter().find(|b| b.index == i).unwrap().mass_scale;
    assert_eq!(scale(0), [0.9, 1.2]);
    let s1 = scale(1);
    assert!(
        (s1[0] - 1.0).abs() < 1e-12 && (s1[1] - 1.6).abs() < 1e-12,
        "{s1:?}"
    );
    assert_eq!(rec.joints[0].damping, [0.1, 0.8]);
    assert_eq!(rec.joints[1].damping, [0.05, 0.8]);
    assert_eq!(rec.joints[0].disturbance, 0.6);
    // Joint 2's disturbance is not swept: every sample has the declared 0.1 N m.
    assert_eq!(rec.joints[1].disturbance, 0.1);
    // The sweep's own plant values do not enter: moving them leaves d as it is.
    let moved = derived("paper_sweep.toml", |c| {
        c.plant.perturbation.bodies[1].mass_scale = 1.01;
        c.plant.perturbation.joints[0].damping = Some(0.2);
    })
    .unwrap();
    assert_eq!(d_bits(&sc), d_bits(&moved));
}

#[test]
fn a_derived_bound_without_declared_uncertainty_is_refused() {
    let e = derived("paper_sine.toml", |c| {
        c.uncertainty = None;
        c.sweep = None;
    })
    .err()
    .unwrap()
    .to_string();
    assert!(
        e.contains("controllers[1].bound = \"derived\"")
            && e.contains("[uncertainty]")
            && e.contains("mass_scale = [lo, hi]")
            && e.contains("docs/control.md#derived-bound"),
        "{e}"
    );
    assert!(!e.contains('\n'), "{e}");
    // An empty table: d would be zero.
    let e = derived("paper_sine.toml", |c| {
        c.uncertainty = Some(UncertaintyConfig::default())
    })
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("declared uncertainty is empty"), "{e}");
    // A [sweep] the bound cannot cover: a payload, a normal without clipping.
    let e = derived("paper_heldout_ood.toml", |c| c.uncertainty = None)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("[sweep]") && e.contains("payload"), "{e}");
    let e = derived("paper_sweep.toml", |c| {
        c.sweep.as_mut().unwrap().parameters[1].min = None;
    })
    .err()
    .unwrap()
    .to_string();
    assert!(
        e.contains("sweep.parameters[1]") && e.contains("unbounded"),
        "{e}"
    );
}

fn with_table(table: &str) -> String {
    let path = root("scenarios/paper_sine.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let (head, _) = text.split_once("[[uncertainty.bodies]]").unwrap();
    let (_, tail) = text.split_once("\n[reference]").unwrap();
    format!("{head}{table}\n[reference]{tail}")
}

fn build_text(text: &str) -> String {
    let path = root("scenarios/paper_sine.toml");
    match ScenarioConfig::parse(&path, text) {
        Err(e) => e.to_string(),
        Ok(c) => match c.build(&root("scenarios")) {
            Err(e) => e.to_string(),
            Ok(_) => String::new(),
        },
    }
}

#[test]
fn bad_uncertainty_values_are_refused_naming_the_key() {
    let cases = [
        (
            "[[uncertainty.bodies]]\nbody = \"link2\"\nmass_scale = [1.6, 1.0]\n",
            "uncertainty.bodies[0].mass_scale = [1.6, 1]: lo must not exceed hi",
        ),
        (
            "[[uncertainty.bodies]]\nbody = \"link2\"\ninertia_scale = [0.0, 1.0]\n",
            "uncertainty.bodies[0].inertia_scale = [0, 1]: a scale must be > 0",
        ),
        (
            "[[uncertainty.bodies]]\nbody = \"link9\"\nmass_scale = [1.0, 1.1]\n",
            "uncertainty.bodies[0].body = 'link9': not a body",
        ),
        (
            "[[uncertainty.joints]]\njoint = \"joint1\"\n[[uncertainty.joints]]\njoint = \"joint2\"\ndamping = [-0.1, 0.2]\n",
            "uncertainty.joints[1].damping = [-0.1, 0.2]: must be >= 0",
        ),
        (
            "[[uncertainty.joints]]\njoint = \"joint1\"\ndisturbance = [0.0, nan]\n",
            "uncertainty.joints[0].disturbance = [0, NaN]: both ends must be finite",
        ),
        (
            "[[uncertainty.joints]]\njoint = \"joint1\"\nfrictionloss = [0.0, inf]\n",
            "uncertainty.joints[0].frictionloss = [0, inf]",
        ),
        (
            "[[uncertainty.joints]]\njoint = \"elbow\"\ndamping = [0.1, 0.2]\n",
            "uncertainty.joints[0].joint = 'elbow': not a controlled joint",
        ),
        (
            "[[uncertainty.joints]]\njoint = \"joint1\"\ndamping = [0.1, 0.2]\n[[uncertainty.joints]]\njoint = \"joint1\"\n",
            "uncertainty.joints[1].joint = 'joint1' is listed twice",
        ),
        (
            "[[uncertainty.joints]]\njoint = \"joint1\"\ndampin = [0.1, 0.2]\n",
            "dampin",
        ),
        (
            "[[uncertainty.joints]]\njoint = \"joint1\"\ndamping = [0.1]\n",
            "damping",
        ),
        (
            "[[uncertainty.joints]]\njoint = \"joint1\"\ndamping = [0.1, 0.2, 0.3]\n",
            "uncertainty.joints[0].damping: a range is [lo, hi], two numbers; got 3",
        ),
        (
            "[[uncertainty.bodies]]\nbody = \"link2\"\nmass_scale = [1.0, 1e300]\n",
            "uncertainty.bodies[0].mass_scale = [1, 1e300]: each end must be at most 1e9",
        ),
    ];
    for (table, needle) in cases {
        let e = build_text(&with_table(table));
        assert!(e.contains(needle), "{table}: expected '{needle}' in: {e}");
        assert!(!e.contains("panicked"), "{e}");
    }
    // The bundled table itself builds.
    assert_eq!(
        build_text(&std::fs::read_to_string(root("scenarios/paper_sine.toml")).unwrap()),
        ""
    );
}

#[test]
fn a_resolved_scenario_reads_back_to_the_same_ranges_and_d() {
    for file in ["paper_sine.toml", "paper_sweep.toml"] {
        let sc = derived(file, |_| {}).unwrap();
        let text = sc.resolved_toml().unwrap();
        assert!(text.contains("[[uncertainty.bodies]]"), "{file}: {text}");
        let back = ScenarioConfig::parse(Path::new("resolved.toml"), &text).unwrap();
        assert_eq!(back.uncertainty, sc.config.uncertainty, "{file}");
        let ControllerConfig::Pdr {
            bound: BoundSpec::Derived(Some(rec)),
            ..
        } = &back.controllers[1]
        else {
            panic!("{file}: PDR's derived record is not in the resolved scenario");
        };
        assert_eq!(Some(rec), sc.derived.as_ref(), "{file}");
        let again = back.build(&sc.dir).unwrap();
        assert_eq!(again.derived, sc.derived, "{file}");
        assert_eq!(d_bits(&again), d_bits(&sc), "{file}");
    }
}

#[test]
fn coefficient_bounds_run_the_same_with_or_without_an_uncertainty_table() {
    let (cfg, dir) = ScenarioConfig::load(&root("scenarios/paper_sine.toml")).unwrap();
    assert!(cfg.uncertainty.is_some());
    let mut bare = cfg.clone();
    bare.uncertainty = None;
    let pdr = |c: &ScenarioConfig| {
        let mut sc = c.build(&dir).unwrap();
        let r = sc.run_controller(1).unwrap();
        assert_eq!(r.name, "PDR");
        (r.log.q, r.log.tau)
    };
    let (a, b) = (pdr(&cfg), pdr(&bare));
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.0), bits(&b.0));
    assert_eq!(bits(&a.1), bits(&b.1));
}

/// paper_sine with absolute paths and a shorter run, written into `dir`.
fn short_sine(dir: &Path, duration: f64) -> std::path::PathBuf {
    short("paper_sine.toml", dir, duration)
}

/// A bundled scenario with absolute paths and a shorter run, written into `dir`.
fn short(file: &str, dir: &Path, duration: f64) -> std::path::PathBuf {
    let text = std::fs::read_to_string(root(&format!("scenarios/{file}"))).unwrap();
    let models = root("models");
    let gains = root("scenarios/paper_gains.toml");
    let text = text
        .replace("\"../models/", &format!("\"{}/", models.display()))
        .replace("\"paper_gains.toml\"", &format!("\"{}\"", gains.display()))
        .replace("duration = 10.0", &format!("duration = {duration}"))
        .replace("steady_state_window = 2.0", "steady_state_window = 0.5");
    let p = dir.join(format!("odd name [{file}]"));
    std::fs::write(&p, text).unwrap();
    p
}

fn study_at(threads: usize, scenario: &Path, out: &Path, plants: usize) -> (String, String) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let staging = Staging::new(out, false).unwrap();
    pool.install(|| uncertainty_study(&staging, "u/", scenario, plants))
        .unwrap();
    let dir = staging.commit().unwrap();
    (
        std::fs::read_to_string(dir.join("u/uncertainty.json")).unwrap(),
        std::fs::read_to_string(dir.join("u/uncertainty.md")).unwrap(),
    )
}

#[test]
fn in_range_plants_keep_eq19_and_out_of_range_plants_break_it_at_any_thread_count() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = short_sine(tmp.path(), 3.0);
    let (json1, md1) = study_at(1, &sc, &tmp.path().join("a"), 12);
    let (json2, md2) = study_at(2, &sc, &tmp.path().join("b"), 12);
    assert_eq!(json1, json2);
    assert_eq!(md1, md2);
    let doc: serde_json::Value = serde_json::from_str(&json1).unwrap();
    let s = &doc["summary"];
    let (inr, out) = (&s["in_range"], &s["out_of_range"]);
    assert_eq!(inr["plants"], 12);
    assert_eq!(out["plants"], 12);
    // Inside the declared box the bound holds on every step of every plant, and the
    // measured final |phi| is within the predicted ultimate bound.
    assert_eq!(inr["max_violation_fraction"].as_f64(), Some(0.0), "{s}");
    assert_eq!(
        inr["within_prediction_where_in_force"].as_f64(),
        Some(1.0),
        "{s}"
    );
    // Outside it, some plants break it (measured: 5 of 12 at 3 s, 48.8 % of steps at worst).
    let broken = out["plants_with_violation"].as_f64().unwrap();
    assert!(broken >= 0.2, "{s}");
    assert!(
        out["max_violation_fraction"].as_f64().unwrap() > 0.01,
        "{s}"
    );
    // Every out-of-range plant lies outside the declared box in some value.
    let u = &doc["uncertainty"];
    for p in doc["sets"]["out_of_range"]["plants"].as_array().unwrap() {
        let v = &p["values"];
        let outside = (0..2).any(|b| {
            let r = &u["bodies"][b]["mass_scale"];
            let x = v[format!("body.link{}.mass_scale", b + 1)]
                .as_f64()
                .unwrap();
            x < r[0].as_f64().unwrap() || x > r[1].as_f64().unwrap()
        }) || (0..2).any(|j| {
            ["damping", "disturbance"].iter().any(|f| {
                let r = &u["joints"][j][f];
                let x = v[format!("joint.joint{}.{f}", j + 1)].as_f64().unwrap();
                x < r[0].as_f64().unwrap() || x > r[1].as_f64().unwrap()
            })
        });
        assert!(outside, "{p}");
    }
    assert!(
        md1.contains("| in range | 12 | 0.0 % | 0.0 % | 0.0 % |"),
        "{md1}"
    );
}

#[test]
fn the_study_command_refuses_bad_counts_and_existing_folders() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = short_sine(tmp.path(), 1.0);
    let sc = sc.to_str().unwrap();
    for n in ["0", "10001"] {
        let r = run_in(
            tmp.path(),
            &["study", "uncertainty", sc, "--out", "o", "--plants", n],
        );
        assert_clean_failure(&r, &format!("--plants {n}"));
        assert!(!tmp.path().join("o").exists());
    }
    std::fs::create_dir(tmp.path().join("o")).unwrap();
    std::fs::write(tmp.path().join("o/mine.txt"), "keep").unwrap();
    let r = run_in(
        tmp.path(),
        &["study", "uncertainty", sc, "--out", "o", "--plants", "1"],
    );
    assert_ne!(r.code, 0, "{}", r.stdout);
    assert_eq!(
        std::fs::read_to_string(tmp.path().join("o/mine.txt")).unwrap(),
        "keep"
    );
    // A scenario without declared uncertainty.
    let text = std::fs::read_to_string(root("scenarios/paper_step.toml")).unwrap();
    let (head, _) = text.split_once("[[uncertainty.bodies]]").unwrap();
    let (_, tail) = text.split_once("\n[reference]").unwrap();
    let bare = tmp.path().join("bare.toml");
    let models = root("models");
    let body = format!("{head}\n[reference]{tail}")
        .replace("\"../models/", &format!("\"{}/", models.display()))
        .replace(
            "\"paper_gains.toml\"",
            &format!("\"{}\"", root("scenarios/paper_gains.toml").display()),
        );
    std::fs::write(&bare, body).unwrap();
    let r = run_in(
        tmp.path(),
        &[
            "study",
            "uncertainty",
            bare.to_str().unwrap(),
            "--out",
            "p",
            "--plants",
            "1",
        ],
    );
    assert_clean_failure(&r, "[uncertainty]");
    assert!(!tmp.path().join("p").exists());
}

#[test]
fn the_study_takes_the_box_of_a_sweep_without_an_uncertainty_table() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = short("paper_sweep.toml", tmp.path(), 1.0);
    let staging = Staging::new(&tmp.path().join("o"), false).unwrap();
    let s = uncertainty_study(&staging, "", &sc, 3).unwrap();
    assert_eq!(s.source, "sweep");
    assert_eq!(s.in_range.plants, 3);
    assert_eq!(s.in_range.max_violation_fraction, 0.0, "{s:?}");
    staging.commit().unwrap();
    assert!(tmp.path().join("o/uncertainty.md").is_file());
}
