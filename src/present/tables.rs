//! Tables and documents of results: `metrics.json`, the comparison table a run prints, and
//! the summary table of a sweep. Presentation only: they read results, they compute none.

use std::fmt::Write;

use crate::closed_loop::metrics::JointMetrics;
use crate::closed_loop::JointUnit;
use crate::scenario::{ControllerRun, Scenario};
use crate::sim::Plant;
use crate::study::claims::sig3;
use crate::study::claims::Claim;
use crate::study::claims::HeldOut;
use crate::sweep::SampleRow;

/// `metrics.json`: per controller, the joint metrics, divergence and the Lyapunov summary.
pub fn metrics_document(sc: &Scenario, runs: &[ControllerRun]) -> serde_json::Value {
    let mut controllers = serde_json::Map::new();
    for r in runs {
        let v: Vec<f64> = r.log.lyapunov.iter().flatten().copied().collect();
        let lyap = if v.is_empty() {
            serde_json::Value::Null
        } else {
            serde_json::json!({
                "initial": v[0],
                "max": v.iter().fold(f64::NEG_INFINITY, |a, b| a.max(*b)),
                "final": v[v.len() - 1],
            })
        };
        let joints: Vec<serde_json::Value> = r
            .metrics
            .iter()
            .enumerate()
            .map(|(j, m)| with_units(m, r.log.unit(j)))
            .collect();
        controllers.insert(
            r.name.clone(),
            serde_json::json!({
                "joints": joints,
                "diverged": r.diverged,
                "mujoco_warnings": r.warnings,
                "steps": r.log.len(),
                "simulated_time_s": r.log.len() as f64 * sc.plant.control_period(),
                "lyapunov": lyap,
            }),
        );
    }
    serde_json::json!({
        "scenario": sc.config.name,
        "joints": sc.plant.joint_names(),
        "control_period_s": sc.plant.control_period(),
        "steady_state_window_s": sc.ss_window,
        "controllers": controllers,
    })
}

/// One joint's metrics as JSON, keys named for the joint's units (`*_deg`/`*_rad` for a
/// revolute joint, `*_mm`/`*_m` for a prismatic one).
fn with_units(m: &JointMetrics, unit: JointUnit) -> serde_json::Value {
    let v = serde_json::to_value(m).unwrap_or_default();
    if unit == JointUnit::Angle {
        return v;
    }
    let Some(obj) = v.as_object() else {
        return v;
    };
    let renamed = obj
        .iter()
        .map(|(k, x)| {
            let k = if let Some(base) = k.strip_suffix("_deg") {
                format!("{base}_mm")
            } else if let Some(base) = k.strip_suffix("_rad") {
                format!("{base}_m")
            } else {
                k.clone()
            };
            (k, x.clone())
        })
        .collect();
    serde_json::Value::Object(renamed)
}

/// A compact comparison table, one row per controller and joint.
pub(crate) fn comparison_table(runs: &[ControllerRun]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<12} {:>5} {:>10} {:>10} {:>11} {:>11} {:>9} {:>9} {:>10} {:>9}",
        "controller",
        "joint",
        "rmse[deg]",
        "max[deg]",
        "ss_mean[deg]",
        "ss_max[deg]",
        "settle[s]",
        "overs[%]",
        "effort",
        "peak[Nm]"
    );
    let opt =
        |v: Option<f64>, p: usize| v.map(|x| format!("{x:.p$}")).unwrap_or_else(|| "-".into());
    let num = |v: f64| (!v.is_nan()).then_some(v);
    for r in runs {
        for (j, m) in r.metrics.iter().enumerate() {
            let _ = writeln!(
                s,
                "{:<12} {:>5} {:>10.4} {:>10.4} {:>11} {:>11} {:>9} {:>9} {:>10.3} {:>9.3}",
                r.name,
                j + 1,
                m.rmse_deg,
                m.max_abs_deg,
                opt(num(m.ss_mean_abs_deg), 5),
                opt(num(m.ss_max_abs_deg), 5),
                opt(m.settling_time_s, 3),
                opt(m.overshoot_pct, 2),
                m.effort,
                m.peak_torque
            );
        }
        if let Some(d) = &r.diverged {
            let _ = writeln!(
                s,
                "{:<12} DIVERGED at t = {:.4} s: {}",
                r.name, d.time, d.reason
            );
        }
    }
    s
}

/// The summary table of a sweep: per controller and joint, samples, divergence and the
/// steady-state max |e| over the samples that did not diverge.
pub(crate) fn sweep_summary(rows: &[SampleRow]) -> String {
    let s = crate::sweep::summary(rows);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<12} {:>5} {:>8} {:>10} {:>12} {:>12} {:>12}",
        "controller", "joint", "samples", "diverged", "median ss", "p95 ss", "max ss"
    );
    let Some(obj) = s["controllers"].as_object() else {
        return out;
    };
    for (name, m) in obj {
        for j in 1.. {
            let Some(st) = m.get(format!("ss_max_abs_deg_{j}")) else {
                break;
            };
            let f = |k: &str| {
                st[k]
                    .as_f64()
                    .map(|v| format!("{v:.4}"))
                    .unwrap_or_else(|| "-".into())
            };
            let _ = writeln!(
                out,
                "{:<12} {:>5} {:>8} {:>9.1}% {:>12} {:>12} {:>12}",
                name,
                j,
                m["samples"],
                100.0 * m["fraction_diverged"].as_f64().unwrap_or(0.0),
                f("median"),
                f("p95"),
                f("max")
            );
        }
    }
    out
}

/// A held-out cell: "73.5 % (CI 67.1-79.0 %, n = 200)" (95 % Wilson interval), or "-".
pub(crate) fn held_out_cell(h: Option<&HeldOut>) -> String {
    match h {
        Some(h) => format!(
            "{} % (CI {}-{} %, n = {})",
            sig3(100.0 * h.fraction),
            sig3(100.0 * h.ci95[0]),
            sig3(100.0 * h.ci95[1]),
            h.n
        ),
        None => "-".into(),
    }
}

fn yes_no(b: bool) -> String {
    if b { "yes" } else { "no" }.into()
}

/// The claims table: #, the paper's statement, the criterion, what was measured, the
/// verdict on the nominal plant and the fraction of held-out plants on which it holds.
pub(crate) fn claims_table(claims: &[Claim]) -> (Vec<String>, Vec<Vec<String>>) {
    let header = [
        "#",
        "the paper says",
        "criterion (ours)",
        "measured",
        "holds (nominal plant)",
        "holds on held-out plants (in distribution)",
        "holds on held-out plants (out of distribution)",
        "holds under hardware-like sampling (re-learned)",
    ]
    .map(String::from)
    .to_vec();
    let rows = claims
        .iter()
        .map(|c| {
            let hw = c
                .sensitivity
                .iter()
                .find(|v| v.variant == crate::study::verdicts::HARDWARE_VARIANT)
                .map_or("-".to_string(), |v| yes_no(v.holds));
            vec![
                c.id.to_string(),
                c.paper.clone(),
                c.criterion.clone(),
                c.summary.clone(),
                yes_no(c.holds),
                held_out_cell(c.held_out.as_ref()),
                held_out_cell(c.held_out_ood.as_ref()),
                hw,
            ]
        })
        .collect();
    (header, rows)
}

/// The readings table: one row per reading of each claim, with its verdict on the nominal
/// plant and on both held-out sets (and the held-out test where it differs, in the row).
pub(crate) fn readings_table(claims: &[Claim]) -> (Vec<String>, Vec<Vec<String>>) {
    let header = [
        "claim",
        "reading",
        "holds (nominal plant)",
        "held-out, in distribution",
        "held-out, out of distribution",
    ]
    .map(String::from)
    .to_vec();
    let mut rows = Vec::new();
    for c in claims {
        for r in &c.readings {
            let reading = match &r.held_out_test {
                Some(t) => format!("{} ({t})", r.reading),
                None => r.reading.clone(),
            };
            rows.push(vec![
                c.id.to_string(),
                reading,
                yes_no(r.holds),
                held_out_cell(r.held_out.as_ref()),
                held_out_cell(r.held_out_ood.as_ref()),
            ]);
        }
    }
    (header, rows)
}

/// The sensitivity table: one row per variant (the baseline first), one column per claim,
/// and the claims whose verdict differs from the baseline. `None` when no variant ran.
pub(crate) fn sensitivity_table(claims: &[Claim]) -> Option<(Vec<String>, Vec<Vec<String>>)> {
    let variants: Vec<&str> = claims
        .first()?
        .sensitivity
        .iter()
        .map(|v| v.variant.as_str())
        .collect();
    if variants.is_empty() {
        return None;
    }
    let mut header = vec!["variant".to_string()];
    header.extend(claims.iter().map(|c| format!("claim {}", c.id)));
    header.push("verdicts changed".into());
    let mut base = vec!["baseline: the scenarios as they are".to_string()];
    base.extend(claims.iter().map(|c| yes_no(c.holds)));
    base.push("-".into());
    let mut rows = vec![base];
    for (k, name) in variants.iter().enumerate() {
        let mut row = vec![name.to_string()];
        let mut changed = Vec::new();
        for c in claims {
            let holds = c.sensitivity.get(k).is_some_and(|v| v.holds);
            if holds != c.holds {
                changed.push(c.id.to_string());
            }
            row.push(yes_no(holds));
        }
        row.push(if changed.is_empty() {
            "none".into()
        } else {
            changed.join(", ")
        });
        rows.push(row);
    }
    Some((header, rows))
}

/// What the claims table's columns are: with held-out evidence (a study), where it comes
/// from; without (the main job), where to get it.
pub(crate) fn held_out_explained(claims: &[Claim]) -> &'static str {
    if claims.iter().any(|c| c.held_out.is_some()) {
        "\"holds (nominal plant)\" is the in-sample verdict, on the plant the gains were learned \
         on; \"held-out plants\" is the out-of-sample one: the learned gains on plants drawn \
         from paper_sweep.toml's [sweep] ranges (in distribution) and from the wider, \
         off-centre ranges of paper_heldout_ood.toml (out of distribution), 200 plants each, \
         one row per plant in heldout/*.csv, with a 95 % Wilson interval (claim 1 there: the \
         learned gains' cost at most 20 % of the nominal gains' cost)."
    } else {
        "\"holds (nominal plant)\" is the verdict on the plant the gains were learned on. The \
         held-out columns are empty here: `cobot-track study --out DIR` judges the learned \
         gains on 200 plants in distribution and 200 out of it, and writes one row per plant."
    }
}

fn md_table(s: &mut String, header: &[String], rows: &[Vec<String>]) {
    let cell = |t: &str| t.replace('|', "\\|");
    let h: Vec<String> = header.iter().map(|c| cell(c)).collect();
    let _ = writeln!(s, "| {} |\n|{}", h.join(" | "), "---|".repeat(h.len()));
    for r in rows {
        let r: Vec<String> = r.iter().map(|c| cell(c)).collect();
        let _ = writeln!(s, "| {} |", r.join(" | "));
    }
    s.push('\n');
}

/// `claims.md`: the claims table, the sensitivity table and the measured values.
pub fn claims_markdown(claims: &[Claim]) -> String {
    let mut s = String::from("# Paper claims on the MuJoCo plant\n\n");
    let (h, rows) = claims_table(claims);
    md_table(&mut s, &h, &rows);
    s.push_str(held_out_explained(claims));
    s.push_str("\n\n## Every reading side by side\n\n");
    let (h, rows) = readings_table(claims);
    md_table(&mut s, &h, &rows);
    match sensitivity_table(claims) {
        Some((h, rows)) => {
            s.push_str("## Sensitivity: the verdicts under the choices the paper leaves open\n\nEach variant re-learns PDRF's gains and re-judges the claims on the nominal plant.\n\n");
            md_table(&mut s, &h, &rows);
        }
        None => s.push_str(
            "The sensitivity variants, like the held-out plants, run with `cobot-track study \
             --out DIR`.\n\n",
        ),
    }
    s.push_str("## Measured\n\n");
    for c in claims {
        let _ = write!(
            s,
            "### Claim {}\n\n```json\n{}\n```\n\n",
            c.id,
            serde_json::to_string_pretty(&c.measured).unwrap_or_default()
        );
    }
    s
}

/// `baselines/baselines.md`: the baselines' gains, then each baseline's verdicts in PDRF's
/// place (nominal plant, held-out in distribution, out of distribution).
pub(crate) fn baselines_markdown(
    base: &crate::study::baselines::Baselines,
    rows: &[crate::study::baselines::BaselineVerdict],
) -> String {
    let mut s = String::from("# Baselines: learning or high gains?\n\n");
    let _ = writeln!(
        s,
        "- PDR_corner: PDR at the learning box's upper corner, Kp = {:?}, Kd = {:?}.\n\
         - PDR_matched and CT_matched: PDR and computed torque at one arm-wide bandwidth \
         matched to PDRF's learned gains, W = {} rad/s and zeta = {}: the geometric means of \
         the learned gains' per-joint bandwidth and damping ratio, {}. The bandwidth rule \
         then gives PDR_matched Kp = {}, Kd = {} and CT_matched Kp = {}, Kd = {} (1/s^2, \
         1/s): one figure for the whole arm moves stiffness from the joints PDRF made stiff \
         to the others, so these gains may lie outside the learning box.\n\n\
         Each is judged by the claims' criteria in PDRF's place; claim 1 is about the \
         learning and does not apply. Where the learned gains sit at the box's corner (all \
         but Kd2 here), PDR_corner is nearly PDRF itself: the comparison then asks whether \
         the learning found more than the corner.\n",
        base.corner.kp,
        base.corner.kd,
        sig3(base.bandwidth),
        sig3(base.damping_ratio),
        base.per_joint
            .iter()
            .enumerate()
            .map(|(j, p)| format!("joint {}: {} rad/s, {}", j + 1, sig3(p[0]), sig3(p[1])))
            .collect::<Vec<_>>()
            .join("; "),
        list(&base.matched_pdr.kp),
        list(&base.matched_pdr.kd),
        list(&base.matched_ct.kp),
        list(&base.matched_ct.kd),
    );
    let header: Vec<String> = [
        "baseline",
        "claim",
        "reading",
        "holds (nominal plant)",
        "held out, in distribution",
        "held out, out of distribution",
    ]
    .map(String::from)
    .to_vec();
    let body: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            vec![
                r.baseline.clone(),
                r.claim.to_string(),
                r.reading.clone(),
                if r.holds { "yes" } else { "no" }.into(),
                held_out_cell(r.held_out.as_ref()),
                held_out_cell(r.held_out_ood.as_ref()),
            ]
        })
        .collect();
    md_table(&mut s, &header, &body);
    s
}

fn list(v: &[f64]) -> String {
    format!(
        "[{}]",
        v.iter().map(|x| sig3(*x)).collect::<Vec<_>>().join(", ")
    )
}

/// `references/references.md`: per held-out reference, controller and joint, the RMSE and
/// the steady-state max |e| on the nominal plant [deg].
pub(crate) fn references_markdown(refs: &[(String, Vec<ControllerRun>)]) -> String {
    let mut s = String::from(
        "# Held-out references on the learning plant\n\nReferences the learning never saw, on \
         the plant the gains were learned on (paper_sine.toml's perturbed plant, the claims' \
         \"nominal plant\"); PDRF runs the gains learned on the paper's sine.\n\n",
    );
    let header: Vec<String> = [
        "reference",
        "controller",
        "joint",
        "RMSE [deg]",
        "steady-state max |e| [deg]",
        "diverged at [s]",
    ]
    .map(String::from)
    .to_vec();
    let mut body = Vec::new();
    for (name, runs) in refs {
        for r in runs {
            for (j, m) in r.metrics.iter().enumerate() {
                body.push(vec![
                    name.clone(),
                    r.name.clone(),
                    (j + 1).to_string(),
                    sig3(m.rmse_deg),
                    sig3(m.ss_max_abs_deg),
                    r.diverged
                        .as_ref()
                        .map_or("-".into(), |d| format!("{}", d.time)),
                ]);
            }
        }
    }
    md_table(&mut s, &header, &body);
    s
}
