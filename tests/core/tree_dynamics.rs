//! Tree dynamics (`dynamics::tree`): equal to SerialChain on the serial URDF arms, and the
//! identities between the algorithms on a branching arm-plus-gripper tree.

use crate::common::root;
use crate::common::tree::*;
use cobot_track::dynamics::tree::{
    crba, damping_torque, forward_kinematics, kinetic_form, model_torque, passivity_rnea, rnea,
};
use cobot_track::dynamics::{Dynamics, SerialChain, TreeModel};
use nalgebra::{DMatrix, Translation3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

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
