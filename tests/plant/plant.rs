//! The MuJoCo plant: declared perturbations read back from the compiled model, servo models
//! driven by torque, zero-order hold, noise and limits.

use crate::common::root;
use cobot_track::dynamics::SerialChain;
use cobot_track::sim::config::*;
use cobot_track::sim::inventory::inventory;
use cobot_track::sim::{Integrator, MujocoPlant, Plant, PlantConfig};

fn plant_config(model: &str) -> PlantConfig {
    PlantConfig {
        model: model.into(),
        seed: 11,
        timestep: None,
        integrator: None,
        control_period: None,
        sampling: Default::default(),
        perturbation: PerturbationConfig::default(),
    }
}

fn build(cfg: &PlantConfig) -> MujocoPlant {
    cfg.build(&root("models")).unwrap()
}

fn perturbed() -> PlantConfig {
    let mut cfg = plant_config("two_link.xml");
    cfg.timestep = Some(0.0005);
    cfg.integrator = Some(Integrator::Euler);
    cfg.control_period = Some(0.002);
    cfg.perturbation = PerturbationConfig {
        bodies: vec![BodyPerturbation {
            body: "link1".into(),
            bodies: Vec::new(),
            mass_scale: 1.2,
            inertia_scale: 0.9,
            com_shift: [0.01, 0.0, -0.002],
        }],
        joints: vec![
            JointPerturbation {
                joint: "joint1".into(),
                joints: Vec::new(),
                damping: Some(0.45),
                damping_scale: None,
                frictionloss: Some(0.05),
                armature: Some(0.02),
                torque_limit: Some(40.0),
            },
            JointPerturbation {
                joint: "joint2".into(),
                joints: Vec::new(),
                damping: None,
                damping_scale: Some(3.0),
                frictionloss: None,
                armature: None,
                torque_limit: None,
            },
        ],
        payload: Some(PayloadConfig {
            body: None,
            mass: 0.5,
            offset: [0.278, 0.0, 0.0],
            inertia: [0.0; 3],
        }),
        disturbance: vec![],
        sensor_noise: None,
    };
    cfg
}

#[test]
fn every_declared_perturbation_reads_back_from_the_compiled_model() {
    let p = build(&perturbed());
    let m = p.compiled_values();
    let principal = |i: &nalgebra::Matrix3<f64>| {
        let mut e: Vec<f64> = i.symmetric_eigen().eigenvalues.iter().copied().collect();
        e.sort_by(f64::total_cmp);
        e
    };
    let b1 = p.body_index("link1").unwrap();
    let b2 = p.body_index("link2").unwrap();
    assert!((m.body_mass[b1] - 4.8152 * 1.2).abs() < 1e-12);
    let sorted = principal(&m.body_inertia[b1]);
    assert!(
        (sorted[0] - 0.0009).abs() < 1e-12 && (sorted[2] - 7.561 * 0.9).abs() < 1e-9,
        "{sorted:?}"
    );
    let c1 = m.body_ipos[b1];
    assert!((c1[0] - 0.142).abs() < 1e-12 && (c1[2] + 0.002).abs() < 1e-12);
    // Payload of 0.5 kg at the tip of link 2: mass, COM and parallel-axis inertia.
    let m2: f64 = 0.7134 + 0.5;
    assert!((m.body_mass[b2] - m2).abs() < 1e-12);
    let c2: f64 = (0.7134 * 0.118 + 0.5 * 0.278) / m2;
    assert!((m.body_ipos[b2][0] - c2).abs() < 1e-12);
    let iyy = 0.116 + 0.7134 * (0.118 - c2).powi(2) + 0.5 * (0.278 - c2).powi(2);
    let i2 = principal(&m.body_inertia[b2]);
    assert!((i2[2] - iyy).abs() < 1e-12, "{i2:?} vs {iyy}");
    let d = p.dof_addresses();
    assert_eq!(m.dof_damping[d[0]], 0.45);
    assert!((m.dof_damping[d[1]] - 0.3).abs() < 1e-15);
    assert_eq!(m.dof_frictionloss[d[0]], 0.05);
    assert_eq!(m.dof_armature[d[0]], 0.02);
    assert_eq!(p.torque_limits(), &[40.0, f64::INFINITY]);
    assert_eq!(m.timestep, 0.0005);
    assert_eq!(p.integrator(), Some(Integrator::Euler));
    assert_eq!(p.substeps(), 4);
    assert!((p.control_period() - 0.002).abs() < 1e-15);
}

#[test]
fn inventory_names_each_difference_and_its_source() {
    let chain = SerialChain::from_urdf(&root("models/two_link.urdf")).unwrap();
    let inv = inventory(chain.model(), &build(&perturbed()));
    let items: Vec<(&str, &str)> = inv
        .differences
        .iter()
        .map(|e| (e.item.as_str(), e.source.as_str()))
        .collect();
    for want in [
        "link1.mass [kg]",
        "link1.com [m]",
        "link1.inertia about COM [kg m^2]",
        "link2.mass [kg]",
        "joint1.damping [N m s/rad]",
        "joint2.damping [N m s/rad]",
        "joint1.frictionloss [N m]",
        "joint1.armature [kg m^2]",
        "joint1.torque_limit [N m]",
    ] {
        assert!(
            items
                .iter()
                .any(|(i, s)| *i == want && *s == "perturbation"),
            "missing {want}: {items:?}"
        );
    }
    // The unperturbed MJCF matches the nominal URDF exactly.
    let clean = inventory(chain.model(), &build(&plant_config("two_link.xml")));
    assert!(clean.differences.is_empty(), "{clean}");
}

#[test]
fn inventory_reports_kinematic_differences() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root("models/two_link.xml"))
        .unwrap()
        .replace(
            r#"<body name="link2" pos="0.31 0 0">"#,
            r#"<body name="link2" pos="0.40 0 0">"#,
        );
    std::fs::write(dir.path().join("arm.xml"), text).unwrap();
    let chain = SerialChain::from_urdf(&root("models/two_link.urdf")).unwrap();
    let plant = plant_config("arm.xml").build(dir.path()).unwrap();
    let inv = inventory(chain.model(), &plant);
    let items: Vec<&str> = inv.differences.iter().map(|e| e.item.as_str()).collect();
    assert_eq!(
        items,
        vec!["joint2.anchor from the first joint at q = 0 [m]"],
        "{inv}"
    );
}

#[test]
fn inventory_reports_values_already_in_the_model_file() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root("models/two_link.xml"))
        .unwrap()
        .replace(
            r#"<joint name="joint2" damping="0.1"/>"#,
            r#"<joint name="joint2" damping="0.1" armature="0.05" frictionloss="0.2"/>"#,
        );
    std::fs::write(dir.path().join("arm.xml"), text).unwrap();
    let chain = SerialChain::from_urdf(&root("models/two_link.urdf")).unwrap();
    let plant = plant_config("arm.xml").build(dir.path()).unwrap();
    let inv = inventory(chain.model(), &plant);
    let found: Vec<_> = inv
        .differences
        .iter()
        .filter(|e| e.source == "model file")
        .map(|e| e.item.clone())
        .collect();
    assert_eq!(
        found,
        vec!["joint2.frictionloss [N m]", "joint2.armature [kg m^2]"]
    );
}

fn run_open_loop(p: &mut MujocoPlant, tau: &[f64], steps: usize) -> Vec<f64> {
    let mut applied = vec![0.0; p.dof()];
    for _ in 0..steps {
        p.apply(tau, &mut applied).unwrap();
    }
    let s = p.true_state();
    s.q.into_iter().chain(s.qd).collect()
}

#[test]
fn servo_model_is_driven_by_torque() {
    let mut servo = plant_config("../tests/models/two_link_servo.xml")
        .build(&root("models"))
        .unwrap();
    assert!(servo
        .notices()
        .iter()
        .any(|n| n.contains("servo1") && n.contains("switched off")));
    let mut motor = build(&plant_config("two_link.xml"));
    let a = run_open_loop(&mut servo, &[9.0, 0.5], 500);
    let b = run_open_loop(&mut motor, &[9.0, 0.5], 500);
    assert_eq!(
        a, b,
        "a servo model must move exactly like the torque-driven one"
    );
    // And it really moved (a servo holding q = 0 would not).
    assert!(a[0].abs() > 1e-3);
}

#[test]
fn disturbance_enters_as_in_eq_6() {
    // Xi on the left-hand side: a constant Xi = 2 N m is the same as commanding tau - 2.
    let mut cfg = plant_config("two_link.xml");
    cfg.perturbation.disturbance = vec![DisturbanceConfig::Constant {
        joint: "joint1".into(),
        value: 2.0,
    }];
    let mut with = build(&cfg);
    let mut without = build(&plant_config("two_link.xml"));
    let a = run_open_loop(&mut with, &[10.0, 0.0], 300);
    let b = run_open_loop(&mut without, &[8.0, 0.0], 300);
    assert_eq!(a, b);
}

#[test]
fn torque_limit_clips_the_applied_torque() {
    let mut p = build(&perturbed());
    let mut applied = [0.0; 2];
    p.apply(&[100.0, -3.0], &mut applied).unwrap();
    assert_eq!(applied, [40.0, -3.0]);
    p.apply(&[-100.0, 0.0], &mut applied).unwrap();
    assert_eq!(applied[0], -40.0);
}

#[test]
fn sensor_noise_is_seeded_and_has_the_declared_spread() {
    let mut cfg = plant_config("two_link.xml");
    cfg.perturbation.sensor_noise = Some(SensorNoiseConfig {
        q_std: vec![0.01, 0.0],
        qd_std: vec![0.0, 0.1],
    });
    let mut p = build(&cfg);
    let mut again = build(&cfg);
    let truth = p.true_state();
    let n = 4000;
    let (mut s0, mut s1) = (0.0, 0.0);
    for _ in 0..n {
        let m = p.measure();
        assert_eq!(m, again.measure());
        assert_eq!(m.q[1], truth.q[1]);
        assert_eq!(m.qd[0], truth.qd[0]);
        s0 += (m.q[0] - truth.q[0]).powi(2);
        s1 += (m.qd[1] - truth.qd[1]).powi(2);
    }
    let (sd0, sd1) = ((s0 / n as f64).sqrt(), (s1 / n as f64).sqrt());
    assert!((sd0 - 0.01).abs() < 0.001, "{sd0}");
    assert!((sd1 - 0.1).abs() < 0.01, "{sd1}");
}

#[test]
fn control_period_holds_the_torque_over_whole_physics_steps() {
    let mut cfg = plant_config("two_link.xml");
    cfg.control_period = Some(0.005);
    let mut p = build(&cfg);
    let mut applied = [0.0; 2];
    p.apply(&[1.0, 1.0], &mut applied).unwrap();
    assert!((p.time() - 0.005).abs() < 1e-12);
    cfg.control_period = Some(0.0015);
    let e = cfg
        .build(&root("models"))
        .err()
        .expect("0.0015 s is not a multiple of 1 ms");
    assert!(e.to_string().contains("plant.control_period"), "{e}");
}

#[test]
fn reset_restarts_the_same_realisation() {
    let mut cfg = perturbed();
    cfg.perturbation.disturbance = vec![DisturbanceConfig::Noise {
        joint: "joint2".into(),
        std: 0.2,
        cutoff_hz: 4.0,
        components: 16,
    }];
    let mut p = build(&cfg);
    let a = run_open_loop(&mut p, &[8.0, 0.3], 200);
    p.reset(&[0.0, 0.0], &[0.0, 0.0]).unwrap();
    let b = run_open_loop(&mut p, &[8.0, 0.3], 200);
    assert_eq!(a, b);
}

#[test]
fn divergence_is_reported_not_panicked() {
    let mut p = build(&plant_config("two_link.xml"));
    let mut applied = [0.0; 2];
    let e = p.apply(&[f64::NAN, 0.0], &mut applied).unwrap_err();
    assert!(e.to_string().contains("non-finite torque"), "{e}");
    let mut p = build(&plant_config("two_link.xml"));
    let mut res = Ok(());
    for _ in 0..2000 {
        res = p.apply(&[1e12, -1e12], &mut applied);
        if res.is_err() {
            break;
        }
    }
    let e = res.unwrap_err();
    assert!(e.to_string().contains("diverged"), "{e}");
}

#[test]
fn urdf_and_mjcf_plants_of_the_same_arm_move_alike() {
    // MuJoCo loads the URDF too; with the same integrator and timestep both files are one arm.
    let mut urdf_cfg = plant_config("two_link.urdf");
    urdf_cfg.timestep = Some(0.001);
    urdf_cfg.integrator = Some(Integrator::Rk4);
    let mut urdf = build(&urdf_cfg);
    let mut mjcf = build(&plant_config("two_link.xml"));
    assert_eq!(urdf.joint_names(), mjcf.joint_names());
    let a = run_open_loop(&mut urdf, &[9.5, 0.4], 800);
    let b = run_open_loop(&mut mjcf, &[9.5, 0.4], 800);
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() < 1e-9, "{a:?} vs {b:?}");
    }
    assert!(a[0].abs() > 1e-2, "the arm moved");
}

#[test]
fn the_bench_replay_follows_the_closed_loop_bit_for_bit() {
    // `bench` times bare mj_step replaying a closed-loop run's forces (applied torque minus
    // the disturbance at each physics step): it must retrace the run exactly, or the two
    // timings would compare different physics. Paper scenario: disturbance and substeps.
    use cobot_track::closed_loop::RunLog;
    use cobot_track::scenario::Scenario;
    let mut sc = Scenario::from_file(&root("scenarios/paper_sine.toml")).unwrap();
    assert!(!sc.plant.disturbance().is_empty());
    let k = sc.controller_index("PDR").unwrap();
    let mut log = RunLog::with_capacity(sc.plant.dof(), sc.steps());
    sc.simulate(k, &mut log).unwrap();
    let q_end = sc.plant.true_state().q;
    let (q0, qd0) = (sc.options.q0.clone(), sc.options.qd0.clone());
    let replay = sc.plant.time_replay(&q0, &qd0, &log.tau).unwrap();
    assert_eq!(replay.q_end, q_end);
    // Forces off by 1e-9 N m on one step end elsewhere: the comparison can fail.
    let mut undisturbed = log.tau.clone();
    undisturbed[0] += 1e-9;
    let off = sc.plant.time_replay(&q0, &qd0, &undisturbed).unwrap();
    assert_ne!(off.q_end, q_end);
}

/// arm7 (tests/models) with `payload`, built from `dir` (which holds the model as arm7.xml).
fn arm7_with(dir: &std::path::Path, payload: Option<PayloadConfig>) -> MujocoPlant {
    let mut cfg = plant_config("arm7.xml");
    cfg.perturbation.payload = payload;
    cfg.build(dir).unwrap()
}

#[test]
fn a_payload_on_a_welded_body_moves_with_the_body_it_is_welded_to() {
    // The tool has no joint: it is welded to link7 at a rotated pose. A payload in the tool's
    // frame must give the dynamics of the same mass and inertia written into the model file
    // as a body welded to the tool (MuJoCo composes those itself).
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root("tests/models/arm7.xml")).unwrap();
    std::fs::write(tmp.path().join("arm7.xml"), &text).unwrap();
    let payload = PayloadConfig {
        body: Some("tool".into()),
        mass: 0.8,
        offset: [0.02, -0.03, 0.05],
        inertia: [0.002, 0.003, 0.004],
    };
    let welded = arm7_with(tmp.path(), Some(payload.clone()));
    assert!(
        welded
            .notices()
            .iter()
            .any(|n| n.contains("'tool'") && n.contains("'link7'")),
        "{:?}",
        welded.notices()
    );
    let in_file = tmp.path().join("in_file");
    std::fs::create_dir_all(&in_file).unwrap();
    let extra = "<site name=\"tip\"";
    assert!(text.contains(extra));
    let edited = text.replacen(
        extra,
        "<body name=\"load\" pos=\"0.02 -0.03 0.05\"><inertial pos=\"0 0 0\" mass=\"0.8\" \
         diaginertia=\"0.002 0.003 0.004\"/></body>\n<site name=\"tip\"",
        1,
    );
    std::fs::write(in_file.join("arm7.xml"), edited).unwrap();
    let truth = arm7_with(&in_file, None);
    let bare = arm7_with(tmp.path(), None);
    let q = [0.3, 0.5, -0.4, -1.2, 0.6, 0.8, -0.7];
    let qd = [0.2, -0.1, 0.3, 0.1, -0.2, 0.4, 0.5];
    let (h, b) = welded.mass_and_bias(&q, &qd).unwrap();
    let (h_true, b_true) = truth.mass_and_bias(&q, &qd).unwrap();
    let (h_bare, _) = bare.mass_and_bias(&q, &qd).unwrap();
    let worst = |a: &[f64], c: &[f64]| {
        a.iter()
            .zip(c)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    assert!(
        worst(&h, &h_true) < 1e-12,
        "H differs by {:e}",
        worst(&h, &h_true)
    );
    assert!(
        worst(&b, &b_true) < 1e-12,
        "bias differs by {:e}",
        worst(&b, &b_true)
    );
    // The payload changed the dynamics at all (a payload dropped would pass the above only
    // if the reference were dropped too).
    assert!(worst(&h, &h_bare) > 1e-3);

    // A point mass on the tool equals the same point mass on link7 at the tool's pose.
    let r = nalgebra::Rotation3::from_euler_angles(0.1, 0.2, 0.3);
    let at =
        nalgebra::Vector3::new(0.001, 0.002, 0.045) + r * nalgebra::Vector3::new(0.02, -0.03, 0.05);
    let point = |body: &str, offset: [f64; 3]| PayloadConfig {
        body: Some(body.into()),
        mass: 0.8,
        offset,
        inertia: [0.0; 3],
    };
    let on_tool = arm7_with(tmp.path(), Some(point("tool", [0.02, -0.03, 0.05])));
    let on_link7 = arm7_with(tmp.path(), Some(point("link7", [at.x, at.y, at.z])));
    let (h1, _) = on_tool.mass_and_bias(&q, &qd).unwrap();
    let (h2, _) = on_link7.mass_and_bias(&q, &qd).unwrap();
    assert!(
        worst(&h1, &h2) < 1e-12,
        "H differs by {:e}",
        worst(&h1, &h2)
    );
}
