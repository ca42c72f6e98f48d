//! The reproduction's held-out sets: the out-of-distribution set is wider than and off the
//! in-distribution one, a CSV row reruns as a stand-alone scenario with the same numbers
//! (`study heldout-plant`), the baselines are judged in PDRF's place and the held-out
//! references recorded per plant, and bad requests fail cleanly without touching any file.

use crate::common::{assert_clean_failure, root, run};
use cobot_track::config::learning::GainsFile;
use cobot_track::study::verdicts::{held_out, held_out_csv, Extras, HeldOutSet, PaperConfigs};

fn set(name: &str, file: &str) -> HeldOutSet {
    HeldOutSet::load(
        name,
        &root(&format!("scenarios/{file}")),
        &Default::default(),
    )
    .unwrap()
}

#[test]
fn the_out_of_distribution_ranges_are_twice_as_wide_and_off_the_learning_plant() {
    let id = set("in", "paper_sweep.toml");
    let ood = set("ood", "paper_heldout_ood.toml");
    let range = |s: &HeldOutSet, target: &str| {
        let draws: Vec<f64> = (0..400)
            .map(|i| {
                let k = s.sweep.parameters.iter().position(|p| p.target == target);
                s.sweep.draw(i)[k.unwrap_or_else(|| panic!("{target} not swept"))]
            })
            .collect();
        let lo = draws.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = draws.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    };
    // The learning plant (paper_learn.toml): m2 x 1.3, damping 0.4, disturbance 0.3 N m.
    for (target, learning) in [
        ("body.link2.mass_scale", 1.3),
        ("joint.joint1.damping", 0.4),
        ("joint.joint2.damping", 0.4),
        ("disturbance.0.amplitude", 0.3),
    ] {
        let (a, b) = range(&id, target);
        let (c, d) = range(&ood, target);
        assert!(d - c >= 1.9 * (b - a), "{target}: {c}-{d} vs {a}-{b}");
        assert!(
            ((c + d) / 2.0 - learning).abs() > 0.2 * (d - c),
            "{target} centred"
        );
    }
    assert!(!id.has_random_stream() && ood.has_random_stream());
    // The set gives the physics; the scenario keeps its own timing and sampling.
    let cfgs = PaperConfigs::load(&root("scenarios")).unwrap();
    let hw = cobot_track::study::margins::hardware_like(&cfgs.step.0);
    let values = ood.sweep.draw(5);
    let c = ood.on_plant(&hw, 5, &values).unwrap();
    assert_eq!(c.plant.sampling.delay, Some(0.001));
    assert_eq!(c.plant.control_period, hw.plant.control_period);
    assert!(c.plant.perturbation.payload.is_some());
}

#[test]
fn a_held_out_row_reruns_as_a_stand_alone_scenario_with_the_same_numbers() {
    let cfgs = PaperConfigs::load(&root("scenarios")).unwrap();
    let ood = set("out_of_distribution", "paper_heldout_ood.toml");
    let text = std::fs::read_to_string(root("scenarios/paper_gains.toml")).unwrap();
    let gains: GainsFile = toml::from_str(&text).unwrap();
    let records = held_out(&cfgs, &ood, &gains.final_gains, 3, &Extras::default()).unwrap();
    let csv = held_out_csv(&ood, &records, &[]);
    assert_eq!(csv.lines().count(), 4);
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("plant2.toml");
    let f = file.to_str().unwrap();
    let w = run(&[
        "study",
        "heldout-plant",
        "scenarios/paper_heldout_ood.toml",
        "2",
        "--on",
        "scenarios/paper_step.toml",
        "--out",
        f,
    ]);
    assert_eq!(w.code, 0, "{}", w.stderr);
    let text = std::fs::read_to_string(&file).unwrap();
    assert!(
        text.contains(&format!("seed = {}", records[2].seed)),
        "{text}"
    );
    // Rerun from another folder: the written scenario holds absolute paths.
    let out = tmp.path().join("run");
    let r = crate::common::run_in(
        tmp.path(),
        &["run", "plant2.toml", "--out", out.to_str().unwrap()],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let metric = |k: &str| records[2].metrics.iter().find(|(n, _)| n == k).unwrap().1;
    let mut compared = 0;
    for c in ["PD", "PDR", "PDRF"] {
        for j in 0..2 {
            let got = m["controllers"][c]["joints"][j]["ss_max_abs_deg"]
                .as_f64()
                .unwrap();
            let want = metric(&format!("step_{c}_j{}_ss_max_abs_deg", j + 1));
            assert_eq!(got.to_bits(), want.to_bits(), "{c} joint {}", j + 1);
            compared += 1;
        }
    }
    assert_eq!(compared, 6);
    // The file is never replaced.
    let before = std::fs::read(&file).unwrap();
    let again = run(&[
        "study",
        "heldout-plant",
        "scenarios/paper_heldout_ood.toml",
        "1",
        "--on",
        "scenarios/paper_step.toml",
        "--out",
        f,
    ]);
    assert_clean_failure(&again, "exists");
    assert_eq!(std::fs::read(&file).unwrap(), before);
}

#[test]
fn bad_held_out_requests_fail_cleanly() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("x.toml");
    let o = out.to_str().unwrap();
    let cases: [(&[&str], &str); 3] = [
        (
            &[
                "scenarios/paper_step.toml",
                "0",
                "--on",
                "scenarios/paper_step.toml",
            ],
            "no [sweep]",
        ),
        (
            &[
                "scenarios/paper_sweep.toml",
                "99999999999",
                "--on",
                "scenarios/paper_step.toml",
            ],
            "at most",
        ),
        (
            &[
                "scenarios/paper_sweep.toml",
                "0",
                "--on",
                "scenarios/missing.toml",
            ],
            "missing.toml",
        ),
    ];
    for (args, needle) in cases {
        let mut a = vec!["study", "heldout-plant"];
        a.extend_from_slice(args);
        a.extend_from_slice(&["--out", o]);
        assert_clean_failure(&run(&a), needle);
        assert!(!out.exists(), "{args:?} left a file");
    }
}

#[test]
fn a_baseline_with_the_learned_gains_is_judged_exactly_as_pdrf() {
    // With the box's corner at the learned gains, PDR_corner is PDRF's law with PDRF's
    // gains: the same runs, so the same verdicts and metrics, bit for bit.
    let cfgs = PaperConfigs::load(&root("scenarios")).unwrap();
    let ood = set("out_of_distribution", "paper_heldout_ood.toml");
    let text = std::fs::read_to_string(root("scenarios/paper_gains.toml")).unwrap();
    let g: GainsFile = toml::from_str(&text).unwrap();
    let learned = g.final_gains;
    let hi: Vec<f64> = (0..2)
        .flat_map(|j| [learned.kp[j], learned.kd[j]])
        .collect();
    let b =
        cobot_track::study::baselines::baselines(&learned, &hi, &[1.0, 0.2], &cfgs.sine.0).unwrap();
    let (dir, quintic) = (root("scenarios"), "paper_quintic.toml");
    let (qc, qd) = cobot_track::config::scenario::ScenarioConfig::load(&dir.join(quintic)).unwrap();
    let extras = Extras {
        baselines: b.controllers.clone(),
        references: vec![("quintic".into(), qc, qd)],
    };
    let records = held_out(&cfgs, &ood, &learned, 2, &extras).unwrap();
    let metric = |r: &cobot_track::study::verdicts::PlantRecord, k: &str| {
        r.metrics
            .iter()
            .find(|(n, _)| n == k)
            .unwrap_or_else(|| panic!("no {k}"))
            .1
    };
    for r in &records {
        assert_eq!(r.baseline_verdicts.len(), 3);
        // Claims 2 to 5: PDR_corner's verdicts are PDRF's.
        assert_eq!(r.baseline_verdicts[0][1..], r.verdicts[1..]);
        for k in [
            "sine_{}_j1_ss_max_abs_deg",
            "step_{}_effort",
            "quintic_{}_j2_rmse_deg",
        ] {
            let (a, c) = (k.replace("{}", "PDRF"), k.replace("{}", "PDR_corner"));
            assert_eq!(metric(r, &a).to_bits(), metric(r, &c).to_bits(), "{k}");
        }
        // Computed torque at the matched bandwidth is another controller.
        assert_ne!(
            metric(r, "sine_CT_matched_j1_ss_max_abs_deg"),
            metric(r, "sine_PDRF_j1_ss_max_abs_deg")
        );
    }
    let csv = held_out_csv(&ood, &records, &cobot_track::study::baselines::NAMES);
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert!(header.contains(&"PDR_corner_claim3_reading1"), "{header:?}");
    assert!(!header.contains(&"PDR_corner_claim1"));
    // Claim 1's "converged" needs a learning run on the plant: no column claims it.
    assert!(header.contains(&"claim1_reading1") && !header.contains(&"claim1_reading2"));
    assert!(csv
        .lines()
        .skip(1)
        .all(|l| l.split(',').count() == header.len()));
}
