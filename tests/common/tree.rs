//! The fixtures of the tree-dynamics tests: the arm-plus-gripper tree (the numbers of
//! tests/models/tree_gripper.xml), the 7-DOF test arm as a tree, random states and the
//! worst relative differences.

use cobot_track::dynamics::tree::{bias, coriolis_matrix, crba, gravity};
use cobot_track::dynamics::{Body, JointKind, SerialChain, TreeData, TreeModel, UrdfModel};
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

// ---- the arm-plus-gripper tree (the numbers of tests/models/tree_gripper.xml) ---------------

/// One body as written in the MJCF: body `pos` and `axisangle`, joint axis, inertial `pos`,
/// `mass` and `fullinertia` (ixx iyy izz ixy ixz iyz), joint damping and armature.
pub struct G {
    pub name: &'static str,
    pub joint: &'static str,
    pub kind: JointKind,
    pub parent: Option<usize>,
    pub pos: [f64; 3],
    pub axisangle: [f64; 4],
    pub axis: [f64; 3],
    pub mass: f64,
    pub com: [f64; 3],
    pub inertia: [f64; 6],
    pub damping: f64,
    pub armature: f64,
}

/// Arm bodies 0..7, then the fingers in an order that is topological but not depth-first
/// (MuJoCo numbers them finger_l, tip_l, finger_r).
#[rustfmt::skip]
pub const GRIPPER: [G; 10] = [
    G { name: "link1", joint: "j1", kind: JointKind::Revolute, parent: None, pos: [0.0, 0.0, 0.333], axisangle: [0.0, 0.0, 1.0, 0.2], axis: [0.0, 0.0, 1.0], mass: 4.0, com: [0.003, -0.03, -0.07], inertia: [0.05, 0.048, 0.012, 0.001, -0.002, 0.003], damping: 0.5, armature: 0.1 },
    G { name: "link2", joint: "j2", kind: JointKind::Revolute, parent: Some(0), pos: [0.0, 0.0, 0.0], axisangle: [1.0, 0.0, 0.0, -1.55], axis: [0.0, 0.0, 1.0], mass: 3.5, com: [-0.003, -0.03, 0.03], inertia: [0.03, 0.01, 0.028, -0.0008, 0.0004, 0.002], damping: 0.5, armature: 0.1 },
    G { name: "link3", joint: "j3", kind: JointKind::Revolute, parent: Some(1), pos: [0.0, -0.316, 0.0], axisangle: [1.0, 0.0, 0.0, 1.6], axis: [0.0, 0.0, 1.0], mass: 3.0, com: [0.027, 0.039, -0.066], inertia: [0.025, 0.024, 0.008, 0.002, -0.0015, 0.001], damping: 0.4, armature: 0.08 },
    G { name: "link4", joint: "j4", kind: JointKind::Revolute, parent: Some(2), pos: [0.0825, 0.0, 0.0], axisangle: [1.0, 0.2, 0.0, 1.52], axis: [0.0, 0.0, 1.0], mass: 2.5, com: [-0.053, 0.104, 0.027], inertia: [0.02, 0.01, 0.022, 0.003, 0.001, -0.0015], damping: 0.4, armature: 0.08 },
    G { name: "link5", joint: "j5", kind: JointKind::Revolute, parent: Some(3), pos: [-0.0825, 0.384, 0.0], axisangle: [1.0, 0.0, 0.0, -1.62], axis: [0.0, 0.0, 1.0], mass: 1.8, com: [-0.012, 0.041, -0.038], inertia: [0.03, 0.028, 0.006, 0.0005, 0.001, -0.004], damping: 0.2, armature: 0.04 },
    G { name: "link6", joint: "j6", kind: JointKind::Revolute, parent: Some(4), pos: [0.0, 0.0, 0.0], axisangle: [1.0, 0.0, 0.1, 1.58], axis: [0.0, 0.0, 1.0], mass: 1.5, com: [0.06, -0.014, -0.01], inertia: [0.004, 0.006, 0.008, 0.0003, -0.0004, 0.0002], damping: 0.2, armature: 0.04 },
    G { name: "hand", joint: "j7", kind: JointKind::Revolute, parent: Some(5), pos: [0.088, 0.0, 0.0], axisangle: [1.0, 0.0, 0.0, 1.49], axis: [0.05, 0.0, 1.0], mass: 1.2, com: [0.01, 0.004, 0.08], inertia: [0.008, 0.007, 0.004, -0.0005, 0.0003, 0.0002], damping: 0.1, armature: 0.02 },
    G { name: "finger_l", joint: "finger_l", kind: JointKind::Prismatic, parent: Some(6), pos: [0.0, 0.02, 0.107], axisangle: [0.0, 0.0, 1.0, 0.1], axis: [0.0, 1.0, 0.0], mass: 0.15, com: [0.0, 0.008, 0.025], inertia: [6e-05, 5e-05, 2e-05, 1e-06, 0.0, -2e-06], damping: 2.0, armature: 0.01 },
    G { name: "finger_r", joint: "finger_r", kind: JointKind::Prismatic, parent: Some(6), pos: [0.0, -0.02, 0.107], axisangle: [0.0, 0.0, 1.0, 3.1], axis: [0.0, 1.0, 0.0], mass: 0.15, com: [0.0, 0.008, 0.025], inertia: [6e-05, 5e-05, 2e-05, -1e-06, 0.0, 2e-06], damping: 2.0, armature: 0.01 },
    G { name: "tip_l", joint: "tip_l", kind: JointKind::Revolute, parent: Some(7), pos: [0.0, 0.01, 0.05], axisangle: [0.3, 0.0, 1.0, 0.4], axis: [1.0, 0.2, 0.0], mass: 0.05, com: [0.005, 0.004, 0.012], inertia: [8e-06, 9e-06, 4e-06, 5e-07, -3e-07, 4e-07], damping: 0.05, armature: 0.001 },
];

pub fn descriptor(g: &G) -> Body {
    let [x, y, z, angle] = g.axisangle;
    let [ixx, iyy, izz, ixy, ixz, iyz] = g.inertia;
    Body {
        name: g.name.into(),
        joint: g.joint.into(),
        kind: g.kind,
        parent: g.parent,
        origin: Isometry3::from_parts(
            Translation3::from(Vector3::from(g.pos)),
            UnitQuaternion::from_axis_angle(&Unit::new_normalize(Vector3::new(x, y, z)), angle),
        ),
        axis: Vector3::from(g.axis),
        mass: g.mass,
        com: Vector3::from(g.com),
        inertia: Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz),
        damping: g.damping,
        armature: g.armature,
        friction: 0.0,
    }
}

/// The 10-joint arm-plus-gripper tree.
pub fn gripper() -> TreeModel {
    TreeModel::new(GRIPPER.iter().map(descriptor).collect()).unwrap()
}

/// The 7-joint arm alone (the gripper's first seven bodies).
pub fn arm7() -> TreeModel {
    TreeModel::new(GRIPPER[..7].iter().map(descriptor).collect()).unwrap()
}

/// The same bodies without armature.
pub fn without_armature(m: &TreeModel) -> TreeModel {
    TreeModel::new(
        m.bodies()
            .iter()
            .cloned()
            .map(|mut b| {
                b.armature = 0.0;
                b
            })
            .collect(),
    )
    .unwrap()
}

/// The world-frame SerialChain of the same bodies (its algorithms walk parent indices, so
/// they hold for a tree; no armature).
pub fn chain_of(m: &TreeModel) -> SerialChain {
    SerialChain::new(UrdfModel {
        name: "tree".into(),
        bodies: m
            .bodies()
            .iter()
            .map(|b| Body {
                name: b.name.clone(),
                joint: b.joint.clone(),
                kind: b.kind,
                parent: b.parent,
                origin: b.origin,
                axis: b.axis,
                mass: b.mass,
                com: b.com,
                inertia: b.inertia,
                damping: b.damping,
                armature: b.armature,
                friction: b.friction,
            })
            .collect(),
    })
}

// ---- helpers ---------------------------------------------------------------------------------

/// `max |a - b| / max |b|`: the difference relative to the size of the reference.
pub fn rel(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(f64::MIN_POSITIVE, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

/// A random state: angles in [-3, 3] rad, slides in [-0.1, 0.1] m, rates and accelerations
/// in [-`rate`, `rate`] (a tenth of that for slides).
pub fn rand_q(rng: &mut ChaCha8Rng, m: &TreeModel) -> Vec<f64> {
    m.bodies()
        .iter()
        .map(|b| match b.kind {
            JointKind::Revolute => rng.gen_range(-3.0..3.0),
            JointKind::Prismatic => rng.gen_range(-0.1..0.1),
        })
        .collect()
}

pub fn rand_rate(rng: &mut ChaCha8Rng, m: &TreeModel, rate: f64) -> Vec<f64> {
    m.bodies()
        .iter()
        .map(|b| match b.kind {
            JointKind::Revolute => rng.gen_range(-rate..rate),
            JointKind::Prismatic => rng.gen_range(-rate..rate) * 0.1,
        })
        .collect()
}

pub fn dv(x: &[f64]) -> DVector<f64> {
    DVector::from_column_slice(x)
}

/// The tree's H, C and G at a state, through the public algorithms.
pub struct Mats {
    pub h: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub g: Vec<f64>,
    pub bias: Vec<f64>,
}

pub fn mats(m: &TreeModel, d: &mut TreeData, q: &[f64], qd: &[f64]) -> Mats {
    let n = m.dof();
    let mut out = Mats {
        h: DMatrix::zeros(n, n),
        c: DMatrix::zeros(n, n),
        g: vec![0.0; n],
        bias: vec![0.0; n],
    };
    crba(m, d, q, &mut out.h);
    coriolis_matrix(m, d, q, qd, &mut out.c);
    gravity(m, d, q, &mut out.g);
    bias(m, d, q, qd, &mut out.bias);
    out
}

/// Worst relative difference per quantity, printed at the end of a test.
#[derive(Default)]
pub struct Worst(pub Vec<(&'static str, f64)>);

impl Worst {
    pub fn note(&mut self, what: &'static str, v: f64) {
        match self.0.iter_mut().find(|(k, _)| *k == what) {
            Some((_, w)) => *w = w.max(v),
            None => self.0.push((what, v)),
        }
    }
    pub fn check(&self, label: &str, tol: f64) {
        for (k, v) in &self.0 {
            println!("{label}: {k:<28} worst relative difference {v:.2e}");
        }
        for (k, v) in &self.0 {
            assert!(
                *v <= tol,
                "{label}: {k} differs by {v:e} (tolerance {tol:e})"
            );
        }
    }
}
