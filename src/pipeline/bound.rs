//! `bound`: the robust law's assumption and guarantee measured against the theory
//! (docs/control.md#derived-bound, #eq-19-along-a-run, #ultimate-bound). For every PDR / PDRF
//! run of a scenario, the fraction of steps where the true uncertainty exceeds the bound
//! (paper Eq. 19); then a kappa sweep of PDR with the derived bound, comparing the predicted
//! ultimate bound (paper Eqs. 42-47) with the measured final `‖phi‖`.

use super::LoadOptions;
use std::path::{Path, PathBuf};

use nalgebra::DVector;
use serde_json::{json, Value};

use super::{refs, write_figures, Outcome};
use crate::config::controller::{BoundSpec, ControllerConfig, PerJoint};
use crate::config::scenario::ScenarioConfig;
use crate::control::bound::{inertia_eigen_range, ultimate_bound, violation_fractions};
use crate::control::{DerivedInputs, FeedbackGains, RobustBound};
use crate::dynamics::{Dynamics, JointKind};
use crate::present::figures::{self, Figure};
use crate::scenario::{ControllerRun, Scenario};
use crate::sim::uncertainty::missing_uncertainty;
use crate::sim::Plant;
use crate::util::error::{Context, Error, Result};
use crate::util::opt::Opt;
use crate::util::output::Staging;

/// The kappa values of the sweep when none are given.
pub const DEFAULT_KAPPAS: [f64; 5] = [0.5, 2.0, 8.0, 32.0, 128.0];
/// At most this many kappa values.
pub(crate) const MAX_KAPPAS: usize = 64;
/// Configurations sampled for H's eigenvalue range (plus the centre of the box).
pub(crate) const INERTIA_SAMPLES: usize = 4096;

/// Checks a kappa list: 1 to [`MAX_KAPPAS`] entries, each finite and > 0.
pub fn check_kappas(kappas: &[f64]) -> Result<()> {
    if kappas.is_empty() || kappas.len() > MAX_KAPPAS {
        return Err(Error::Config(format!(
            "{opt_kappa}: {} values; give 1 to {MAX_KAPPAS}",
            kappas.len(),
            opt_kappa = Opt::Kappa
        )));
    }
    for (i, k) in kappas.iter().enumerate() {
        if !(k.is_finite() && *k > 0.0) {
            return Err(Error::Config(format!(
                "{opt_kappa}: value {} = {k}: kappa must be finite and > 0",
                i + 1,
                opt_kappa = Opt::Kappa
            )));
        }
    }
    Ok(())
}

/// `|Xi|` and `d` along a run (row-major, n per step), with the law's slopes `lambda`:
/// `Xi = tau^(q, qd, qd_r, qdd_r) - tau_plant(q, qd, qd_r, qdd_r) - Xi_ext(t)` at the logged
/// true state.
pub(super) fn xi_and_d(
    sc: &Scenario,
    r: &ControllerRun,
    lambda: &[f64],
    bound: &RobustBound,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let n = sc.plant.dof();
    let log = &r.log;
    let (mut a, mut b, mut qdd_ref) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut rows = Vec::with_capacity(log.len() * 4 * n);
    for k in 0..log.len() {
        let at = |v: &[f64]| v[k * n..(k + 1) * n].to_vec();
        let (q, qd, q_ref, qd_ref) = (at(&log.q), at(&log.qd), at(&log.q_ref), at(&log.qd_ref));
        sc.reference.eval(log.t[k], &mut a, &mut b, &mut qdd_ref);
        let qd_r: Vec<f64> = (0..n)
            .map(|i| qd_ref[i] - lambda[i] * (q[i] - q_ref[i]))
            .collect();
        let qdd_r: Vec<f64> = (0..n)
            .map(|i| qdd_ref[i] - lambda[i] * (qd[i] - qd_ref[i]))
            .collect();
        rows.extend(q.iter().chain(&qd).chain(&qd_r).chain(&qdd_r));
    }
    let plant = sc.plant.christoffel_torques(&rows)?;
    let mut xi = Vec::with_capacity(log.len() * n);
    let mut d = vec![0.0; log.len() * n];
    let mut ext = vec![0.0; n];
    for (k, row) in rows.chunks_exact(4 * n).enumerate() {
        let v = |j: usize| DVector::from_column_slice(&row[j * n..(j + 1) * n]);
        let nominal = sc.nominal.model_torque(&v(0), &v(1), &v(2), &v(3));
        sc.plant.disturbance().eval(log.t[k], &mut ext);
        xi.extend((0..n).map(|i| nominal[i] - plant[k * n + i] - ext[i]));
        let (q, rest) = row.split_at(n);
        let (qd, rest) = rest.split_at(n);
        let (qd_r, qdd_r) = rest.split_at(n);
        bound.eval_into(q, qd, qd_r, qdd_r, &mut d[k * n..(k + 1) * n]);
    }
    Ok((xi, d))
}

fn fractions_json(xi: &[f64], d: &[f64], n: usize) -> Value {
    let (per, any) = violation_fractions(xi, d, n);
    json!({ "per_joint": per, "overall": any })
}

/// `‖phi(t)‖ = sqrt(‖e‖^2 + ‖e_dot‖^2)` at every logged step.
fn phi_norm(r: &ControllerRun) -> Vec<(f64, f64)> {
    let (log, n) = (&r.log, r.log.n);
    (0..log.len())
        .map(|k| {
            let s: f64 = (k * n..(k + 1) * n)
                .map(|j| (log.q[j] - log.q_ref[j]).powi(2) + (log.qd[j] - log.qd_ref[j]).powi(2))
                .sum();
            (log.t[k], s.sqrt())
        })
        .collect()
}

/// The largest `‖phi‖` over the final window (NaN for a run that diverged).
pub(super) fn final_norm(r: &ControllerRun, duration: f64, window: f64) -> f64 {
    if r.diverged.is_some() {
        return f64::NAN;
    }
    phi_norm(r)
        .into_iter()
        .filter(|(t, _)| *t >= duration - window - 1e-12)
        .map(|(_, p)| p)
        .fold(f64::NAN, f64::max)
}

/// The joint ranges H is sampled over: the model file's, or one turn for a revolute joint.
pub(super) fn sample_box(sc: &Scenario) -> Result<Vec<(f64, f64)>> {
    let units = &sc.chain.bodies;
    sc.plant
        .joint_ranges()
        .iter()
        .zip(units)
        .enumerate()
        .map(|(j, (r, b))| match (r, b.kind) {
            (Some(r), _) => Ok(*r),
            (None, JointKind::Revolute) => Ok((-std::f64::consts::PI, std::f64::consts::PI)),
            (None, JointKind::Prismatic) => Err(Error::Config(format!(
                "joint {} ({}): a prismatic joint without a range in the model file; H's \
                 eigenvalue range cannot be sampled",
                j + 1,
                b.joint
            ))),
        })
        .collect()
}

/// The Eq. 19 check of every PDR / PDRF run, with its own bound and with the derived one.
fn eq19_runs(sc: &Scenario, runs: &[ControllerRun]) -> Result<Vec<Value>> {
    let n = sc.plant.dof();
    let inputs = sc.derived.as_ref().map(|r| DerivedInputs {
        chain: &sc.chain,
        record: r,
    });
    let mut out = Vec::new();
    for (c, r) in sc.config.controllers.iter().zip(runs) {
        let key = format!("controller '{}'", c.name());
        let Some((lambda, _, own)) = c.robust_parts(&sc.nominal, &key, inputs)? else {
            continue;
        };
        let (xi, d) = xi_and_d(sc, r, &lambda, &own)?;
        let mut v = json!({
            "controller": r.name,
            "bound": if matches!(own, RobustBound::Derived(_)) { "derived" } else { "coefficients" },
            "diverged": r.diverged.is_some(),
            "diverged_at_s": r.diverged.as_ref().map(|d| d.time),
            "eq19_violation_fraction": fractions_json(&xi, &d, n),
            "max_abs_xi": (0..n).map(|i| xi.iter().skip(i).step_by(n).fold(0.0_f64, |m, x| m.max(x.abs()))).collect::<Vec<_>>(),
        });
        if let (Some(inp), false) = (inputs, matches!(own, RobustBound::Derived(_))) {
            let derived = ControllerConfig::Pdr {
                name: r.name.clone(),
                kp: vec![1.0; n],
                kd: vec![1.0; n],
                gains: None,
                s: lambda.clone(),
                kappa: PerJoint::All(1.0),
                bound: BoundSpec::Derived(None),
            };
            if let Some((_, _, db)) = derived.robust_parts(&sc.nominal, &key, Some(inp))? {
                let (_, dd) = xi_and_d(sc, r, &lambda, &db)?;
                v["derived_bound_violation_fraction"] = fractions_json(&xi, &dd, n);
            }
        }
        out.push(v);
    }
    Ok(out)
}

/// One kappa of the sweep: the scenario's first PDR controller with the derived bound.
struct SweepPoint {
    kappa: f64,
    run: ControllerRun,
    json: Value,
}

fn sweep_point(
    base: &ScenarioConfig,
    dir: &Path,
    template: &ControllerConfig,
    kappa: f64,
    mu: (f64, f64),
) -> Result<SweepPoint> {
    let ControllerConfig::Pdr {
        name,
        kp,
        kd,
        gains,
        s,
        ..
    } = template
    else {
        return Err(Error::Config(
            "the kappa sweep needs a pdr controller".into(),
        ));
    };
    let mut cfg = base.clone();
    cfg.controllers = vec![ControllerConfig::Pdr {
        name: format!("{name}_derived"),
        kp: kp.clone(),
        kd: kd.clone(),
        gains: *gains,
        s: s.clone(),
        kappa: PerJoint::All(kappa),
        bound: BoundSpec::Derived(None),
    }];
    let mut one = cfg.build(dir).context("building the kappa sweep's PDR")?;
    let run = one.run_controller(0)?;
    let n = one.plant.dof();
    let key = format!("controller '{name}_derived'");
    let (lambda, kappas, bound) = derived_parts(&one, &cfg.controllers[0], &key)?;
    let (xi, d) = xi_and_d(&one, &run, &lambda, &bound)?;
    let gains = FeedbackGains {
        kp: kp.clone(),
        kd: kd.clone(),
    };
    let u = ultimate_bound(&gains, &lambda, &kappas, mu)?;
    let measured = final_norm(&run, one.options.duration, one.ss_window);
    let json = json!({
        "kappa": kappa,
        "controller": run.name,
        "diverged": run.diverged.as_ref().map(|d| json!({"time": d.time, "reason": d.reason})),
        "eq19_violation_fraction": fractions_json(&xi, &d, n),
        "rho1": u.rho1, "rho2": u.rho2, "rho3": u.rho3, "iota": u.iota, "radius": u.radius,
        "predicted_ultimate_bound": u.bound,
        "measured_final_norm": measured,
        "within_prediction": measured <= u.bound,
    });
    Ok(SweepPoint { kappa, run, json })
}

/// The sweep points in kappa order, computed on up to as many threads as there are cores
/// (each point builds its own plant, so the numbers do not depend on the thread count).
fn sweep(
    base: &ScenarioConfig,
    dir: &Path,
    template: &ControllerConfig,
    kappas: &[f64],
    mu: (f64, f64),
) -> Result<Vec<SweepPoint>> {
    let threads = std::thread::available_parallelism().map_or(1, |t| t.get());
    let chunk = kappas.len().div_ceil(threads.clamp(1, kappas.len().max(1)));
    outln!(
        "  {}: PDR with the derived bound, kappa = {kappas:?}",
        base.name
    );
    let parts: Vec<Result<Vec<SweepPoint>>> = std::thread::scope(|s| {
        let handles: Vec<_> = kappas
            .chunks(chunk.max(1))
            .map(|ks| {
                s.spawn(move || {
                    ks.iter()
                        .map(|&k| sweep_point(base, dir, template, k, mu))
                        .collect::<Result<Vec<_>>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(Error::Model("a kappa sweep thread panicked".into())))
            })
            .collect()
    });
    let mut points = Vec::new();
    for p in parts {
        points.extend(p?);
    }
    Ok(points)
}

fn derived_parts(
    sc: &Scenario,
    c: &ControllerConfig,
    key: &str,
) -> Result<(Vec<f64>, Vec<f64>, RobustBound)> {
    let record = sc
        .derived
        .as_ref()
        .ok_or_else(|| missing_uncertainty(&format!("{key}.bound = \"derived\"")))?;
    let inputs = DerivedInputs {
        chain: &sc.chain,
        record,
    };
    c.robust_parts(&sc.nominal, key, Some(inputs))?
        .ok_or_else(|| Error::Config(format!("{key}: not a pdr controller")))
}

/// The bound analysis of a scenario that has run (`runs`: its controllers' runs, in order):
/// the JSON entry of `bound.json` and its figures, named after the scenario.
pub fn analyse(
    sc: &Scenario,
    runs: &[ControllerRun],
    kappas: &[f64],
) -> Result<(Value, Vec<(String, Figure)>)> {
    check_kappas(kappas)?;
    let name = sc.config.name.clone();
    let template = sc
        .config
        .controllers
        .iter()
        .find(|c| matches!(c, ControllerConfig::Pdr { .. }))
        .ok_or_else(|| {
            Error::Config(format!(
                "{name}: the kappa sweep needs a controller of type \"pdr\" (its gains and s are used)"
            ))
        })?;
    let eq19 = eq19_runs(sc, runs)?;
    if sc.derived.is_none() {
        // Eq. 19 with each controller's own bound still applies; the sweep needs d.
        let why = format!(
            "{name}: the kappa sweep (PDR with bound = \"derived\") is skipped: the scenario \
             declares no [uncertainty] table and no [sweep] to derive d from \
             (docs/control.md#derived-bound)"
        );
        outln!("note: {why}");
        let doc = json!({
            "scenario": name,
            "runs": eq19,
            "kappa_sweep": [],
            "kappa_sweep_skipped": why,
        });
        return Ok((doc, Vec::new()));
    }
    let mu = inertia_eigen_range(sc.nominal.as_ref(), &sample_box(sc)?, INERTIA_SAMPLES);
    let points = sweep(&sc.config, &sc.dir, template, kappas, mu)?;
    let doc = json!({
        "scenario": name,
        "uncertainty": sc.config.uncertainty,
        "derived": sc.derived,
        "h_eigen_range": {
            "mu_min": mu.0, "mu_max": mu.1, "samples": INERTIA_SAMPLES + 1,
            "how": "nominal H at the centre of the joint ranges and at uniform random configurations in them (one turn for a revolute joint without a range)",
        },
        "runs": eq19,
        "kappa_sweep": points.iter().map(|p| p.json.clone()).collect::<Vec<_>>(),
    });
    let figs = sweep_figures(&name, &points);
    Ok((doc, figs))
}

fn sweep_figures(name: &str, points: &[SweepPoint]) -> Vec<(String, Figure)> {
    let curves: Vec<figures::PhiCurve> = points
        .iter()
        .map(|p| figures::PhiCurve {
            kappa: p.kappa,
            norm: phi_norm(&p.run),
            predicted: p.json["predicted_ultimate_bound"]
                .as_f64()
                .unwrap_or(f64::NAN),
            measured: p.json["measured_final_norm"].as_f64().unwrap_or(f64::NAN),
        })
        .collect();
    vec![
        (
            format!("{name}_phi_norm"),
            figures::phi_norm_with_bound(name, &curves),
        ),
        (
            format!("{name}_kappa_sweep"),
            figures::kappa_sweep(name, &curves),
        ),
    ]
}

/// Runs the analysis of each scenario and writes `prefix`bound.json and `prefix`figures/.
pub(crate) fn write_bound(
    staging: &Staging,
    prefix: &str,
    entries: Vec<(Value, Vec<(String, Figure)>)>,
) -> Result<()> {
    let mut docs = Vec::new();
    let mut figs = Vec::new();
    for (d, f) in entries {
        docs.push(d);
        figs.extend(f);
    }
    let doc = json!({ "scenarios": docs });
    staging.write(
        &format!("{prefix}bound.json"),
        serde_json::to_string_pretty(&doc)? + "\n",
    )?;
    write_figures(staging, prefix, figs)?;
    Ok(())
}

/// `cobot-track bound SCENARIO --out DIR [--kappa LIST]`.
pub fn bound(
    scenario: &Path,
    out: &Path,
    force: bool,
    kappas: &[f64],
    load: &LoadOptions,
) -> Result<(PathBuf, Outcome)> {
    check_kappas(kappas)?;
    let mut sc = super::run::load_scenario(scenario, load)?;
    let inputs = super::run::inputs_of(scenario, &sc);
    let staging = Staging::create(out, force, "bound", &refs(&inputs))?;
    let runs = sc.run_all().context("running the scenario")?;
    let entry = analyse(&sc, &runs, kappas)?;
    print_summary(&entry.0);
    write_bound(&staging, "", vec![entry])?;
    let dir = staging.commit()?;
    outln!("wrote {}", dir.display());
    Ok((dir, Outcome::from_runs(&runs)))
}

/// One line per run and per kappa; a run that diverged says so, with its time, before
/// anything measured on the steps it had.
pub(crate) fn print_summary(doc: &Value) {
    let name = doc["scenario"].as_str().unwrap_or("");
    let pct = |f: &Value| 100.0 * f["overall"].as_f64().unwrap_or(f64::NAN);
    for r in doc["runs"].as_array().into_iter().flatten() {
        let (ctrl, bound) = (
            r["controller"].as_str().unwrap_or(""),
            r["bound"].as_str().unwrap_or(""),
        );
        let f = pct(&r["eq19_violation_fraction"]);
        match r["diverged_at_s"].as_f64() {
            Some(t) => outln!(
                "{name} {ctrl}: DIVERGED at t = {t:.4} s; Eq. 19 violated on {f:.1} % of the \
                 steps before ({bound} bound)"
            ),
            None => outln!("{name} {ctrl}: Eq. 19 violated on {f:.1} % of steps ({bound} bound)"),
        }
    }
    for p in doc["kappa_sweep"].as_array().into_iter().flatten() {
        let predicted = p["predicted_ultimate_bound"].as_f64().unwrap_or(f64::NAN);
        let f = pct(&p["eq19_violation_fraction"]);
        match p["diverged"]["time"].as_f64() {
            Some(t) => outln!(
                "{name} kappa = {}: DIVERGED at t = {t:.4} s (no final ‖phi‖; predicted ultimate \
                 bound {predicted:.4}); Eq. 19 violated on {f:.1} % of the steps before",
                p["kappa"]
            ),
            None => outln!(
                "{name} kappa = {}: predicted ultimate bound {predicted:.4}, measured final ‖phi‖ {:.4}, Eq. 19 violated on {f:.1} %",
                p["kappa"],
                p["measured_final_norm"].as_f64().unwrap_or(f64::NAN),
            ),
        }
    }
}
