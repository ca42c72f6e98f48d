//! The claims as a table, and their evaluation from the evidence: a judged run that diverged
//! fails every reading.

use std::collections::BTreeMap;

use serde_json::{json, Value};

use crate::learning::LearnRow;
use crate::scenario::ControllerRun;

use super::checks::{effort_ratio, learning_cost, sine_error, step_settling, step_threshold};
use super::record::{Claim, Reading};

/// What a claim's check sees: the learning rows, the step and sine runs, and optionally
/// the sine runs on the same plant with torque limits (and those limits, N m per joint).
pub struct Evidence<'a> {
    pub learning: &'a [LearnRow],
    pub step: &'a [ControllerRun],
    pub sine: &'a [ControllerRun],
    pub sine_limited: Option<(&'a [ControllerRun], &'a [f64])>,
}

/// A check's result, with the verdict under each reading of the claim.
pub(super) struct Verdict {
    pub(super) holds: bool,
    pub(super) measured: Value,
    pub(super) summary: String,
    /// In the order of the claim's `READINGS`.
    pub(super) readings: Vec<bool>,
    /// The judged runs that diverged (then `holds` and every reading are false).
    pub(super) diverged: Vec<Diverged>,
}

/// A judged run that diverged: its comparison (`step`, `sine`), controller and time [s].
pub(super) struct Diverged {
    comparison: &'static str,
    controller: String,
    time: f64,
}

/// "NAME DIVERGED at t = T s", the way every command reports a divergence.
pub(super) fn diverged_text(name: &str, time: f64) -> String {
    format!("{name} DIVERGED at t = {time:.4} s")
}

/// The runs among `runs` (of the `comparison`) that diverged.
pub(super) fn divergences(comparison: &'static str, runs: &[&ControllerRun]) -> Vec<Diverged> {
    runs.iter()
        .filter_map(|r| {
            r.diverged.as_ref().map(|d| Diverged {
                comparison,
                controller: r.name.clone(),
                time: d.time,
            })
        })
        .collect()
}

/// `v`, unless a run it judged diverged: then the claim does not hold under any reading
/// (the partial run's numbers prove nothing), and the summary says where it diverged first.
pub(super) fn unless_diverged(mut v: Verdict, diverged: Vec<Diverged>) -> Verdict {
    if diverged.is_empty() {
        return v;
    }
    let what: Vec<String> = diverged
        .iter()
        .map(|d| {
            format!(
                "{} on the {}",
                diverged_text(&d.controller, d.time),
                d.comparison
            )
        })
        .collect();
    v.summary = format!(
        "{}: a diverged run does not hold; {}",
        what.join(", "),
        v.summary
    );
    v.holds = false;
    v.readings.iter_mut().for_each(|r| *r = false);
    v.diverged = diverged;
    v
}

/// A claim's check (`None`: the runs it needs are missing).
type Check = fn(&Evidence) -> Option<Verdict>;

/// One claim of the paper: its number, its sentence, our criterion, the names of its
/// readings (the first is the one `holds` states, except for claim 1, whose `holds` needs
/// both), the test the held-out plants use where it differs, and the check.
struct ClaimDef {
    id: u8,
    paper: &'static str,
    criterion: &'static str,
    readings: &'static [&'static str],
    held_out_test: Option<&'static str>,
    check: Check,
}

/// Claim 1's test on a held-out plant, where no learning runs.
pub const CLAIM_1_HELD_OUT_TEST: &str = "held-out plants are not learned on: there the learned gains' cost must be at most 20 % of the nominal gains' cost";

/// Why claim 1's "converged" reading has no held-out fraction.
pub const NOT_JUDGED_HELD_OUT: &str = "not judged on held-out plants: no learning runs there";

/// The claims as a table.
const CLAIMS: [ClaimDef; 5] = [
    ClaimDef {
        id: 1,
        paper: "Fig. 1: the learning cost falls fast at first and is very low after 500 iterations",
        criterion: "last cost <= 20 % of the first; at least half of the fall within the first fifth of the iterations; and the cost has flattened: the median of the last tenth of the iterations within 10 % of the median of the tenth before",
        readings: &[
            "falls fast: last cost <= 20 % of the first, at least half of the fall within the first fifth",
            "converged: the median of the last tenth within 10 % of the tenth before",
        ],
        held_out_test: Some(CLAIM_1_HELD_OUT_TEST),
        check: learning_cost,
    },
    ClaimDef {
        id: 2,
        paper: "Step (Figs. 2-3): PDRF settles faster and with less steady-state error than PDR and PD",
        criterion: "on every joint, PDRF's 2 % settling time and steady-state mean |e| are below PDR's and PD's (never settling counts as infinite)",
        readings: &["2 % settling time and steady-state mean |e|, every joint"],
        held_out_test: None,
        check: step_settling,
    },
    ClaimDef {
        id: 3,
        paper: "Sine (Figs. 4-5): steady-state error PDRF < PDR < PD; and PDRF within 0.05 degrees, the bound the paper states in its sinusoidal tracking experiment (Sec. 4.2.2, with Figs. 9-10), not with the simulations",
        criterion: "on every joint, steady-state max |e|: PDRF < PDR < PD and PDRF <= 0.05 deg",
        readings: &[
            "max |e| over the steady-state window",
            "mean |e| over the steady-state window",
        ],
        held_out_test: None,
        check: sine_error,
    },
    ClaimDef {
        id: 4,
        paper: "Sec. 4.2.2 (Figs. 9c-10c): PDRF needs more control effort than PDR, but not much more",
        criterion: "on the sine from 0.5 s on (after the start-up transient), 1 < effort(PDRF) / effort(PDR) <= 1.5 (effort = sum over joints of the integral of tau^2); the whole run, the first 0.5 s and torque-limited runs reported beside",
        readings: &[
            "from 0.5 s on: 1 < ratio <= 1.5",
            "whole run: 1 < ratio <= 1.5",
            "last 2 s: 1 < ratio <= 1.5",
        ],
        held_out_test: None,
        check: effort_ratio,
    },
    ClaimDef {
        id: 5,
        paper: "Experiment (Figs. 7-8): the robust controllers' step errors stay below 0.025 (unit not printed), PD's do not",
        criterion: "steady-state max |e| over both joints on the step: PDR and PDRF < 0.025 deg, PD > 0.025 deg (radians reported too)",
        readings: &["the unit is degrees", "the unit is radians"],
        held_out_test: None,
        check: step_threshold,
    },
];

/// Evaluates the claims from the learning history and the step and sine runs (which must
/// contain controllers named PD, PDR and PDRF). The held-out fractions and `sensitivity`
/// are left empty.
pub fn evaluate(ev: &Evidence) -> Vec<Claim> {
    CLAIMS
        .iter()
        .map(|d| {
            let r = (d.check)(ev);
            let per = r.as_ref().map(|v| v.readings.clone()).unwrap_or_default();
            Claim {
                id: d.id,
                paper: d.paper.into(),
                criterion: d.criterion.into(),
                summary: r
                    .as_ref()
                    .map(|v| v.summary.clone())
                    .unwrap_or_else(|| "not measured: the runs it needs are missing".into()),
                measured: r
                    .as_ref()
                    .map(|v| v.measured.clone())
                    .unwrap_or(json!(null)),
                holds: r.as_ref().is_some_and(|v| v.holds),
                held_out: None,
                held_out_ood: None,
                readings: d
                    .readings
                    .iter()
                    .enumerate()
                    .map(|(k, name)| Reading {
                        reading: (*name).into(),
                        holds: per.get(k).copied().unwrap_or(false),
                        held_out: None,
                        held_out_ood: None,
                        held_out_test: if d.id == 1 && k == 1 {
                            Some(NOT_JUDGED_HELD_OUT.into())
                        } else {
                            d.held_out_test.map(String::from)
                        },
                    })
                    .collect(),
                sensitivity: Vec::new(),
                diverged_at_s: r.as_ref().map_or_else(BTreeMap::new, |v| {
                    let mut m: BTreeMap<String, BTreeMap<String, f64>> = BTreeMap::new();
                    for d in &v.diverged {
                        m.entry(d.comparison.into())
                            .or_default()
                            .insert(d.controller.clone(), d.time);
                    }
                    m
                }),
            }
        })
        .collect()
}

/// Per claim, the verdict (`holds`) followed by the verdict under each reading.
pub fn reading_verdicts(ev: &Evidence) -> Vec<Vec<bool>> {
    evaluate(ev)
        .iter()
        .map(|c| {
            std::iter::once(c.holds)
                .chain(c.readings.iter().map(|r| r.holds))
                .collect()
        })
        .collect()
}

/// The claims' verdicts only (in claim order).
pub fn verdicts(ev: &Evidence) -> Vec<bool> {
    evaluate(ev).iter().map(|c| c.holds).collect()
}
