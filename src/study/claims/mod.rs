//! The five claims of the paper (docs/metrics.md#paper-claims), measured on the MuJoCo plant.
//!
//! Each claim's test is stated in `criterion`; thresholds the paper leaves vague are fixed
//! here and written down: "falls fast at first" = at least half of the total fall within the
//! first fifth of the iterations; "very low" = at most 20 % of the first cost; "flattens" =
//! the median cost of the last tenth of the iterations within 10 % of the tenth before;
//! "not much more effort" = at most 50 % more than PDR's, measured from 0.5 s on (the
//! start-up transient is reported beside); claim 5's unprinted unit is read as degrees (the
//! paper's step is given in degrees) with radians reported beside.
//!
//! Besides the verdict on the nominal plant (`holds`), a claim carries the fraction of
//! held-out plants on which it holds (`held_out`, with a 95 % Wilson interval) and its
//! verdict under each variant of the choices the paper leaves open (`sensitivity`); both are
//! filled in by the reproduction (`crate::study::verdicts`).

mod checks;
mod evaluate;
mod record;

pub use checks::{effort_split, flattening};
pub use evaluate::{
    evaluate, reading_verdicts, verdicts, Evidence, CLAIM_1_HELD_OUT_TEST, NOT_JUDGED_HELD_OUT,
};
pub use record::{sig3, wilson, Claim, HeldOut, Reading, VariantVerdict};

/// Where claim 4 splits a run: the start-up transient before, the tracking after [s].
pub(crate) const START_UP_S: f64 = 0.5;

/// The end window of claim 4's third reading [s]: the last seconds of the run.
pub(crate) const LAST_S: f64 = 2.0;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::metrics::JointMetrics;
    use crate::closed_loop::{Divergence, RunLog};
    use crate::learning::LearnRow;
    use crate::scenario::ControllerRun;

    fn close(a: [f64; 2], b: [f64; 2]) -> bool {
        (a[0] - b[0]).abs() < 5e-7 && (a[1] - b[1]).abs() < 5e-7
    }

    #[test]
    fn wilson_matches_hand_computed_intervals() {
        // (p + z^2/2n +- z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n), z = 1.959964, by hand.
        assert!(close(wilson(0, 10), [0.0, 0.277533]), "{:?}", wilson(0, 10));
        assert!(
            close(wilson(10, 10), [0.722467, 1.0]),
            "{:?}",
            wilson(10, 10)
        );
        assert!(
            close(wilson(5, 10), [0.236593, 0.763407]),
            "{:?}",
            wilson(5, 10)
        );
        assert!(
            close(wilson(150, 200), [0.685659, 0.804918]),
            "{:?}",
            wilson(150, 200)
        );
        assert!(
            close(wilson(1, 200), [0.000883, 0.027774]),
            "{:?}",
            wilson(1, 200)
        );
        let h = HeldOut::from_counts(150, 200).unwrap();
        assert_eq!((h.fraction, h.holds, h.n), (0.75, 150, 200));
        assert!(HeldOut::from_counts(0, 0).is_none());
    }

    #[test]
    fn three_significant_digits() {
        let cases = [
            (2219.4, "2220"),
            (0.036512, "0.0365"),
            (80.54, "80.5"),
            (1.0, "1.00"),
            (0.00495, "0.00495"),
            (-6.799, "-6.80"),
            (0.0, "0"),
            (f64::INFINITY, "inf"),
        ];
        for (x, want) in cases {
            assert_eq!(sig3(x), want, "{x}");
        }
    }

    fn rows(costs: &[f64]) -> Vec<LearnRow> {
        costs
            .iter()
            .enumerate()
            .map(|(i, c)| LearnRow {
                iteration: i as u64 + 1,
                cost: *c,
                diverged: false,
                gains: vec![],
                signal: 0.0,
                highpass: 0.0,
                theta: vec![],
                gradient: vec![],
                tracking: None,
                effort: None,
            })
            .collect()
    }

    fn claim1(costs: &[f64]) -> Claim {
        let r = rows(costs);
        evaluate(&Evidence {
            learning: &r,
            step: &[],
            sine: &[],
            sine_limited: None,
        })
        .remove(0)
    }

    #[test]
    fn claim_1_needs_a_low_early_fall_and_a_flat_end() {
        // Falls to 1 % by iteration 20 of 100 and stays there: holds.
        let flat: Vec<f64> = (0..100)
            .map(|i| {
                if i < 20 {
                    1.0 - 0.0495 * i as f64
                } else {
                    0.01
                }
            })
            .collect();
        let c = claim1(&flat);
        assert!(c.holds, "{}", c.summary);
        assert_eq!(c.measured["last_tenth_median_change"], 0.0);
        // The same fall, but still halving every tenth at the end: the cost has not flattened.
        let falling: Vec<f64> = (0..100)
            .map(|i| {
                if i < 20 {
                    1.0 - 0.0495 * i as f64
                } else {
                    0.01 * 0.5f64.powf((i - 20) as f64 / 10.0)
                }
            })
            .collect();
        let c = claim1(&falling);
        assert!(!c.holds, "{}", c.summary);
        assert!(
            c.summary.contains("50.0 % from the tenth before"),
            "{}",
            c.summary
        );
        // A slow, late fall: fails the "fast at first" part.
        let late: Vec<f64> = (0..100).map(|i| if i < 80 { 1.0 } else { 0.01 }).collect();
        assert!(!claim1(&late).holds);
        // Missing runs: claims 2 to 5 do not hold and say why.
        let all = evaluate(&Evidence {
            learning: &[],
            step: &[],
            sine: &[],
            sine_limited: None,
        });
        assert!(all.iter().all(|c| !c.holds));
        assert!(all[1].summary.contains("missing"), "{}", all[1].summary);
    }

    /// A two-joint run of 3 s at 10 ms with torque `tau` on both joints and the given
    /// steady-state max and mean |e| [deg] and settling time; diverged at `diverged` s.
    fn run(name: &str, tau: f64, e: [f64; 3], diverged: Option<f64>) -> ControllerRun {
        let mut log = RunLog::new(2);
        for k in 0..300 {
            log.t.push(k as f64 * 0.01);
            for v in [&mut log.q, &mut log.qd, &mut log.q_ref, &mut log.qd_ref] {
                v.extend([0.0, 0.0]);
            }
            log.tau.extend([tau, tau]);
            log.tau_cmd.extend([tau, tau]);
            log.lyapunov.push(None);
        }
        let m = JointMetrics {
            rmse_deg: e[0],
            rmse_rad: e[0].to_radians(),
            max_abs_deg: e[0],
            max_abs_rad: e[0].to_radians(),
            ss_mean_abs_deg: e[1],
            ss_mean_abs_rad: e[1].to_radians(),
            ss_max_abs_deg: e[0],
            ss_max_abs_rad: e[0].to_radians(),
            iae: 0.0,
            itae: 0.0,
            settling_time_s: Some(e[2]),
            rise_time_s: None,
            overshoot_pct: None,
            effort: tau * tau * 3.0,
            peak_torque: tau,
            saturation_time_s: 0.0,
        };
        ControllerRun {
            name: name.into(),
            log,
            diverged: diverged.map(|time| Divergence {
                time,
                reason: "joint 1 beyond the angle limit".into(),
            }),
            warnings: Vec::new(),
            metrics: vec![m.clone(), m],
        }
    }

    /// PD, PDR and PDRF runs on which claims 2 to 5 hold; PDRF diverged at `pdrf_diverged`.
    fn trio_runs(pdrf_diverged: Option<f64>) -> Vec<ControllerRun> {
        vec![
            run("PD", 1.0, [0.1, 0.05, 2.0], None),
            run("PDR", 1.0, [0.02, 0.01, 1.0], None),
            run("PDRF", 1.1, [0.01, 0.005, 0.5], pdrf_diverged),
        ]
    }

    fn judged(runs: &[ControllerRun]) -> Vec<Claim> {
        evaluate(&Evidence {
            learning: &[],
            step: runs,
            sine: runs,
            sine_limited: None,
        })
    }

    #[test]
    fn a_claim_whose_judged_run_diverged_does_not_hold_and_says_when() {
        let ok = judged(&trio_runs(None));
        for c in &ok[1..] {
            assert!(c.holds, "claim {}: {}", c.id, c.summary);
            assert!(c.diverged_at_s.is_empty());
            assert!(serde_json::to_value(c)
                .unwrap()
                .get("diverged_at_s")
                .is_none());
        }
        // The same numbers, but PDRF diverged at 1 ms: claims 2 to 5 do not hold under any
        // reading, whatever the partial run's metrics say.
        let bad = judged(&trio_runs(Some(0.001)));
        for c in &bad[1..] {
            assert!(!c.holds, "claim {}: {}", c.id, c.summary);
            assert!(c.readings.iter().all(|r| !r.holds), "claim {}", c.id);
            assert!(
                c.summary
                    .starts_with("PDRF DIVERGED at t = 0.0010 s on the "),
                "claim {}: {}",
                c.id,
                c.summary
            );
            let json = serde_json::to_value(c).unwrap();
            let comparison = if matches!(c.id, 2 | 5) {
                "step"
            } else {
                "sine"
            };
            assert_eq!(
                json["diverged_at_s"][comparison]["PDRF"], 0.001,
                "claim {}: {json}",
                c.id
            );
            assert_eq!(json["holds"], false);
        }
        let md = crate::present::tables::claims_markdown(&bad);
        assert!(md.contains("PDRF DIVERGED at t = 0.0010 s"), "{md}");
        // As a diverged run really comes back: no steady state (NaN), never a zero error.
        let mut runs = trio_runs(Some(0.001));
        for m in runs[2].metrics.iter_mut() {
            m.ss_max_abs_deg = f64::NAN;
            m.ss_mean_abs_deg = f64::NAN;
            m.settling_time_s = None;
        }
        let c5 = &judged(&runs)[4];
        assert!(
            !c5.holds && c5.summary.contains("PDRF n/a deg"),
            "{}",
            c5.summary
        );
        assert!(
            c5.measured["ss_max_abs_deg"]["PDRF"].is_null(),
            "{}",
            c5.measured
        );
        // A diverged PD fails the claims that compare with it; claim 4 judges PDR and PDRF.
        let mut runs = trio_runs(None);
        runs[0].diverged = Some(Divergence {
            time: 0.5,
            reason: "x".into(),
        });
        let c = judged(&runs);
        assert!(!c[1].holds && !c[2].holds && !c[4].holds);
        assert!(
            c[3].holds && c[3].diverged_at_s.is_empty(),
            "{}",
            c[3].summary
        );
        assert_eq!(c[1].diverged_at_s["step"]["PD"], 0.5);
    }
}
