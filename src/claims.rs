//! The five claims of the paper (docs/metrics.md#paper-claims), measured on the MuJoCo plant.
//!
//! Each claim's test is stated in `criterion`; thresholds the paper leaves vague are fixed
//! here and written down: "falls fast at first" = at least half of the total fall within the
//! first fifth of the iterations; "very low" = at most 20 % of the first cost; "not much more
//! effort" = at most 50 % more than PDR's; claim 5's unprinted unit is read as degrees (the
//! paper's step is given in degrees) with radians reported beside.

use serde::Serialize;
use serde_json::{json, Value};

use crate::learn::LearnRow;
use crate::scenario::ControllerRun;

/// One claim and what was measured.
#[derive(Debug, Clone, Serialize)]
pub struct Claim {
    pub id: u8,
    /// The paper's statement, paraphrased.
    pub paper: String,
    /// How this project decides whether it holds.
    pub criterion: String,
    pub measured: serde_json::Value,
    pub holds: bool,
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

/// What a claim's check sees: the learning rows and the step and sine runs.
struct Evidence<'a> {
    learning: &'a [LearnRow],
    step: &'a [ControllerRun],
    sine: &'a [ControllerRun],
}

/// A claim's check: whether it holds and what was measured (`None`: the runs it needs are
/// missing).
type Check = fn(&Evidence) -> Option<(bool, Value)>;

/// The claims as a table: id, the paper's statement, the criterion, the check.
const CLAIMS: [(u8, &str, &str, Check); 5] = [
    (
        1,
        "Fig. 1: the learning cost falls fast at first and is very low after 500 iterations",
        "last cost <= 20 % of the first, and at least half of the fall within the first fifth of the iterations",
        learning_cost,
    ),
    (
        2,
        "Step (Figs. 2-3): PDRF settles faster and with less steady-state error than PDR and PD",
        "on every joint, PDRF's 2 % settling time and steady-state mean |e| are below PDR's and PD's (never settling counts as infinite)",
        step_settling,
    ),
    (
        3,
        "Sine (Figs. 4-5): steady-state error PDRF < PDR < PD, PDRF within 0.05 degrees on both joints",
        "on every joint, steady-state max |e|: PDRF < PDR < PD and PDRF <= 0.05 deg",
        sine_error,
    ),
    (
        4,
        "PDRF needs more control effort than PDR, but not much more",
        "on the sine, 1 < effort(PDRF) / effort(PDR) <= 1.5 (effort = sum over joints of the integral of tau^2)",
        effort_ratio,
    ),
    (
        5,
        "Experiment (Figs. 7-8): the robust controllers' step errors stay below 0.025 (unit not printed), PD's do not",
        "steady-state max |e| over both joints on the step: PDR and PDRF < 0.025 deg, PD > 0.025 deg (radians reported too)",
        step_threshold,
    ),
];

/// Evaluates the claims from the learning history and the step and sine runs (which must
/// contain controllers named PD, PDR and PDRF).
pub fn evaluate(
    learning: &[LearnRow],
    step: &[ControllerRun],
    sine: &[ControllerRun],
) -> Vec<Claim> {
    let ev = Evidence {
        learning,
        step,
        sine,
    };
    CLAIMS
        .iter()
        .map(|(id, paper, criterion, check)| {
            let r = check(&ev);
            Claim {
                id: *id,
                paper: (*paper).into(),
                criterion: (*criterion).into(),
                measured: r.as_ref().map(|c| c.1.clone()).unwrap_or(json!(null)),
                holds: r.is_some_and(|c| c.0),
            }
        })
        .collect()
}

/// 1. The learning cost: low at the end, and most of the fall early.
fn learning_cost(ev: &Evidence) -> Option<(bool, Value)> {
    let learning = ev.learning;
    let n = learning.len();
    let (q1, qn) = (
        learning.first().map(|r| r.cost),
        learning.last().map(|r| r.cost),
    );
    // The cost at iteration n / 5 (rows are numbered from 1).
    let fifth = learning.get((n / 5).saturating_sub(1)).map(|r| r.cost);
    Some(match (q1, qn, fifth) {
        (Some(a), Some(b), Some(f)) => {
            let fall = a - b;
            let early = if fall > 0.0 { (a - f) / fall } else { 0.0 };
            (
                b <= 0.2 * a && early >= 0.5,
                json!({"iterations": n, "first_cost": a, "cost_at_one_fifth": f, "last_cost": b,
                       "last_over_first": b / a, "fall_in_first_fifth": early}),
            )
        }
        _ => (false, json!({"iterations": n})),
    })
}

/// 2. Step: PDRF settles faster and with less steady-state error than PDR and PD.
fn step_settling(ev: &Evidence) -> Option<(bool, Value)> {
    let [pd, pdr, pdrf] = trio(ev.step)?;
    let inf = |v: Option<f64>| v.unwrap_or(f64::INFINITY);
    let mut holds = pdrf.diverged.is_none();
    let mut per = Vec::new();
    for j in 0..pdrf.metrics.len() {
        let s = [pd, pdr, pdrf].map(|r| inf(r.metrics[j].settling_time_s));
        let e = [pd, pdr, pdrf].map(|r| r.metrics[j].ss_mean_abs_deg);
        holds &= s[2] < s[0] && s[2] < s[1] && e[2] < e[0] && e[2] < e[1];
        let fmt = |v: f64| if v.is_finite() { json!(v) } else { json!(null) };
        per.push(json!({"joint": j + 1,
            "settling_time_s": {"PD": fmt(s[0]), "PDR": fmt(s[1]), "PDRF": fmt(s[2])},
            "ss_mean_abs_deg": {"PD": e[0], "PDR": e[1], "PDRF": e[2]}}));
    }
    Some((holds, json!(per)))
}

/// 3. Sine: steady-state error PDRF < PDR < PD; PDRF within 0.05 degrees.
fn sine_error(ev: &Evidence) -> Option<(bool, Value)> {
    let [pd, pdr, pdrf] = trio(ev.sine)?;
    let mut holds = true;
    let mut per = Vec::new();
    for j in 0..pdrf.metrics.len() {
        let e = [pd, pdr, pdrf].map(|r| r.metrics[j].ss_max_abs_deg);
        holds &= e[2] < e[1] && e[1] < e[0] && e[2] <= 0.05;
        per.push(
            json!({"joint": j + 1, "ss_max_abs_deg": {"PD": e[0], "PDR": e[1], "PDRF": e[2]},
            "ss_mean_abs_deg_PDRF": pdrf.metrics[j].ss_mean_abs_deg}),
        );
    }
    Some((holds, json!(per)))
}

/// 4. Effort: PDRF above PDR, but by at most half.
fn effort_ratio(ev: &Evidence) -> Option<(bool, Value)> {
    let [spd, spdr, spdrf] = trio(ev.step)?;
    let [pd, pdr, pdrf] = trio(ev.sine)?;
    let ratio = effort(pdrf) / effort(pdr);
    Some((
        ratio > 1.0 && ratio <= 1.5,
        json!({"sine_effort": {"PD": effort(pd), "PDR": effort(pdr), "PDRF": effort(pdrf)},
               "sine_PDRF_over_PDR": ratio,
               "step_effort": {"PD": effort(spd), "PDR": effort(spdr), "PDRF": effort(spdrf)},
               "step_PDRF_over_PDR": effort(spdrf) / effort(spdr)}),
    ))
}

/// 5. Step errors of the robust controllers below 0.025, PD's above.
fn step_threshold(ev: &Evidence) -> Option<(bool, Value)> {
    let [pd, pdr, pdrf] = trio(ev.step)?;
    let worst = |r: &ControllerRun| {
        r.metrics
            .iter()
            .fold(0.0f64, |m, j| m.max(j.ss_max_abs_deg))
    };
    let (a, b, c) = (worst(pd), worst(pdr), worst(pdrf));
    let holds = b < 0.025 && c < 0.025 && a > 0.025;
    let rad = |d: f64| d.to_radians();
    Some((
        holds,
        json!({"ss_max_abs_deg": {"PD": a, "PDR": b, "PDRF": c},
               "ss_max_abs_rad": {"PD": rad(a), "PDR": rad(b), "PDRF": rad(c)},
               "holds_if_unit_is_rad": rad(b) < 0.025 && rad(c) < 0.025 && rad(a) > 0.025}),
    ))
}

/// `claims.md`: a table and the measured values.
pub fn markdown(claims: &[Claim]) -> String {
    let mut s = String::from("# Paper claims on the MuJoCo plant\n\n| # | paper | criterion | holds |\n|---|---|---|---|\n");
    let cell = |t: &str| t.replace('|', "\\|");
    for c in claims {
        s.push_str(&format!(
            "| {} | {} | {} | {} |\n",
            c.id,
            cell(&c.paper),
            cell(&c.criterion),
            if c.holds { "yes" } else { "**no**" }
        ));
    }
    s.push_str("\n## Measured\n\n");
    for c in claims {
        s.push_str(&format!(
            "### Claim {}\n\n```json\n{}\n```\n\n",
            c.id,
            serde_json::to_string_pretty(&c.measured).unwrap_or_default()
        ));
    }
    s
}
