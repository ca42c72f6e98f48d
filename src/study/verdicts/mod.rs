//! How far the claims' verdicts carry: on held-out plants, and under the choices the paper
//! leaves open (docs/metrics.md#held-out-plants-and-sensitivity).
//!
//! - **Held-out plants.** Plant `i` of the held-out set is sample `i` of the `[sweep]` of
//!   `paper_sweep.toml` (its values from the sweep seed, its plant seed
//!   `seeds::sample_seed(sweep.seed, i)`), applied to the step, sine and learning scenarios.
//!   The learned gains are judged there without re-learning; [`check_disjoint`] refuses a
//!   held-out plant seed that a learning run also used. Claim 1 is judged per plant as
//!   "the learned gains' cost is at most 20 % of the nominal gains' cost"; claims 2 to 5 by
//!   their own criteria.
//! - **Sensitivity.** Each [`Variant`] edits the three paper scenarios (never the learner),
//!   re-learns and re-judges the claims on the nominal plant.
//!
//! Plants and variants run in parallel on the current rayon pool; results are collected in
//! order, so they are identical at any thread count.

mod held_out;
mod learn;
mod sensitivity;

pub(crate) use held_out::{baseline_fractions, judge_runs, with_extras, JUDGED, NOT_JUDGED};
pub use held_out::{fractions, held_out, held_out_csv, Extras, HeldOutSet, PlantRecord};
#[cfg(test)]
use learn::with_gains;
pub(crate) use learn::{check_disjoint, held_out_seeds, learning_seeds};
pub use learn::{learn, PaperConfigs};
pub use sensitivity::{apply, sensitivity, variants, Edit, Stop};
pub(crate) use sensitivity::{
    set_torque_limits, starts_from_baseline, Variant, VariantOutcome, HARDWARE_VARIANT,
    PAPER_JOINTS,
};

/// Held-out plants the reproduction evaluates.
pub(crate) const HELD_OUT_PLANTS: usize = 200;

/// The controllers the claims compare (computed torque is left out of the held-out runs).
const CLAIMED: [&str; 3] = ["PD", "PDR", "PDRF"];

/// The torque limits of the "realistic limits" variant and claim 4's limited runs [N m],
/// joint 1 then joint 2 (docs/metrics.md#held-out-plants-and-sensitivity says why).
pub(crate) const TORQUE_LIMITS: [f64; 2] = [50.0, 15.0];

#[cfg(test)]
mod tests {
    use std::collections::BTreeSet;
    use std::path::Path;

    use super::learn::run;
    use super::sensitivity::{continued_learning, finish_learning, seeds_unused};
    use super::*;
    use crate::config::scenario::ScenarioConfig;
    use crate::learning::Learner;
    use crate::scenario::ControllerRun;

    fn paper() -> PaperConfigs {
        PaperConfigs::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")).unwrap()
    }

    #[test]
    fn written_in_gains_run_like_the_gains_file() {
        let cfgs = paper();
        let text = std::fs::read_to_string(cfgs.sine.1.join("paper_gains.toml")).unwrap();
        let file: crate::config::learning::GainsFile = toml::from_str(&text).unwrap();
        let from_file = run(&cfgs.sine.0, &cfgs.sine.1, "sine").unwrap();
        let inline = run(
            &with_gains(&cfgs.sine.0, &file.final_gains, &CLAIMED),
            &cfgs.sine.1,
            "sine",
        )
        .unwrap();
        let pick = |runs: &[ControllerRun]| {
            runs.iter()
                .find(|r| r.name == "PDRF")
                .unwrap()
                .metrics
                .clone()
        };
        assert_eq!(pick(&from_file), pick(&inline));
        assert_eq!(inline.len(), 3, "computed torque is left out");
    }

    #[test]
    fn held_out_seeds_are_disjoint_from_the_learning_seeds() {
        let cfgs = paper();
        let sweep_path = cfgs.sine.1.join("paper_sweep.toml");
        let (sw, _) = ScenarioConfig::load(&sweep_path).unwrap();
        let sweep = sw.sweep.unwrap();
        let held = held_out_seeds(&sweep, HELD_OUT_PLANTS);
        assert_eq!(held.iter().collect::<BTreeSet<_>>().len(), HELD_OUT_PLANTS);
        let mut learning = learning_seeds(&cfgs.learn.0);
        for v in variants() {
            let mut c = cfgs.clone();
            apply(&mut c, &v.edit).unwrap();
            learning.extend(learning_seeds(&c.learn.0));
        }
        assert!(learning.contains(&1) && learning.contains(&2) && learning.contains(&3));
        check_disjoint(&held, &learning).unwrap();
        // A learning run on held-out plant 5's seed is refused, naming the plant.
        learning.insert(held[4]);
        let e = check_disjoint(&held, &learning).unwrap_err().to_string();
        assert!(e.contains("held-out plant 5"), "{e}");
        // With vary_seed, every iteration's seed counts.
        let mut lc = cfgs.learn.0.clone();
        lc.learning.as_mut().unwrap().vary_seed = true;
        assert_eq!(learning_seeds(&lc).len(), 501);
    }

    #[test]
    fn held_out_fractions_are_the_same_on_one_and_two_threads() {
        let cfgs = paper();
        let set = HeldOutSet::load(
            "ood",
            &cfgs.sine.1.join("paper_heldout_ood.toml"),
            &Default::default(),
        )
        .unwrap();
        let text = std::fs::read_to_string(cfgs.sine.1.join("paper_gains.toml")).unwrap();
        let file: crate::config::learning::GainsFile = toml::from_str(&text).unwrap();
        let on = |t: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .unwrap()
                .install(|| {
                    held_out(&cfgs, &set, &file.final_gains, 4, &Extras::default()).unwrap()
                })
        };
        let (a, b) = (on(1), on(2));
        // Bit for bit (the CSV writes every number in round-trip form; NaN != NaN).
        assert_eq!(held_out_csv(&set, &a, &[]), held_out_csv(&set, &b, &[]));
        assert_eq!(fractions(&a), fractions(&b));
        let f = fractions(&a);
        // Claims 1 to 5 with 2, 1, 2, 3 and 2 readings beside the verdict.
        let widths: Vec<usize> = f.iter().map(Vec::len).collect();
        assert_eq!(widths, [3, 2, 3, 4, 3]);
        assert!(f
            .iter()
            .flatten()
            .all(|h| h.as_ref().is_some_and(|h| h.n == 4)));
        // One CSV row per plant, the seed representable in TOML, a column per parameter.
        let csv = held_out_csv(&set, &a, &[]);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 5);
        let header: Vec<&str> = lines[0].split(',').collect();
        assert_eq!(&header[..3], ["index", "seed", "body.link2.mass_scale"]);
        assert!(header.contains(&"payload.mass") && header.contains(&"claim4_reading3"));
        for (r, line) in a.iter().zip(&lines[1..]) {
            assert!(r.seed <= i64::MAX as u64);
            assert_eq!(line.split(',').count(), header.len());
        }
        assert!(set.has_random_stream());
    }

    #[test]
    fn variants_continued_from_the_baseline_learn_what_they_would_from_scratch() {
        let mut base = paper();
        let l = base.learn.0.learning.as_mut().unwrap();
        l.iterations = 12;
        base.learn.0.duration = 0.5;
        base.learn.0.metrics.steady_state_window = None;
        let sc = base.learn.0.build(&base.learn.1).unwrap();
        let baseline = finish_learning(Learner::new(sc).unwrap(), &|| false).unwrap();
        let sc = base.learn.0.build(&base.learn.1).unwrap();
        let mut learner = Learner::new(sc).unwrap();
        while learner.done() < 12 {
            learner.step().unwrap();
        }
        let cp = learner.checkpoint();
        assert_eq!(learner.rows(), &baseline.0[..]);
        assert!(seeds_unused(&base));
        for edit in [Edit::Seed(7), Edit::Iterations(2.0), Edit::Iterations(0.5)] {
            let v = Variant {
                name: format!("{edit:?}"),
                edit: edit.clone(),
            };
            let mut cfgs = base.clone();
            apply(&mut cfgs, &v.edit).unwrap();
            let continued = continued_learning(&cfgs, &v, &base, Some(&cp), &|| false).unwrap();
            // Fewer iterations than the baseline: learned from scratch.
            assert_eq!(
                continued.is_some(),
                edit != Edit::Iterations(0.5),
                "{edit:?}"
            );
            let Some((rows, gains)) = continued else {
                continue;
            };
            let (rows0, gains0) = learn(&cfgs.learn.0, &cfgs.learn.1, &|| false).unwrap();
            assert_eq!(format!("{rows:?}"), format!("{rows0:?}"), "{edit:?}");
            assert_eq!(format!("{gains:?}"), format!("{gains0:?}"), "{edit:?}");
            let want = if edit == Edit::Seed(7) { 12 } else { 24 };
            assert_eq!(rows.len(), want);
        }
        // A plant that draws random numbers: its seed matters, and nothing is reused.
        let mut noisy = base.clone();
        noisy.sine.0.plant.perturbation.sensor_noise =
            Some(crate::sim::config::SensorNoiseConfig {
                q_std: vec![1e-4; 2],
                qd_std: vec![1e-3; 2],
            });
        assert!(!seeds_unused(&noisy));
    }

    #[test]
    fn edits_change_what_they_name() {
        let base = paper();
        let mut c = base.clone();
        apply(&mut c, &Edit::GainMaxScale(2.0)).unwrap();
        assert_eq!(
            c.learn.0.learning.as_ref().unwrap().es.max,
            vec![4000.0, 400.0, 1000.0, 100.0]
        );
        let mut c = base.clone();
        apply(&mut c, &Edit::Iterations(0.5)).unwrap();
        assert_eq!(c.learn.0.learning.as_ref().unwrap().iterations, 250);
        let mut c = base.clone();
        apply(&mut c, &Edit::TorqueLimits(vec![50.0, 15.0])).unwrap();
        for s in [&c.learn.0, &c.step.0, &c.sine.0] {
            let lims: Vec<_> = s
                .plant
                .perturbation
                .joints
                .iter()
                .map(|j| j.torque_limit)
                .collect();
            assert_eq!(lims, vec![Some(50.0), Some(15.0)]);
        }
        let mut c = base.clone();
        apply(&mut c, &Edit::FromRest).unwrap();
        assert_eq!(c.learn.0.initial.as_ref().unwrap().qd, vec![0.0, 0.0]);
        assert_eq!(
            c.step.0.fingerprint(),
            base.step.0.fingerprint(),
            "the comparisons are untouched"
        );
        let mut c = base.clone();
        apply(&mut c, &Edit::HardwareLike).unwrap();
        for s in [&c.learn.0, &c.step.0, &c.sine.0] {
            assert_eq!(s.plant.control_period, Some(0.001));
            assert_eq!(s.plant.sampling.delay, Some(0.001));
            assert!(s.plant.sampling.encoder_counts.is_some());
        }
        assert!(variants().iter().any(|v| v.name == HARDWARE_VARIANT));
    }
}
