//! The five claims' checks, and the measures of a run they read.

use serde_json::json;

use crate::scenario::ControllerRun;
use crate::util::stats::median;

use super::evaluate::{diverged_text, divergences, unless_diverged, Evidence, Verdict};
use super::record::sig3;
use super::{LAST_S, START_UP_S};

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

pub(super) fn effort(r: &ControllerRun) -> f64 {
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
pub(super) fn learning_cost(ev: &Evidence) -> Option<Verdict> {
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
pub(super) fn step_settling(ev: &Evidence) -> Option<Verdict> {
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
pub(super) fn sine_error(ev: &Evidence) -> Option<Verdict> {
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
pub(super) fn effort_ratio(ev: &Evidence) -> Option<Verdict> {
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
pub(super) fn step_threshold(ev: &Evidence) -> Option<Verdict> {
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
