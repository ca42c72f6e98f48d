//! Tree dynamics (`dynamics::tree`): equal to SerialChain on the serial URDF arms, the
//! identities between the algorithms on a branching arm-plus-gripper tree, that tree against
//! MuJoCo (H with armature, qfrc_bias), and no heap allocation once the workspace exists.
//! An ignored test times the algorithms: `cargo test --release --test tree_dynamics --
//! --ignored --nocapture`.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::hint::black_box;
use std::time::Instant;

use cobot_track::dynamics::tree::{
    bias, coriolis_matrix, crba, damping_torque, forward_kinematics, gravity, kinetic_form,
    model_torque, passivity_rnea, rnea,
};
use cobot_track::dynamics::{
    Body, Dynamics, JointKind, SerialChain, TreeData, TreeModel, UrdfModel,
};
use common::root;
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

// ---- allocation counting ---------------------------------------------------------------------

/// Counts the heap allocations of the current thread (the system allocator does the work).
struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn note_alloc() {
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_alloc();
        System.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note_alloc();
        System.alloc_zeroed(layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note_alloc();
        System.realloc(ptr, layout, new_size)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn allocations() -> usize {
    ALLOCS.with(|c| c.get())
}

// ---- the arm-plus-gripper tree (the numbers of tests/models/tree_gripper.xml) ---------------

/// One body as written in the MJCF: body `pos` and `axisangle`, joint axis, inertial `pos`,
/// `mass` and `fullinertia` (ixx iyy izz ixy ixz iyz), joint damping and armature.
struct G {
    name: &'static str,
    joint: &'static str,
    kind: JointKind,
    parent: Option<usize>,
    pos: [f64; 3],
    axisangle: [f64; 4],
    axis: [f64; 3],
    mass: f64,
    com: [f64; 3],
    inertia: [f64; 6],
    damping: f64,
    armature: f64,
}

/// Arm bodies 0..7, then the fingers in an order that is topological but not depth-first
/// (MuJoCo numbers them finger_l, tip_l, finger_r).
#[rustfmt::skip]
const GRIPPER: [G; 10] = [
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

fn descriptor(g: &G) -> Body {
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
fn gripper() -> TreeModel {
    TreeModel::new(GRIPPER.iter().map(descriptor).collect()).unwrap()
}

/// The 7-joint arm alone (the gripper's first seven bodies).
fn arm7() -> TreeModel {
    TreeModel::new(GRIPPER[..7].iter().map(descriptor).collect()).unwrap()
}

/// The same bodies without armature.
fn without_armature(m: &TreeModel) -> TreeModel {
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
fn chain_of(m: &TreeModel) -> SerialChain {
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
fn rel(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(f64::MIN_POSITIVE, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

/// A random state: angles in [-3, 3] rad, slides in [-0.1, 0.1] m, rates and accelerations
/// in [-`rate`, `rate`] (a tenth of that for slides).
fn rand_q(rng: &mut ChaCha8Rng, m: &TreeModel) -> Vec<f64> {
    m.bodies()
        .iter()
        .map(|b| match b.kind {
            JointKind::Revolute => rng.gen_range(-3.0..3.0),
            JointKind::Prismatic => rng.gen_range(-0.1..0.1),
        })
        .collect()
}

fn rand_rate(rng: &mut ChaCha8Rng, m: &TreeModel, rate: f64) -> Vec<f64> {
    m.bodies()
        .iter()
        .map(|b| match b.kind {
            JointKind::Revolute => rng.gen_range(-rate..rate),
            JointKind::Prismatic => rng.gen_range(-rate..rate) * 0.1,
        })
        .collect()
}

fn dv(x: &[f64]) -> DVector<f64> {
    DVector::from_column_slice(x)
}

/// The tree's H, C and G at a state, through the public algorithms.
struct Mats {
    h: DMatrix<f64>,
    c: DMatrix<f64>,
    g: Vec<f64>,
    bias: Vec<f64>,
}

fn mats(m: &TreeModel, d: &mut TreeData, q: &[f64], qd: &[f64]) -> Mats {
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
struct Worst(Vec<(&'static str, f64)>);

impl Worst {
    fn note(&mut self, what: &'static str, v: f64) {
        match self.0.iter_mut().find(|(k, _)| *k == what) {
            Some((_, w)) => *w = w.max(v),
            None => self.0.push((what, v)),
        }
    }
    fn check(&self, label: &str, tol: f64) {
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

// ---- (a) serial chains: the tree algorithms equal SerialChain -------------------------------

fn equals_serial_chain(file: &str, seed: u64) {
    let chain = SerialChain::from_urdf(&root(file)).unwrap();
    let tree = TreeModel::from_urdf_model(chain.model(), &[]).unwrap();
    let n = tree.dof();
    assert_eq!(n, chain.dof());
    assert_eq!(tree.joint_names(), chain.joint_names().as_slice());
    let mut d = tree.make_data();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut w = Worst::default();
    let damping = chain.damping();
    for i in 0..n {
        assert_eq!(tree.damping()[i], damping[(i, i)]);
    }
    let mut tau = vec![0.0; n];
    for _ in 0..200 {
        let q = rand_q(&mut rng, &tree);
        let qd = rand_rate(&mut rng, &tree, 5.0);
        let qdd = rand_rate(&mut rng, &tree, 20.0);
        let v = rand_rate(&mut rng, &tree, 5.0);
        let a = rand_rate(&mut rng, &tree, 20.0);
        let (qv, qdv, vv, av) = (dv(&q), dv(&qd), dv(&v), dv(&a));
        let t = mats(&tree, &mut d, &q, &qd);
        let h = chain.mass_matrix(&qv);
        let c = chain.coriolis_matrix(&qv, &qdv);
        let g = chain.gravity(&qv);
        let b = chain.bias(&qv, &qdv);
        w.note("H (crba)", rel(t.h.as_slice(), h.as_slice()));
        w.note("C (coriolis_matrix)", rel(t.c.as_slice(), c.as_slice()));
        w.note("G (gravity)", rel(&t.g, g.as_slice()));
        w.note("bias", rel(&t.bias, b.as_slice()));
        rnea(&tree, &mut d, &q, &qd, &qdd, &mut tau);
        w.note(
            "rnea vs H qdd + bias",
            rel(&tau, (&h * dv(&qdd) + &b).as_slice()),
        );
        passivity_rnea(&tree, &mut d, &q, &qd, &v, &a, &mut tau);
        w.note(
            "passivity_rnea vs H a + C v + G",
            rel(&tau, (&h * &av + &c * &vv + &g).as_slice()),
        );
        model_torque(&tree, &mut d, &q, &qd, &v, &a, &mut tau);
        let want = chain.model_torque(&qv, &qdv, &vv, &av);
        w.note("model_torque", rel(&tau, want.as_slice()));
        let form = kinetic_form(&tree, &mut d, &q, &v);
        w.note(
            "kinetic_form",
            rel(&[form], &[chain.inertia_form(&qv, &vv)]),
        );
    }
    w.check(file, 1e-10);

    // Armature through from_urdf_model lands on H's diagonal only.
    let arm: Vec<f64> = (0..n).map(|i| 0.05 * (i + 1) as f64).collect();
    let with = TreeModel::from_urdf_model(chain.model(), &arm).unwrap();
    let q = rand_q(&mut rng, &tree);
    let mut h = DMatrix::zeros(n, n);
    crba(&with, &mut d, &q, &mut h);
    let diff = h - chain.mass_matrix(&dv(&q)) - DMatrix::from_diagonal(&dv(&arm));
    assert!(diff.amax() < 1e-12, "{diff}");
}

#[test]
fn two_link_tree_equals_serial_chain() {
    equals_serial_chain("models/two_link.urdf", 21);
}

#[test]
fn spatial4_tree_equals_serial_chain() {
    equals_serial_chain("tests/models/spatial4.urdf", 22);
}

// ---- (b) the branching tree: identities ------------------------------------------------------

#[test]
fn gripper_tree_identities() {
    let m = gripper();
    let bare = without_armature(&m);
    let chain = chain_of(&m);
    let n = m.dof();
    assert_eq!(n, 10);
    let mut d = m.make_data();
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let mut w = Worst::default();
    let mut tau = vec![0.0; n];
    let mut tau2 = vec![0.0; n];
    let mut hp = DMatrix::zeros(n, n);
    let mut hm = DMatrix::zeros(n, n);
    let armature = DMatrix::from_diagonal(&dv(m.armature()));
    for _ in 0..200 {
        let q = rand_q(&mut rng, &m);
        let qd = rand_rate(&mut rng, &m, 5.0);
        let qdd = rand_rate(&mut rng, &m, 20.0);
        let v = rand_rate(&mut rng, &m, 5.0);
        let a = rand_rate(&mut rng, &m, 20.0);
        let t = mats(&m, &mut d, &q, &qd);

        // H symmetric (exactly) and positive definite.
        assert_eq!(t.h, t.h.transpose());
        let eig = t.h.clone().symmetric_eigenvalues();
        assert!(eig.min() > 0.0, "eigenvalues {eig}");

        // H_dot - 2 C skew-symmetric, H_dot by central differences along qd.
        let eps = 1e-6;
        let qp: Vec<f64> = q.iter().zip(&qd).map(|(x, y)| x + eps * y).collect();
        let qm: Vec<f64> = q.iter().zip(&qd).map(|(x, y)| x - eps * y).collect();
        crba(&m, &mut d, &qp, &mut hp);
        crba(&m, &mut d, &qm, &mut hm);
        let hdot = (&hp - &hm) / (2.0 * eps);
        let nm = &hdot - &t.c * 2.0;
        let sym = (&nm + nm.transpose()) * 0.5;
        w.note("H_dot - 2C symmetric part", sym.amax() / hdot.amax());

        // The algorithms against each other.
        let (qdv, vv, av) = (dv(&qd), dv(&v), dv(&a));
        rnea(&m, &mut d, &q, &qd, &qdd, &mut tau);
        w.note(
            "rnea vs crba qdd + bias",
            rel(&tau, (&t.h * dv(&qdd) + dv(&t.bias)).as_slice()),
        );
        passivity_rnea(&m, &mut d, &q, &qd, &v, &a, &mut tau2);
        let want = &t.h * &av + &t.c * &vv + dv(&t.g);
        w.note("passivity vs crba a + C v + G", rel(&tau2, want.as_slice()));
        passivity_rnea(&m, &mut d, &q, &qd, &qd, &qdd, &mut tau2);
        w.note("passivity(v=qd, a=qdd) vs rnea", rel(&tau2, &tau));
        w.note(
            "C qd vs bias - G",
            rel(
                (&t.c * &qdv).as_slice(),
                (dv(&t.bias) - dv(&t.g)).as_slice(),
            ),
        );
        let form = kinetic_form(&m, &mut d, &q, &v);
        w.note(
            "kinetic_form vs v^T H v",
            rel(&[form], &[vv.dot(&(&t.h * &vv))]),
        );
        model_torque(&m, &mut d, &q, &qd, &v, &a, &mut tau2);
        damping_torque(&m, &qd, &mut tau);
        w.note(
            "model_torque vs matrix form",
            rel(&tau2, (want + dv(&tau)).as_slice()),
        );

        // Armature only on the diagonal, and nowhere in C, G, bias.
        let b = mats(&bare, &mut d, &q, &qd);
        w.note(
            "H - H_bare - diag(armature)",
            (&t.h - &b.h - &armature).amax() / t.h.amax(),
        );
        // (Rounding only: rebuilding the model renormalises the axes.)
        w.note("C - C_bare", rel(t.c.as_slice(), b.c.as_slice()));
        w.note("G - G_bare", rel(&t.g, &b.g));
        w.note("bias - bias_bare", rel(&t.bias, &b.bias));

        // The world-frame reference (no armature).
        let (qv, qdv) = (dv(&q), dv(&qd));
        w.note(
            "H_bare vs SerialChain",
            rel(b.h.as_slice(), chain.mass_matrix(&qv).as_slice()),
        );
        w.note(
            "C vs SerialChain",
            rel(b.c.as_slice(), chain.coriolis_matrix(&qv, &qdv).as_slice()),
        );
        w.note("G vs SerialChain", rel(&b.g, chain.gravity(&qv).as_slice()));
        w.note(
            "bias vs SerialChain",
            rel(&b.bias, chain.bias(&qv, &qdv).as_slice()),
        );
    }
    let skew = w.0.iter().find(|(k, _)| k.starts_with("H_dot")).unwrap().1;
    assert!(skew < 1e-7, "H_dot - 2C is not skew: {skew:e}");
    w.0.retain(|(k, _)| !k.starts_with("H_dot"));
    println!("gripper: H_dot - 2C symmetric part / |H_dot|: {skew:.2e} (finite differences)");
    w.check("gripper", 1e-10);
}

#[test]
fn forward_kinematics_places_the_fingers_on_the_hand() {
    let m = gripper();
    let mut d = m.make_data();
    let mut rng = ChaCha8Rng::seed_from_u64(32);
    let q = rand_q(&mut rng, &m);
    forward_kinematics(&m, &mut d, &q);
    // finger_l (7) and finger_r (8) hang from the hand (6): their origins sit at the hand's
    // pose times their offsets plus the slide.
    for f in [7, 8] {
        let b = &m.bodies()[f];
        let hand = d.body_pose(6);
        let want = hand * b.origin * Translation3::from(b.axis * q[f]);
        assert!((d.body_pose(f).translation.vector - want.translation.vector).amax() < 1e-12);
        assert!(d.body_pose(f).rotation.angle_to(&want.rotation) < 1e-12);
    }
}

// ---- (c) the branching tree against MuJoCo ---------------------------------------------------

#[cfg(feature = "mujoco")]
#[test]
fn gripper_tree_equals_mujoco() {
    use cobot_track::sim::MujocoReference;
    let file = root("tests/models/tree_gripper.xml");
    let mj = MujocoReference::load(&file).unwrap();
    let m = gripper();
    let n = m.dof();
    assert_eq!(mj.joints().len(), n);
    // MuJoCo numbers the joints depth-first; map the tree's order to the file's by name.
    let ids: Vec<usize> = m
        .joint_names()
        .iter()
        .map(|j| mj.joints().iter().position(|x| x == j).unwrap())
        .collect();
    assert_ne!(ids, (0..n).collect::<Vec<_>>(), "the orders should differ");
    let mut d = m.make_data();
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let mut w = Worst::default();
    let mut h = DMatrix::zeros(n, n);
    let mut b = vec![0.0; n];
    for _ in 0..200 {
        let q = rand_q(&mut rng, &m);
        let qd = rand_rate(&mut rng, &m, 5.0);
        let (mut qf, mut qdf) = (vec![0.0; n], vec![0.0; n]);
        for (i, &f) in ids.iter().enumerate() {
            qf[f] = q[i];
            qdf[f] = qd[i];
        }
        let dy = mj.dynamics(&qf, &qdf).unwrap();
        // MuJoCo's M and bias in the tree's order.
        let mm: Vec<f64> = (0..n * n)
            .map(|k| dy.mass[ids[k / n] * n + ids[k % n]])
            .collect();
        let mb: Vec<f64> = ids.iter().map(|&f| dy.bias[f]).collect();
        crba(&m, &mut d, &q, &mut h);
        bias(&m, &mut d, &q, &qd, &mut b);
        w.note("H vs MuJoCo M", rel(h.transpose().as_slice(), &mm));
        w.note("bias vs MuJoCo qfrc_bias", rel(&b, &mb));
    }
    w.check("gripper vs MuJoCo", 1e-9);
}

// ---- no allocation ---------------------------------------------------------------------------

#[test]
fn algorithms_do_not_allocate() {
    let m = gripper();
    let n = m.dof();
    let mut d = m.make_data();
    let mut rng = ChaCha8Rng::seed_from_u64(51);
    let q = rand_q(&mut rng, &m);
    let qd = rand_rate(&mut rng, &m, 5.0);
    let v = rand_rate(&mut rng, &m, 5.0);
    let a = rand_rate(&mut rng, &m, 5.0);
    let mut mat = DMatrix::zeros(n, n);
    let mut out = vec![0.0; n];
    let before = allocations();
    forward_kinematics(&m, &mut d, &q);
    rnea(&m, &mut d, &q, &qd, &a, &mut out);
    bias(&m, &mut d, &q, &qd, &mut out);
    gravity(&m, &mut d, &q, &mut out);
    crba(&m, &mut d, &q, &mut mat);
    coriolis_matrix(&m, &mut d, &q, &qd, &mut mat);
    passivity_rnea(&m, &mut d, &q, &qd, &v, &a, &mut out);
    model_torque(&m, &mut d, &q, &qd, &v, &a, &mut out);
    damping_torque(&m, &qd, &mut out);
    let form = kinetic_form(&m, &mut d, &q, &v);
    let after = allocations();
    black_box((form, &out, &mat));
    assert_eq!(after - before, 0, "the algorithms allocated");
    // The counter does count: a fresh workspace allocates.
    let d2 = TreeData::new(&m);
    assert!(allocations() > after);
    black_box(d2);
}

// ---- timings (ignored) -----------------------------------------------------------------------

/// Nanoseconds per call of `f`: the fastest of seven rounds of `iters / 7` calls (the
/// machine may be shared; the minimum is the least disturbed round).
fn time_ns(iters: usize, mut f: impl FnMut()) -> f64 {
    let per_round = (iters / 7).max(1);
    for _ in 0..per_round {
        f();
    }
    (0..7)
        .map(|_| {
            let t0 = Instant::now();
            for _ in 0..per_round {
                f();
            }
            t0.elapsed().as_nanos() as f64 / per_round as f64
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
#[ignore = "timing; run with --ignored --nocapture in release mode"]
fn timings() {
    let iters = 200_000;
    for (label, m) in [("arm7", arm7()), ("gripper10", gripper())] {
        let n = m.dof();
        let mut d = m.make_data();
        let mut rng = ChaCha8Rng::seed_from_u64(61);
        let q = rand_q(&mut rng, &m);
        let qd = rand_rate(&mut rng, &m, 5.0);
        let v = rand_rate(&mut rng, &m, 5.0);
        let a = rand_rate(&mut rng, &m, 5.0);
        let mut out = vec![0.0; n];
        let mut mat = DMatrix::zeros(n, n);
        let mut rows: Vec<(&str, f64)> = vec![
            (
                "passivity_rnea",
                time_ns(iters, || {
                    passivity_rnea(&m, &mut d, black_box(&q), &qd, &v, &a, &mut out);
                    black_box(&out);
                }),
            ),
            (
                "model_torque",
                time_ns(iters, || {
                    model_torque(&m, &mut d, black_box(&q), &qd, &v, &a, &mut out);
                    black_box(&out);
                }),
            ),
            (
                "rnea",
                time_ns(iters, || {
                    rnea(&m, &mut d, black_box(&q), &qd, &a, &mut out);
                    black_box(&out);
                }),
            ),
            (
                "bias",
                time_ns(iters, || {
                    bias(&m, &mut d, black_box(&q), &qd, &mut out);
                    black_box(&out);
                }),
            ),
            (
                "crba",
                time_ns(iters, || {
                    crba(&m, &mut d, black_box(&q), &mut mat);
                    black_box(&mat);
                }),
            ),
            (
                "coriolis_matrix",
                time_ns(iters / 4, || {
                    coriolis_matrix(&m, &mut d, black_box(&q), &qd, &mut mat);
                    black_box(&mat);
                }),
            ),
            (
                "kinetic_form",
                time_ns(iters, || {
                    black_box(kinetic_form(&m, &mut d, black_box(&q), &v));
                }),
            ),
        ];
        // The allocating world-frame SerialChain on the same bodies, for comparison.
        let chain = chain_of(&m);
        let (qv, qdv, vv, av) = (dv(&q), dv(&qd), dv(&v), dv(&a));
        rows.push((
            "SerialChain::model_torque",
            time_ns(iters / 20, || {
                black_box(chain.model_torque(black_box(&qv), &qdv, &vv, &av));
            }),
        ));
        rows.push((
            "SerialChain::mass_matrix",
            time_ns(iters / 20, || {
                black_box(chain.mass_matrix(black_box(&qv)));
            }),
        ));
        rows.push((
            "SerialChain::bias",
            time_ns(iters / 20, || {
                black_box(chain.bias(black_box(&qv), &qdv));
            }),
        ));
        for (k, ns) in rows {
            println!("{label:<10} {k:<26} {ns:>9.0} ns/call");
        }
    }
}
