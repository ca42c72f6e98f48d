//! Closed-loop behaviour on MuJoCo: the zero-order-hold bound on an exact model, robustness on
//! the perturbed plant, and determinism.

use crate::common::root;
use cobot_track::config::controller::PerJoint;
use cobot_track::control::{BoundConfig, ControllerConfig};
use cobot_track::dynamics::Dynamics;
use cobot_track::scenario::{ControllerRun, Scenario, ScenarioConfig};
use cobot_track::sim::PerturbationConfig;
use cobot_track::sim::Plant;
use nalgebra::DVector;

fn paper_sine() -> (ScenarioConfig, std::path::PathBuf) {
    ScenarioConfig::load(&root("scenarios/paper_sine.toml")).unwrap()
}

fn pdr(kappa: f64) -> ControllerConfig {
    ControllerConfig::Pdr {
        name: format!("PDR_k{}", kappa * 10.0),
        kp: vec![10.0, 10.0],
        kd: vec![5.0, 5.0],
        gains: None,
        s: vec![5.0, 5.0],
        kappa: PerJoint::All(kappa),
        bound: BoundConfig {
            d0: PerJoint::All(1.0),
            d1: PerJoint::All(0.0),
            d2: PerJoint::All(0.0),
        }
        .into(),
    }
}

fn run(cfg: &ScenarioConfig, dir: &std::path::Path) -> (Scenario, Vec<ControllerRun>) {
    let mut sc = cfg.build(dir).unwrap();
    let runs = sc.run_all().unwrap();
    (sc, runs)
}

fn ss_max_rad(r: &ControllerRun) -> f64 {
    r.metrics
        .iter()
        .fold(0.0f64, |m, j| m.max(j.ss_max_abs_rad))
}

/// Largest change of the commanded torque between two control steps (inf-norm), over the
/// steady-state window: to first order in the control period, the most the held torque
/// differs from the continuous law during one hold.
fn hold_error(sc: &Scenario, r: &ControllerRun) -> f64 {
    let n = r.log.n;
    let from = r.log.len() - (sc.ss_window / sc.plant.control_period()).round() as usize;
    (from.max(1)..r.log.len())
        .map(|k| {
            (0..n)
                .map(|j| (r.log.tau_cmd[k * n + j] - r.log.tau_cmd[(k - 1) * n + j]).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

fn states(sc: &Scenario, r: &ControllerRun) -> Vec<DVector<f64>> {
    let _ = sc;
    (0..r.log.len())
        .map(|k| DVector::from_column_slice(&r.log.q[k * r.log.n..(k + 1) * r.log.n]))
        .collect()
}

#[test]
fn exact_model_errors_stay_within_the_zero_order_hold_bound() {
    let (mut cfg, dir) = paper_sine();
    cfg.plant.perturbation = PerturbationConfig::default(); // plant = nominal model
                                                            // Start on the reference (q_ref(0) = 0, qd_ref(0) = pi^2 / 12), so that no start-up
                                                            // transient is left: what error remains comes from the zero-order hold.
    let w = std::f64::consts::PI / 2.0;
    let v0 = std::f64::consts::PI / 6.0 * w;
    cfg.initial = Some(cobot_track::scenario::InitialConfig {
        q: vec![0.0, 0.0],
        qd: vec![v0, v0],
        keyframe: None,
    });
    cfg.controllers = vec![
        ControllerConfig::Pd {
            name: "PD".into(),
            kp: vec![10.0, 10.0],
            kd: vec![5.0, 5.0],
            gains: None,
            gravity_compensation: false,
        },
        pdr(0.5),
        ControllerConfig::ComputedTorque {
            name: "CT".into(),
            kp: vec![10.0, 10.0],
            kd: vec![5.0, 5.0],
            gains: None,
        },
    ];
    let (sc, runs) = run(&cfg, &dir);
    let (pd, pdr_run, ct) = (&runs[0], &runs[1], &runs[2]);
    let h = |q: &DVector<f64>| sc.nominal.mass_matrix(q);

    // Computed torque on the exact model: the held torque differs from the exact law by
    // dtau with |dtau| <= Delta, so the error obeys exactly  e'' + Kd e' + Kp e = H^-1 dtau,
    // and in steady state |e_j| <= (integral of |h(t)|) * max ||H^-1||_inf * Delta, where h is
    // the impulse response of 1/(s^2 + kd s + kp). For kd = 5, kp = 10 (underdamped,
    // zeta wn = 2.5, wd = sqrt(10 - 6.25)): integral |h| <= 1 / (zeta wn wd).
    let int_h = 1.0 / (2.5 * (10.0f64 - 6.25).sqrt());
    let hinv_max = states(&sc, ct)
        .iter()
        .map(|q| {
            let inv = h(q).try_inverse().unwrap();
            (0..2)
                .map(|i| inv.row(i).iter().map(|v| v.abs()).sum::<f64>())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    let delta_ct = hold_error(&sc, ct);
    // Factor 2: margin for the second-order terms of the first-order hold-error estimate.
    let bound_ct = 2.0 * int_h * hinv_max * delta_ct;
    println!(
        "CT: Delta = {delta_ct:.3e} N m, bound = {bound_ct:.3e} rad, ss max = {:.3e} rad",
        ss_max_rad(ct)
    );
    assert!(ss_max_rad(ct) <= bound_ct);

    // PDR: along the closed loop (paper Eq. 30-44, H_dot - 2C skew),
    //   V' <= -e^T S Kp e - e'^T Kd e' - kappa d0^2 |s|^2 + |s| Delta,
    // so V' < 0 outside  |s| <= Delta / (kappa d0^2),  |e|^2 <= Delta^2 / (4 kappa d0^2 min(S Kp)),
    // and the error ends in the smallest level set of V holding that region:
    //   V* = 1/2 max eig(H) s*^2 + 1/2 max(Kp + S Kd) e*^2,  |e| <= sqrt(2 V* / min(Kp + S Kd)).
    let delta = hold_error(&sc, pdr_run);
    let (kappa, d0, s, kp, kd) = (0.5, 1.0, 5.0, 10.0, 5.0);
    let s_star = delta / (kappa * d0 * d0);
    let e_star = delta / (2.0 * d0 * (kappa * s * kp).sqrt());
    let h_max = states(&sc, pdr_run)
        .iter()
        .map(|q| h(q).symmetric_eigenvalues().max())
        .fold(0.0, f64::max);
    let v_star = 0.5 * h_max * s_star * s_star + 0.5 * (kp + s * kd) * e_star * e_star;
    let bound_pdr = 2.0 * (2.0 * v_star / (kp + s * kd)).sqrt();
    println!(
        "PDR: Delta = {delta:.3e} N m, bound = {bound_pdr:.3e} rad, ss max = {:.3e} rad",
        ss_max_rad(pdr_run)
    );
    assert!(ss_max_rad(pdr_run) <= bound_pdr);

    // Both at least 10 times better than PD at the same gains.
    println!("PD ss max = {:.3e} rad", ss_max_rad(pd));
    assert!(ss_max_rad(pdr_run) * 10.0 <= ss_max_rad(pd));
    assert!(ss_max_rad(ct) * 10.0 <= ss_max_rad(pd));
    // And V is defined for PDR only.
    assert!(
        pdr_run.log.lyapunov.iter().all(|v| v.is_some())
            && ct.log.lyapunov.iter().all(|v| v.is_none())
    );
}

#[test]
fn pdr_error_on_the_perturbed_plant_is_bounded_and_shrinks_with_kappa() {
    let (mut cfg, dir) = paper_sine();
    cfg.controllers = vec![pdr(0.5), pdr(2.0), pdr(8.0), pdr(32.0)];
    let (_, runs) = run(&cfg, &dir);
    let errs: Vec<f64> = runs.iter().map(ss_max_rad).collect();
    println!("ss max |e| [rad] for kappa 0.5, 2, 8, 32: {errs:?}");
    for r in &runs {
        assert!(r.diverged.is_none());
    }
    assert!(errs[0] < 0.2, "bounded: {errs:?}");
    for w in errs.windows(2) {
        assert!(w[1] < w[0], "must shrink as kappa grows: {errs:?}");
    }
    assert!(errs[3] < errs[0] / 4.0, "{errs:?}");
}

#[test]
fn lyapunov_function_decreases_on_the_exact_model_for_a_set_point() {
    // Regulation to a constant reference on the exact model: V never increases (up to the
    // hold error), and ends near zero.
    let (mut cfg, dir) = paper_sine();
    cfg.plant.perturbation = PerturbationConfig::default();
    cfg.reference = cobot_track::reference::ReferenceConfig::Step {
        amplitude: vec![0.2, -0.1],
        start: None,
        time: 0.0,
        smoothing: 0.0,
    };
    cfg.duration = 10.0;
    cfg.controllers = vec![pdr(0.5)];
    let (_, runs) = run(&cfg, &dir);
    let v: Vec<f64> = runs[0].log.lyapunov.iter().map(|v| v.unwrap()).collect();
    let rises = v
        .windows(2)
        .filter(|w| w[1] > w[0] * (1.0 + 1e-6) + 1e-12)
        .count();
    assert_eq!(rises, 0, "V increased {rises} times");
    // The slowest closed-loop mode of joint 1 with the paper's nominal gains is about
    // -0.3 1/s (I1 = 7.561 kg m^2 is large), so V falls by about e^-6 in 10 s.
    assert!(
        v[v.len() - 1] < 1e-2 * v[0],
        "V: {} -> {}",
        v[0],
        v[v.len() - 1]
    );
}

#[test]
fn a_four_dof_spatial_arm_runs_through_the_same_pipeline() {
    // Vectors are sized at run time: the general chain as nominal model, MuJoCo loading the
    // URDF as plant, computed torque and PDR tracking a sum of sines on all four joints.
    let urdf = root("tests/models/spatial4.urdf").display().to_string();
    let text = include_str!("../scenarios/spatial4_sines.toml")
        .replace("\"URDF\"", &format!("\"{urdf}\""));
    let cfg: ScenarioConfig = toml::from_str(&text).unwrap();
    let (sc, runs) = run(&cfg, &root("scenarios"));
    assert_eq!(sc.plant.dof(), 4);
    for r in &runs {
        assert!(
            r.diverged.is_none(),
            "{} diverged: {:?}",
            r.name,
            r.diverged
        );
        assert_eq!(r.metrics.len(), 4);
    }
    let (ct, pdr, pd) = (
        ss_max_rad(&runs[0]),
        ss_max_rad(&runs[1]),
        ss_max_rad(&runs[2]),
    );
    println!("4-DOF ss max |e| [rad]: CT {ct:.2e}, PDR {pdr:.2e}, PD {pd:.2e}");
    // Model-based controllers on an exact model track to within hold-level errors.
    assert!(ct < 1e-3 && pdr < 1e-3, "CT {ct}, PDR {pdr}");
    assert!(pd > 10.0 * ct.max(pdr));
}

#[test]
fn per_joint_robust_terms_equal_scalars_when_equal_and_act_per_joint() {
    let (mut cfg, dir) = paper_sine();
    cfg.duration = 2.0;
    cfg.metrics.steady_state_window = Some(0.5);
    let each = |v: f64| PerJoint::Each(vec![v, v]);
    let mut lists = pdr(0.5);
    if let ControllerConfig::Pdr {
        name, kappa, bound, ..
    } = &mut lists
    {
        *name = "lists".into();
        *kappa = each(0.5);
        if let cobot_track::control::BoundSpec::Coefficients(b) = bound {
            b.d0 = each(1.0);
        }
    }
    // A large robust gain on joint 2 only: joint 1 keeps the scalar run's behaviour.
    let mut joint2 = pdr(0.5);
    if let ControllerConfig::Pdr { name, kappa, .. } = &mut joint2 {
        *name = "joint2".into();
        *kappa = PerJoint::Each(vec![0.5, 32.0]);
    }
    cfg.controllers = vec![pdr(0.5), lists, joint2];
    let (_, runs) = run(&cfg, &dir);
    assert_eq!(
        runs[0].log.tau, runs[1].log.tau,
        "equal lists must act as the scalars"
    );
    assert!(runs[2].metrics[1].ss_max_abs_deg < runs[0].metrics[1].ss_max_abs_deg);
    // A list of the wrong length is refused, naming the key.
    let mut bad = pdr(0.5);
    if let ControllerConfig::Pdr { kappa, .. } = &mut bad {
        *kappa = PerJoint::Each(vec![0.5, 0.5, 0.5]);
    }
    cfg.controllers = vec![bad];
    let e = cfg.build(&dir).err().unwrap().to_string();
    assert!(e.contains("kappa") && e.contains("list of 2"), "{e}");
}

#[test]
fn a_diverged_run_has_no_steady_state_metrics_but_a_time_late_in_the_run() {
    let (mut cfg, dir) = paper_sine();
    cfg.duration = 1.0;
    cfg.metrics.steady_state_window = Some(0.2);
    // Without gravity an arm at rest on its reference stays exactly there until the step at
    // 0.5 s; with an absurd gain the instability starts only after the step.
    cfg.plant.model = root("tests/models/two_link_no_gravity.xml");
    cfg.reference = cobot_track::reference::ReferenceConfig::Step {
        amplitude: vec![0.5, 0.5],
        start: None,
        time: 0.5,
        smoothing: 0.0,
    };
    cfg.plant.perturbation = Default::default();
    cfg.controllers = vec![ControllerConfig::Pd {
        name: "wild".into(),
        kp: vec![1e9, 1e9],
        kd: vec![1.0, 1.0],
        gains: None,
        gravity_compensation: false,
    }];
    let mut sc = cfg.build(&dir).unwrap();
    let runs = sc.run_all().unwrap();
    let d = runs[0].diverged.as_ref().expect("the run diverges");
    assert!(
        d.time >= 0.5 && d.time < 1.0,
        "diverged at {} s: {}",
        d.time,
        d.reason
    );
    let doc = cobot_track::present::tables::metrics_document(&sc, &runs);
    let j = &doc["controllers"]["wild"]["joints"][0];
    assert!(
        j["ss_max_abs_deg"].is_null() && j["ss_mean_abs_deg"].is_null(),
        "{j}"
    );
    assert!(j["rmse_deg"].is_number());
    assert!(doc["controllers"]["wild"]["diverged"]["reason"].is_string());
}

#[test]
fn an_empty_initial_table_means_the_default_start() {
    // An `[initial]` table with neither q nor keyframe (it used to be refused for its empty
    // q) starts where no table does: at rest at the reference's start.
    let (mut cfg, dir) = ScenarioConfig::load(&root("scenarios/paper_step.toml")).unwrap();
    cfg.duration = 0.2;
    cfg.metrics.steady_state_window = Some(0.1);
    cfg.initial = None;
    let (sc, without) = run(&cfg, &dir);
    let start = sc.reference.initial_position();
    let empty: cobot_track::scenario::InitialConfig = toml::from_str("").unwrap();
    cfg.initial = Some(empty);
    let (_, with) = run(&cfg, &dir);
    assert_eq!(without.len(), with.len());
    for (a, b) in without.iter().zip(&with) {
        assert_eq!(&a.log.q[..a.log.n], start.as_slice(), "{}", a.name);
        assert_eq!(a.log.q, b.log.q, "{}", a.name);
    }
}
