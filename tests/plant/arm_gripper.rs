//! A 7-DOF arm with a two-finger gripper: `[arm] joints` selects the arm, the fingers are
//! held by their servo in the plant and fixed in the nominal model, and the joints pair
//! across files with different names. Bad selections and maps fail cleanly.

use std::path::Path;

use crate::common::{assert_clean_failure, root, run, run_in};
use cobot_track::closed_loop::simulate;
use cobot_track::scenario::Scenario;
use cobot_track::sim::{MujocoPlant, Plant, State};

const SCENARIO: &str = "tests/scenarios/arm7_gripper_sine.toml";

/// The plant, watching the fingers' band of positions at every control step.
struct Watch<'a> {
    inner: &'a mut MujocoPlant,
    fingers: Vec<usize>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

impl Plant for Watch<'_> {
    fn dof(&self) -> usize {
        self.inner.dof()
    }
    fn joint_names(&self) -> &[String] {
        self.inner.joint_names()
    }
    fn control_period(&self) -> f64 {
        self.inner.control_period()
    }
    fn time(&self) -> f64 {
        self.inner.time()
    }
    fn reset(&mut self, q0: &[f64], qd0: &[f64]) -> cobot_track::Result<()> {
        self.inner.reset(q0, qd0)
    }
    fn true_state(&self) -> State {
        self.inner.true_state()
    }
    fn sense(&mut self, truth: &mut State, measured: &mut State) {
        self.inner.sense(truth, measured)
    }
    fn apply(&mut self, tau: &[f64], applied: &mut [f64]) -> cobot_track::Result<()> {
        self.inner.apply(tau, applied)?;
        let q = self.inner.all_positions();
        for (k, &f) in self.fingers.iter().enumerate() {
            self.lo[k] = self.lo[k].min(q[f]);
            self.hi[k] = self.hi[k].max(q[f]);
        }
        Ok(())
    }
}

#[test]
fn the_gripper_holds_while_every_controller_tracks() {
    let mut sc = Scenario::from_file(&root(SCENARIO)).unwrap();
    assert_eq!(sc.plant.dof(), 7);
    assert_eq!(sc.chain.dof(), 7);
    let names: Vec<String> = sc.plant.all_joints().into_iter().map(|j| j.0).collect();
    let fingers: Vec<usize> = ["finger_left", "finger_right"]
        .iter()
        .map(|f| names.iter().position(|n| n == f).unwrap())
        .collect();
    // The arm pairs by position, the fingers through the map; the mimic is fixed at 0.02.
    let rows = &sc.config.arm.pairing;
    assert_eq!(rows[0].nominal, "arm_joint1");
    assert_eq!(rows[0].plant, "joint1");
    assert_eq!(rows[0].matched, "position");
    let mimic = rows
        .iter()
        .find(|r| r.nominal == "arm_finger_joint2")
        .unwrap();
    assert!(!mimic.controlled && mimic.value == Some(0.02), "{mimic:?}");
    for k in 0..sc.controllers.len() {
        let mut watch = Watch {
            inner: &mut sc.plant,
            fingers: fingers.clone(),
            lo: vec![f64::INFINITY; 2],
            hi: vec![f64::NEG_INFINITY; 2],
        };
        let mut log = cobot_track::closed_loop::RunLog::with_capacity(7, 3000);
        let (_, ctrl) = &mut sc.controllers[k];
        let out = simulate(
            &mut watch,
            ctrl.as_mut(),
            sc.reference.as_ref(),
            &sc.options,
            &mut log,
        )
        .unwrap();
        assert!(out.diverged.is_none());
        for f in 0..2 {
            assert!(
                watch.lo[f] > 0.019 && watch.hi[f] < 0.021,
                "controller {k}: finger {f} moved over [{}, {}]",
                watch.lo[f],
                watch.hi[f]
            );
        }
    }
    let runs = sc.run_all().unwrap();
    for r in &runs {
        for (j, m) in r.metrics.iter().enumerate() {
            // PD with gravity compensation keeps a steady error (3.45 deg on joint 7).
            let bound = if r.name == "PD" { 4.0 } else { 0.02 };
            assert!(
                m.ss_max_abs_deg < bound,
                "{} joint {}: ss max |e| {} deg",
                r.name,
                j + 1,
                m.ss_max_abs_deg
            );
        }
    }
}

#[test]
fn the_reduced_nominal_equals_mujocos_arm_block() {
    let r = run(&[
        "model",
        "--urdf",
        "tests/models/arm7_gripper.urdf",
        "--mjcf",
        "tests/models/arm7_gripper.xml",
        "--joints",
        "joint1,joint2,joint3,joint4,joint5,joint6,joint7",
        "--joint-map",
        "arm_finger_joint1=finger_left",
        "--armature",
        "0.12,0.12,0.08,0.08,0.03,0.03,0.01",
        "--q",
        "0.3,-0.2,0.5,-1.0,0.4,0.7,-0.3",
        "--qd",
        "0.5,-0.4,0.3,0.2,-0.6,0.8,1.0",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    let d = v["max_abs_diff"].as_f64().unwrap();
    assert!(d <= 1e-9, "max_abs_diff {d}: {}", v["difference_sources"]);
    assert!(r.stderr.contains("arm_joint1") && r.stderr.contains("position"));
}

/// The scenario with `edit` applied, written next to copies of its models.
fn variant(dir: &Path, edit: impl Fn(String) -> String, model_edit: impl Fn(String) -> String) {
    let text = std::fs::read_to_string(root(SCENARIO))
        .unwrap()
        .replace("../models/", "");
    std::fs::write(dir.join("s.toml"), edit(text)).unwrap();
    for f in ["arm7_gripper.urdf", "arm7_gripper.xml"] {
        let t = std::fs::read_to_string(root(&format!("tests/models/{f}"))).unwrap();
        let t = if f.ends_with(".xml") {
            model_edit(t)
        } else {
            t
        };
        std::fs::write(dir.join(f), t).unwrap();
    }
}

fn fails(edit: impl Fn(String) -> String, model_edit: impl Fn(String) -> String, needle: &str) {
    let dir = tempfile::tempdir().unwrap();
    variant(dir.path(), edit, model_edit);
    let r = run_in(dir.path(), &["run", "s.toml", "--out", "out"]);
    assert_clean_failure(&r, needle);
}

/// The MJCF without its finger coupling and servo (so the fingers could be controlled).
fn uncoupled(t: String) -> String {
    let cut = |t: String, a: &str, b: &str| {
        let i = t.find(a).unwrap();
        let j = i + t[i..].find(b).unwrap() + b.len();
        format!("{}{}", &t[..i], &t[j..])
    };
    let t = cut(t, "<tendon>", "</tendon>");
    let t = cut(t, "<equality>", "</equality>");
    let t = cut(t, "<position name=\"grip\"", "/>");
    t.replace(" ctrl=\"0 0 0 0 0 0 0 0.02\"", "")
}

#[test]
fn bad_maps_and_selections_fail_cleanly() {
    let same = |t: String| t;
    let map =
        "joint_map = { arm_finger_joint1 = \"finger_left\", arm_finger_joint2 = \"finger_right\" }";
    fails(
        |t| t.replace(map, "joint_map = { arm_finger_joint9 = \"finger_left\" }"),
        same,
        "nominal joint 'arm_finger_joint9' does not exist",
    );
    fails(
        |t| t.replace(map, "joint_map = { arm_finger_joint1 = \"thumb\" }"),
        same,
        "the plant has no joint 'thumb'",
    );
    fails(
        |t| {
            t.replace(
                map,
                "joint_map = { arm_finger_joint1 = \"finger_left\", arm_finger_joint2 = \"finger_left\" }",
            )
        },
        same,
        "not one-to-one",
    );
    // Two joints that are not one chain: joint3 skipped, and both fingers.
    fails(
        |t| t.replace("\"joint2\", \"joint3\", ", "\"joint2\", "),
        same,
        "joint 'joint3' between 'joint2' and it is not controlled",
    );
    fails(
        |t| {
            t.replace(
                "\"joint7\"]",
                "\"joint7\", \"finger_left\", \"finger_right\"]",
            )
        },
        uncoupled,
        "joint 'finger_right' breaks it",
    );
    // A controlled mimic joint, and a coupled finger.
    fails(
        |t| {
            t.replace("\"joint7\"]", "\"joint7\", \"finger_right\"]")
                .replace(map, "joint_map = { arm_finger_joint2 = \"finger_right\" }")
        },
        uncoupled,
        "nominal joint 'arm_finger_joint2' is a mimic joint",
    );
    fails(
        |t| t.replace("\"joint7\"]", "\"joint7\", \"finger_left\"]"),
        same,
        "couples controlled joint 'finger_left'",
    );
    // A tree without [arm] joints: the chains are listed.
    fails(
        |t| {
            let i = t.find("joints = [").unwrap();
            let j = t[i..].find('\n').unwrap() + i + 1;
            format!("{}{}", &t[..i], &t[j..])
        },
        same,
        "chains from the root: joint1..joint7 + finger_left; joint1..joint7 + finger_right",
    );
}
