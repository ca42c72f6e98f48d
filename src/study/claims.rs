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

use std::collections::BTreeMap;

use serde::Serialize;
use serde_json::{json, Value};

use crate::learning::LearnRow;
use crate::scenario::ControllerRun;
use crate::util::stats::median;

/// Where claim 4 splits a run: the start-up transient before, the tracking after [s].
pub const START_UP_S: f64 = 0.5;

/// The end window of claim 4's third reading [s]: the last seconds of the run.
pub const LAST_S: f64 = 2.0;

/// The fraction of held-out plants on which a claim holds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HeldOut {
    pub fraction: f64,
    /// 95 % Wilson score interval of the fraction.
    pub ci95: [f64; 2],
    /// Plants on which the claim holds.
    pub holds: usize,
    /// Plants evaluated.
    pub n: usize,
}

impl HeldOut {
    /// `k` of `n` plants; `None` for no plants.
    pub fn from_counts(k: usize, n: usize) -> Option<HeldOut> {
        (n > 0).then(|| HeldOut {
            fraction: k as f64 / n as f64,
            ci95: wilson(k, n),
            holds: k,
            n,
        })
    }
}

/// One variant's verdict on a claim.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VariantVerdict {
    pub variant: String,
    pub holds: bool,
}

/// The 95 % Wilson score interval of `k` successes in `n > 0` trials (z = 1.96).
pub fn wilson(k: usize, n: usize) -> [f64; 2] {
    const Z: f64 = 1.959963984540054;
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = Z * Z;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = Z / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// `x` with three significant digits (no exponent for the magnitudes of this report).
pub fn sig3(x: f64) -> String {
    if !x.is_finite() {
        return if x.is_nan() {
            "n/a".into()
        } else {
            "inf".into()
        };
    }
    if x == 0.0 {
        return "0".into();
    }
    let mag = x.abs().log10().floor() as i32;
    let decimals = 2 - mag;
    if decimals >= 0 {
        format!("{x:.*}", decimals as usize)
    } else {
        let unit = 10f64.powi(-decimals);
        format!("{:.0}", (x / unit).round() * unit)
    }
}

/// One reading of a claim: the paper's sentence read one way, judged on the nominal plant and
/// on both held-out sets.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reading {
    pub reading: String,
    /// The verdict on the nominal plant under this reading.
    pub holds: bool,
    /// On the in-distribution held-out plants; `None` when not evaluated there.
    pub held_out: Option<HeldOut>,
    /// On the out-of-distribution held-out plants; `None` when not evaluated there.
    pub held_out_ood: Option<HeldOut>,
    /// The test the held-out plants use, where it differs from the nominal plant's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub held_out_test: Option<String>,
}

/// One claim and what was measured.
#[derive(Debug, Clone, Serialize)]
pub struct Claim {
    pub id: u8,
    /// The paper's statement, paraphrased, with where the paper makes it.
    pub paper: String,
    /// How this project decides whether it holds.
    pub criterion: String,
    /// What was measured, as a short sentence with the comparison the criterion makes.
    pub summary: String,
    pub measured: serde_json::Value,
    /// The verdict on the nominal plant (in sample: the plant the gains were learned on).
    pub holds: bool,
    /// The verdict on the in-distribution held-out plants (out of sample); `None` when not
    /// evaluated.
    pub held_out: Option<HeldOut>,
    /// The verdict on the out-of-distribution held-out plants; `None` when not evaluated.
    pub held_out_ood: Option<HeldOut>,
    /// The claim under each reading of its sentence, side by side (the first is the one
    /// `holds` states, except for claim 1, whose `holds` needs both).
    pub readings: Vec<Reading>,
    /// The verdict under each variant of the open choices; empty when not evaluated.
    pub sensitivity: Vec<VariantVerdict>,
    /// Where a run the claim judges diverged: per comparison (`step`, `sine`), per
    /// controller, the divergence time [s]. Such a claim does not hold under any reading.
    /// Left out of the JSON when no judged run diverged.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub diverged_at_s: BTreeMap<String, BTreeMap<String, f64>>,
}

fn find<'a>(runs: &'a [ControllerRun], name: &str) -> Option<&'a ControllerRun> {
    runs.iter().find(|r| r.name == name)
}

/// The PD, PDR and PDRF runs, when all three are there.
fn trio(runs: &[ControllerRun]) -> Option<[&ControllerRun; 3]> {
    match (find(runs, "PD"), find(runs, "PDR"), find(runs, "PDRF")) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        _ => None,
    }
}

fn effort(r: &ControllerRun) -> f64 {
    r.metrics.iter().map(|m| m.effort).sum()
}

/// Effort (integral of the applied tau^2, summed over joints) before and from `split` s:
/// `[whole, before, after]`.
pub fn effort_split(r: &ControllerRun, split: f64) -> [f64; 3] {
    let log = &r.log;
    let dt = if log.t.len() > 1 {
        log.t[1] - log.t[0]
    } else {
        0.0
    };
    let (mut before, mut after) = (0.0, 0.0);
    for (k, t) in log.t.iter().enumerate() {
        let row = &log.tau[k * log.n..(k + 1) * log.n];
        let e: f64 = row.iter().map(|v| v * v * dt).sum();
        if *t < split {
            before += e;
        } else {
            after += e;
        }
    }
    [before + after, before, after]
}

/// Largest applied |tau| per joint from `split` s on.
fn peak_after(r: &ControllerRun, split: f64) -> Vec<f64> {
    let log = &r.log;
    let mut peak = vec![0.0f64; log.n];
    for (k, t) in log.t.iter().enumerate() {
        if *t >= split {
            for (j, p) in peak.iter_mut().enumerate() {
                *p = p.max(log.tau[k * log.n + j].abs());
            }
        }
    }
    peak
}

/// What a claim's check sees: the learning rows, the step and sine runs, and optionally
/// the sine runs on the same plant with torque limits (and those limits, N m per joint).
pub struct Evidence<'a> {
    pub learning: &'a [LearnRow],
    pub step: &'a [ControllerRun],
    pub sine: &'a [ControllerRun],
    pub sine_limited: Option<(&'a [ControllerRun], &'a [f64])>,
}

/// A check's result, with the verdict under each reading of the claim.
struct Verdict {
    holds: bool,
    measured: Value,
    summary: String,
    /// In the order of the claim's `READINGS`.
    readings: Vec<bool>,
    /// The judged runs that diverged (then `holds` and every reading are false).
    diverged: Vec<Diverged>,
}

/// A judged run that diverged: its comparison (`step`, `sine`), controller and time [s].
struct Diverged {
    comparison: &'static str,
    controller: String,
    time: f64,
}

/// "NAME DIVERGED at t = T s", the way every command reports a divergence.
fn diverged_text(name: &str, time: f64) -> String {
    format!("{name} DIVERGED at t = {time:.4} s")
}

/// The runs among `runs` (of the `comparison`) that diverged.
fn divergences(comparison: &'static str, runs: &[&ControllerRun]) -> Vec<Diverged> {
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
fn unless_diverged(mut v: Verdict, diverged: Vec<Diverged>) -> Verdict {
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

/// The relative change of the median cost from the second-last tenth of the iterations to
/// the last (`None` with fewer than 2 iterations).
pub fn flattening(costs: &[f64]) -> Option<f64> {
    let n = costs.len();
    if n < 2 {
        return None;
    }
    let b = (n / 10).max(1);
    let last = median(&costs[n - b..]);
    let prev = median(&costs[n - 2 * b..n - b]);
    Some((last - prev).abs() / prev.abs())
}

/// 1. The learning cost: low at the end, most of the fall early, flat at the end.
fn learning_cost(ev: &Evidence) -> Option<Verdict> {
    let learning = ev.learning;
    let n = learning.len();
    let costs: Vec<f64> = learning.iter().map(|r| r.cost).collect();
    // The cost at iteration n / 5 (rows are numbered from 1).
    let fifth = learning.get((n / 5).saturating_sub(1)).map(|r| r.cost);
    let flat = flattening(&costs);
    let (Some(a), Some(b), Some(f), Some(flat)) = (costs.first(), costs.last(), fifth, flat) else {
        return Some(Verdict {
            holds: false,
            measured: json!({"iterations": n}),
            summary: format!("{n} iterations: too few to judge"),
            readings: vec![false, false],
            diverged: Vec::new(),
        });
    };
    let (a, b) = (*a, *b);
    let fall = a - b;
    let early = if fall > 0.0 { (a - f) / fall } else { 0.0 };
    let falls_fast = b <= 0.2 * a && early >= 0.5;
    let converged = flat <= 0.1;
    let holds = falls_fast && converged;
    let summary = format!(
        "Q {} -> {} (iteration {}) -> {} (iteration {n}): {} % of the first (<= 20 %), {} % of the fall in the first fifth (>= 50 %); median of the last tenth {} % from the tenth before (<= 10 %)",
        sig3(a),
        sig3(f),
        (n / 5).max(1),
        sig3(b),
        sig3(100.0 * b / a),
        sig3(100.0 * early),
        sig3(100.0 * flat)
    );
    Some(Verdict {
        holds,
        measured: json!({"iterations": n, "first_cost": a, "cost_at_one_fifth": f, "last_cost": b,
               "last_over_first": b / a, "fall_in_first_fifth": early,
               "last_tenth_median_change": flat}),
        summary,
        readings: vec![falls_fast, converged],
        diverged: Vec::new(),
    })
}

/// "never" for an infinite time, else seconds with 3 digits.
fn secs(v: f64) -> String {
    if v.is_finite() {
        format!("{} s", sig3(v))
    } else {
        "never".into()
    }
}

/// 2. Step: PDRF settles faster and with less steady-state error than PDR and PD.
fn step_settling(ev: &Evidence) -> Option<Verdict> {
    let [pd, pdr, pdrf] = trio(ev.step)?;
    let inf = |v: Option<f64>| v.unwrap_or(f64::INFINITY);
    let mut holds = true;
    let (mut per, mut text) = (Vec::new(), Vec::new());
    for j in 0..pdrf.metrics.len() {
        let s = [pd, pdr, pdrf].map(|r| inf(r.metrics[j].settling_time_s));
        let e = [pd, pdr, pdrf].map(|r| r.metrics[j].ss_mean_abs_deg);
        holds &= s[2] < s[0] && s[2] < s[1] && e[2] < e[0] && e[2] < e[1];
        let fmt = |v: f64| if v.is_finite() { json!(v) } else { json!(null) };
        per.push(json!({"joint": j + 1,
            "settling_time_s": {"PD": fmt(s[0]), "PDR": fmt(s[1]), "PDRF": fmt(s[2])},
            "ss_mean_abs_deg": {"PD": e[0], "PDR": e[1], "PDRF": e[2]}}));
        text.push(format!(
            "joint {}: PDRF settles in {} (PDR {}, PD {}); ss mean |e| PDRF {} deg (PDR {}, PD {})",
            j + 1,
            secs(s[2]),
            secs(s[1]),
            secs(s[0]),
            sig3(e[2]),
            sig3(e[1]),
            sig3(e[0])
        ));
    }
    let verdict = Verdict {
        holds,
        measured: json!(per),
        summary: text.join("; "),
        readings: vec![holds],
        diverged: Vec::new(),
    };
    Some(unless_diverged(
        verdict,
        divergences("step", &[pd, pdr, pdrf]),
    ))
}

/// 3. Sine: steady-state error PDRF < PDR < PD; PDRF within 0.05 degrees.
fn sine_error(ev: &Evidence) -> Option<Verdict> {
    let [pd, pdr, pdrf] = trio(ev.sine)?;
    let (mut holds, mut by_mean) = (true, true);
    let (mut per, mut text) = (Vec::new(), Vec::new());
    for j in 0..pdrf.metrics.len() {
        let e = [pd, pdr, pdrf].map(|r| r.metrics[j].ss_max_abs_deg);
        holds &= e[2] < e[1] && e[1] < e[0] && e[2] <= 0.05;
        let m = [pd, pdr, pdrf].map(|r| r.metrics[j].ss_mean_abs_deg);
        by_mean &= m[2] < m[1] && m[1] < m[0] && m[2] <= 0.05;
        per.push(
            json!({"joint": j + 1, "ss_max_abs_deg": {"PD": e[0], "PDR": e[1], "PDRF": e[2]},
            "ss_mean_abs_deg": {"PD": m[0], "PDR": m[1], "PDRF": m[2]}}),
        );
        let rel = |a: f64, b: f64| if a < b { "<" } else { ">=" };
        text.push(format!(
            "joint {}: ss max |e| PDRF {} {} PDR {} {} PD {} deg; PDRF {} 0.05 deg",
            j + 1,
            sig3(e[2]),
            rel(e[2], e[1]),
            sig3(e[1]),
            rel(e[1], e[0]),
            sig3(e[0]),
            if e[2] <= 0.05 { "<=" } else { ">" }
        ));
    }
    let verdict = Verdict {
        holds,
        measured: json!(per),
        summary: text.join("; "),
        readings: vec![holds, by_mean],
        diverged: Vec::new(),
    };
    Some(unless_diverged(
        verdict,
        divergences("sine", &[pd, pdr, pdrf]),
    ))
}

/// The end of a run's log [s] (its last sample time plus one period).
fn run_end(r: &ControllerRun) -> f64 {
    let t = &r.log.t;
    match t.len() {
        0 => 0.0,
        1 => t[0],
        n => t[n - 1] + (t[1] - t[0]),
    }
}

/// The PDRF / PDR effort ratios of a sine pair: `[whole, first START_UP_S, after, last
/// LAST_S]`.
fn ratios(pdr: &ControllerRun, pdrf: &ControllerRun) -> [f64; 4] {
    let (a, b) = (
        effort_split(pdrf, START_UP_S),
        effort_split(pdr, START_UP_S),
    );
    let last = |r: &ControllerRun| effort_split(r, run_end(r) - LAST_S)[2];
    [
        a[0] / b[0],
        a[1] / b[1],
        a[2] / b[2],
        last(pdrf) / last(pdr),
    ]
}

/// Claim 4's three readings of "not much more effort": `[whole, from START_UP_S on, last
/// LAST_S]`, each `1 < ratio <= 1.5`.
fn effort_readings(r: &[f64; 4]) -> Vec<bool> {
    let ok = |v: f64| v > 1.0 && v <= 1.5;
    vec![ok(r[2]), ok(r[0]), ok(r[3])]
}

/// 4. Effort: PDRF above PDR, but by at most half, once the start-up is over.
fn effort_ratio(ev: &Evidence) -> Option<Verdict> {
    let [spd, spdr, spdrf] = trio(ev.step)?;
    let [pd, pdr, pdrf] = trio(ev.sine)?;
    let r = ratios(pdr, pdrf);
    let holds = r[2] > 1.0 && r[2] <= 1.5;
    let mut measured = json!({
        "sine_effort": {"PD": effort(pd), "PDR": effort(pdr), "PDRF": effort(pdrf)},
        "sine_PDRF_over_PDR": {"whole": r[0], "first_0_5_s": r[1], "after_0_5_s": r[2], "last_2_s": r[3]},
        "sine_peak_abs_tau_after_0_5_s_N_m": {"PDR": peak_after(pdr, START_UP_S), "PDRF": peak_after(pdrf, START_UP_S)},
        "step_effort": {"PD": effort(spd), "PDR": effort(spdr), "PDRF": effort(spdrf)},
        "step_PDRF_over_PDR": effort(spdrf) / effort(spdr)});
    let mut summary = format!(
        "effort PDRF / PDR on the sine from 0.5 s on {} (criterion: in (1, 1.5]); whole run {}, last 2 s {}, first 0.5 s {}",
        sig3(r[2]),
        sig3(r[0]),
        sig3(r[3]),
        sig3(r[1])
    );
    // The runs reported beside but not judged: a divergence there is named, not scored.
    let beside = |runs: &[&ControllerRun], ratio: String| {
        let d: Vec<String> = runs
            .iter()
            .filter_map(|r| r.diverged.as_ref().map(|d| diverged_text(&r.name, d.time)))
            .collect();
        if d.is_empty() {
            ratio
        } else {
            d.join(", ")
        }
    };
    if let Some((lim, limits)) = ev.sine_limited {
        if let Some([_, lpdr, lpdrf]) = trio(lim) {
            let l = ratios(lpdr, lpdrf);
            measured["torque_limits_N_m"] = json!(limits);
            measured["limited_sine_PDRF_over_PDR"] =
                json!({"whole": l[0], "first_0_5_s": l[1], "after_0_5_s": l[2], "last_2_s": l[3]});
            let lims: Vec<String> = limits.iter().map(|v| sig3(*v)).collect();
            let ratio = format!(
                "from 0.5 s on {}, whole run {}, first 0.5 s {}",
                sig3(l[2]),
                sig3(l[0]),
                sig3(l[1])
            );
            summary.push_str(&format!(
                "; with torque limits {} N m: {}",
                lims.join(" / "),
                beside(&[lpdr, lpdrf], ratio)
            ));
        }
    }
    summary.push_str(&format!(
        "; step (not judged): {}",
        beside(&[spdr, spdrf], sig3(effort(spdrf) / effort(spdr)))
    ));
    let verdict = Verdict {
        holds,
        measured,
        summary,
        readings: effort_readings(&r),
        diverged: Vec::new(),
    };
    // Judged: PDRF against PDR on the sine.
    Some(unless_diverged(verdict, divergences("sine", &[pdr, pdrf])))
}

/// 5. Step errors of the robust controllers below 0.025, PD's above.
fn step_threshold(ev: &Evidence) -> Option<Verdict> {
    let [pd, pdr, pdrf] = trio(ev.step)?;
    // NaN (no steady state) as soon as one joint has none: `f64::max` would drop it.
    let worst = |r: &ControllerRun| {
        r.metrics.iter().fold(0.0f64, |m, j| {
            if m.is_nan() || j.ss_max_abs_deg.is_nan() {
                f64::NAN
            } else {
                m.max(j.ss_max_abs_deg)
            }
        })
    };
    let (a, b, c) = (worst(pd), worst(pdr), worst(pdrf));
    let holds = b < 0.025 && c < 0.025 && a > 0.025;
    let rad = |d: f64| d.to_radians();
    let in_rad = rad(b) < 0.025 && rad(c) < 0.025 && rad(a) > 0.025;
    let side = |v: f64| if v < 0.025 { "<" } else { ">=" };
    let summary = format!(
        "worst ss max |e|: PDRF {} deg ({} 0.025), PDR {} deg ({} 0.025; {} rad), PD {} deg ({} 0.025)",
        sig3(c),
        side(c),
        sig3(b),
        side(b),
        sig3(rad(b)),
        sig3(a),
        side(a)
    );
    let verdict = Verdict {
        holds,
        measured: json!({"ss_max_abs_deg": {"PD": a, "PDR": b, "PDRF": c},
               "ss_max_abs_rad": {"PD": rad(a), "PDR": rad(b), "PDRF": rad(c)},
               "holds_if_unit_is_rad": in_rad}),
        summary,
        readings: vec![holds, in_rad],
        diverged: Vec::new(),
    };
    Some(unless_diverged(
        verdict,
        divergences("step", &[pd, pdr, pdrf]),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::metrics::JointMetrics;
    use crate::closed_loop::{Divergence, RunLog};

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
