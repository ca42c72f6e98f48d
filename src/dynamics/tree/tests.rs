//! Unit tests of the tree algorithms on random trees: against the world-frame
//! [`SerialChain`] (whose algorithms walk parent indices and so hold for trees too), against
//! the Christoffel symbols of H by finite differences, and the identities between the
//! algorithms.

use super::*;
use crate::dynamics::urdf::Body;
use crate::dynamics::{Dynamics, SerialChain};
use nalgebra::{DVector, Unit};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rand_vec3(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> Vector3<f64> {
    Vector3::new(
        rng.gen_range(lo..hi),
        rng.gen_range(lo..hi),
        rng.gen_range(lo..hi),
    )
}

fn rand_rotation(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    let axis = Unit::new_normalize(rand_vec3(rng, -1.0, 1.0) + Vector3::new(1e-3, 0.0, 0.0));
    UnitQuaternion::from_axis_angle(&axis, rng.gen_range(-3.0..3.0))
}

/// A physical rotational inertia: principal moments from random positive "second moments"
/// (so the triangle inequality holds), in random axes.
fn rand_inertia(rng: &mut ChaCha8Rng) -> Matrix3<f64> {
    let d = rand_vec3(rng, 0.001, 0.05);
    let p = Vector3::new(d.y + d.z, d.x + d.z, d.x + d.y);
    let r = rand_rotation(rng).to_rotation_matrix().into_inner();
    r * Matrix3::from_diagonal(&p) * r.transpose()
}

/// A random tree of `n` bodies (parents drawn among earlier bodies or the world), mixed
/// joint kinds, rotated origins, off-centre masses.
fn rand_tree(rng: &mut ChaCha8Rng, n: usize, armature: bool) -> Vec<Body> {
    (0..n)
        .map(|i| {
            let parent = if i == 0 || rng.gen_bool(0.1) {
                None
            } else {
                Some(rng.gen_range(0..i))
            };
            Body {
                name: format!("b{i}"),
                joint: format!("j{i}"),
                kind: if rng.gen_bool(0.25) {
                    JointKind::Prismatic
                } else {
                    JointKind::Revolute
                },
                parent,
                origin: Isometry3::from_parts(
                    Translation3::from(rand_vec3(rng, -0.3, 0.3)),
                    rand_rotation(rng),
                ),
                axis: rand_vec3(rng, -1.0, 1.0) + Vector3::new(0.0, 0.0, 0.05),
                mass: rng.gen_range(0.2..3.0),
                com: rand_vec3(rng, -0.15, 0.15),
                inertia: rand_inertia(rng),
                damping: rng.gen_range(0.0..2.0),
                armature: if armature {
                    rng.gen_range(0.0..0.5)
                } else {
                    0.0
                },
                friction: 0.0,
            }
        })
        .collect()
}

fn chain_of(bodies: &[Body]) -> SerialChain {
    SerialChain::new(UrdfModel {
        name: "tree".into(),
        bodies: bodies
            .iter()
            .map(|b| Body {
                name: b.name.clone(),
                joint: b.joint.clone(),
                kind: b.kind,
                parent: b.parent,
                origin: b.origin,
                axis: b.axis.normalize(),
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

fn rand_state(rng: &mut ChaCha8Rng, n: usize, scale: f64) -> Vec<f64> {
    (0..n).map(|_| rng.gen_range(-scale..scale)).collect()
}

/// `max |a - b| / max(1, max |b|)`.
fn rel(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

fn crba_of(model: &TreeModel, data: &mut TreeData, q: &[f64]) -> DMatrix<f64> {
    let n = model.dof();
    let mut h = DMatrix::zeros(n, n);
    crba(model, data, q, &mut h);
    h
}

#[test]
fn tree_model_is_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<TreeModel>();
    check::<TreeData>();
}

#[test]
fn random_trees_equal_the_world_frame_chain() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut worst = 0.0f64;
    for trial in 0..40 {
        let n = 1 + trial % 12;
        let bodies = rand_tree(&mut rng, n, false);
        let chain = chain_of(&bodies);
        let model = TreeModel::new(bodies).unwrap();
        let mut data = model.make_data();
        let mut h = DMatrix::zeros(n, n);
        let mut c = DMatrix::zeros(n, n);
        let mut out = vec![0.0; n];
        for _ in 0..5 {
            let q = rand_state(&mut rng, n, 3.0);
            let qd = rand_state(&mut rng, n, 4.0);
            let (qv, qdv) = (
                DVector::from_column_slice(&q),
                DVector::from_column_slice(&qd),
            );
            crba(&model, &mut data, &q, &mut h);
            worst = worst.max(rel(h.as_slice(), chain.mass_matrix(&qv).as_slice()));
            coriolis_matrix(&model, &mut data, &q, &qd, &mut c);
            worst = worst.max(rel(
                c.as_slice(),
                chain.coriolis_matrix(&qv, &qdv).as_slice(),
            ));
            gravity(&model, &mut data, &q, &mut out);
            worst = worst.max(rel(&out, chain.gravity(&qv).as_slice()));
            bias(&model, &mut data, &q, &qd, &mut out);
            worst = worst.max(rel(&out, chain.bias(&qv, &qdv).as_slice()));
        }
    }
    assert!(worst < 1e-12, "worst relative difference {worst:e}");
}

#[test]
fn coriolis_entries_are_christoffel_symbols_of_h() {
    // C_ij = sum_k 1/2 (dH_ij/dq_k + dH_ik/dq_j - dH_jk/dq_i) qd_k, by central differences.
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let n = 7;
    let model = TreeModel::new(rand_tree(&mut rng, n, true)).unwrap();
    let mut data = model.make_data();
    let eps = 1e-6;
    for _ in 0..5 {
        let q = rand_state(&mut rng, n, 3.0);
        let qd = rand_state(&mut rng, n, 4.0);
        let dh: Vec<DMatrix<f64>> = (0..n)
            .map(|k| {
                let mut qp = q.clone();
                let mut qm = q.clone();
                qp[k] += eps;
                qm[k] -= eps;
                (crba_of(&model, &mut data, &qp) - crba_of(&model, &mut data, &qm)) / (2.0 * eps)
            })
            .collect();
        let mut want = DMatrix::zeros(n, n);
        for i in 0..n {
            for j in 0..n {
                want[(i, j)] = (0..n)
                    .map(|k| 0.5 * (dh[k][(i, j)] + dh[j][(i, k)] - dh[i][(j, k)]) * qd[k])
                    .sum();
            }
        }
        let mut c = DMatrix::zeros(n, n);
        coriolis_matrix(&model, &mut data, &q, &qd, &mut c);
        let err = (&c - &want).amax() / want.amax().max(1.0);
        assert!(err < 1e-7, "Christoffel mismatch {err:e}");
    }
}

#[test]
fn passivity_rnea_equals_the_matrix_form_and_reduces_to_rnea() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    for trial in 0..30 {
        let n = 1 + trial % 11;
        let model = TreeModel::new(rand_tree(&mut rng, n, true)).unwrap();
        let mut data = model.make_data();
        let q = rand_state(&mut rng, n, 3.0);
        let qd = rand_state(&mut rng, n, 4.0);
        let v = rand_state(&mut rng, n, 4.0);
        let a = rand_state(&mut rng, n, 10.0);
        let h = crba_of(&model, &mut data, &q);
        let mut c = DMatrix::zeros(n, n);
        coriolis_matrix(&model, &mut data, &q, &qd, &mut c);
        let mut g = vec![0.0; n];
        gravity(&model, &mut data, &q, &mut g);
        let want = &h * DVector::from_column_slice(&a)
            + &c * DVector::from_column_slice(&v)
            + DVector::from_column_slice(&g);
        let mut tau = vec![0.0; n];
        passivity_rnea(&model, &mut data, &q, &qd, &v, &a, &mut tau);
        assert!(
            rel(&tau, want.as_slice()) < 1e-12,
            "{:e}",
            rel(&tau, want.as_slice())
        );

        let mut t1 = vec![0.0; n];
        let mut t2 = vec![0.0; n];
        passivity_rnea(&model, &mut data, &q, &qd, &qd, &a, &mut t1);
        rnea(&model, &mut data, &q, &qd, &a, &mut t2);
        assert!(rel(&t1, &t2) < 1e-12);

        let form = kinetic_form(&model, &mut data, &q, &v);
        let vv = DVector::from_column_slice(&v);
        let want = vv.dot(&(&h * &vv));
        assert!((form - want).abs() < 1e-12 * want.abs().max(1.0));
    }
}

#[test]
fn armature_only_adds_to_the_diagonal() {
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let bodies = rand_tree(&mut rng, 6, true);
    let bare: Vec<Body> = bodies
        .iter()
        .cloned()
        .map(|mut b| {
            b.armature = 0.0;
            b
        })
        .collect();
    let with = TreeModel::new(bodies).unwrap();
    let without = TreeModel::new(bare).unwrap();
    let mut data = with.make_data();
    let q = rand_state(&mut rng, 6, 3.0);
    let qd = rand_state(&mut rng, 6, 3.0);
    let diff = crba_of(&with, &mut data, &q) - crba_of(&without, &mut data, &q);
    let arm = DMatrix::from_diagonal(&DVector::from_column_slice(with.armature()));
    assert!((diff - arm).amax() < 1e-14);
    let (mut b1, mut b2) = (vec![0.0; 6], vec![0.0; 6]);
    bias(&with, &mut data, &q, &qd, &mut b1);
    bias(&without, &mut data, &q, &qd, &mut b2);
    assert_eq!(b1, b2);
}

#[test]
fn forward_kinematics_composes_the_joint_poses() {
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    let bodies = rand_tree(&mut rng, 9, false);
    let model = TreeModel::new(bodies).unwrap();
    let mut data = model.make_data();
    let q = rand_state(&mut rng, 9, 3.0);
    forward_kinematics(&model, &mut data, &q);
    let mut want: Vec<Isometry3<f64>> = Vec::new();
    for (i, b) in model.bodies().iter().enumerate() {
        let motion = match b.kind {
            JointKind::Revolute => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_scaled_axis(b.axis * q[i]),
            ),
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(b.axis * q[i]),
                UnitQuaternion::identity(),
            ),
        };
        let parent = b
            .parent
            .map(|p| want[p])
            .unwrap_or_else(Isometry3::identity);
        want.push(parent * b.origin * motion);
    }
    for (i, w) in want.iter().enumerate() {
        let got = data.body_pose(i);
        assert!((got.translation.vector - w.translation.vector).amax() < 1e-12);
        assert!(got.rotation.angle_to(&w.rotation) < 1e-12);
        let r = w.rotation.to_rotation_matrix().into_inner();
        assert!((data.body_rotation(i) - r).amax() < 1e-12);
    }
}

#[test]
fn gravity_is_configurable() {
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    let bodies = rand_tree(&mut rng, 5, false);
    let g = Vector3::new(0.3, -2.0, -9.0);
    let model = TreeModel::new(bodies.clone()).unwrap().with_gravity(g);
    let zero = TreeModel::new(bodies)
        .unwrap()
        .with_gravity(Vector3::zeros());
    assert_eq!(model.gravity_vector(), g);
    let mut data = model.make_data();
    let q = rand_state(&mut rng, 5, 3.0);
    let mut out = vec![0.0; 5];
    gravity(&zero, &mut data, &q, &mut out);
    assert!(out.iter().all(|v| v.abs() < 1e-15));
    // G(q) is linear in g.
    let double = TreeModel::new(model.bodies().to_vec())
        .unwrap()
        .with_gravity(g * 2.0);
    let mut o2 = vec![0.0; 5];
    gravity(&model, &mut data, &q, &mut out);
    gravity(&double, &mut data, &q, &mut o2);
    for (a, b) in out.iter().zip(&o2) {
        assert!((2.0 * a - b).abs() < 1e-12 * b.abs().max(1.0));
    }
}

#[test]
fn damping_is_separate() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let model = TreeModel::new(rand_tree(&mut rng, 4, true)).unwrap();
    let mut data = model.make_data();
    let q = rand_state(&mut rng, 4, 3.0);
    let qd = rand_state(&mut rng, 4, 3.0);
    let v = rand_state(&mut rng, 4, 3.0);
    let a = rand_state(&mut rng, 4, 3.0);
    let (mut t1, mut t2, mut d) = (vec![0.0; 4], vec![0.0; 4], vec![0.0; 4]);
    model_torque(&model, &mut data, &q, &qd, &v, &a, &mut t1);
    passivity_rnea(&model, &mut data, &q, &qd, &v, &a, &mut t2);
    damping_torque(&model, &qd, &mut d);
    for i in 0..4 {
        assert!((t1[i] - t2[i] - d[i]).abs() < 1e-14);
        assert_eq!(d[i], model.damping()[i] * qd[i]);
    }
}

#[test]
fn bad_descriptors_are_refused_with_the_body_named() {
    let mut rng = ChaCha8Rng::seed_from_u64(18);
    let good = rand_tree(&mut rng, 3, false);
    type Edit = Box<dyn Fn(&mut Vec<Body>)>;
    let cases: Vec<(Edit, &str)> = vec![
        (Box::new(|b| b[1].parent = Some(1)), "topological order"),
        (Box::new(|b| b[2].parent = Some(5)), "topological order"),
        (Box::new(|b| b[1].axis = Vector3::zeros()), "axis"),
        (Box::new(|b| b[2].mass = -1.0), "mass"),
        (Box::new(|b| b[0].armature = f64::NAN), "armature"),
        (Box::new(|b| b[0].damping = -0.1), "damping"),
        (Box::new(|b| b[1].com.x = f64::INFINITY), "centre of mass"),
        (
            Box::new(|b| b[2].inertia = Matrix3::from_diagonal(&Vector3::new(1.0, 0.1, 0.1))),
            "triangle",
        ),
    ];
    for (edit, needle) in cases {
        let mut b = good.clone();
        edit(&mut b);
        let e = TreeModel::new(b).unwrap_err().to_string();
        assert!(e.contains(needle), "{e}");
        assert!(e.contains("body "), "{e}");
    }
    assert!(TreeModel::new(Vec::new()).is_err());
    let chain = UrdfModel {
        name: "x".into(),
        bodies: Vec::new(),
    };
    assert!(TreeModel::from_urdf_model(&chain, &[1.0]).is_err());
}

#[test]
fn rotation_of_the_transform_is_orthonormal_at_large_angles() {
    let b = Body {
        name: "b".into(),
        joint: "j".into(),
        kind: JointKind::Revolute,
        parent: None,
        origin: Isometry3::from_parts(
            Translation3::new(0.1, 0.2, 0.3),
            UnitQuaternion::from_euler_angles(0.4, 0.5, 0.6),
        ),
        axis: Vector3::new(1.0, 2.0, 3.0),
        mass: 1.0,
        com: Vector3::zeros(),
        inertia: Matrix3::identity() * 0.01,
        damping: 0.0,
        armature: 0.0,
        friction: 0.0,
    };
    let model = TreeModel::new(vec![b]).unwrap();
    for q in [-100.0, -3.0, 0.0, 1e-9, 2.5, 1e3] {
        let x = joint_xform::<crate::dynamics::wide::Scalar>(&model.links[0], q).unpacked();
        assert!((x.e * x.e.transpose() - Matrix3::identity()).amax() < 1e-13);
        assert!((x.e.determinant() - 1.0).abs() < 1e-13);
    }
}

#[test]
fn cached_transforms_belong_to_one_model_and_one_q() {
    // One workspace used by two models of the same size, and at two configurations: every
    // result must equal the one from a fresh workspace (the transform cache is keyed by the
    // model and by q, bit for bit).
    let mut rng = ChaCha8Rng::seed_from_u64(29);
    let a = TreeModel::new(rand_tree(&mut rng, 5, true)).unwrap();
    let b = TreeModel::new(rand_tree(&mut rng, 5, true)).unwrap();
    let (q1, q2) = (rand_state(&mut rng, 5, 2.0), rand_state(&mut rng, 5, 2.0));
    let qd = rand_state(&mut rng, 5, 2.0);
    let fresh = |m: &TreeModel, q: &[f64]| {
        let mut t = vec![0.0; 5];
        passivity_rnea(m, &mut m.make_data(), q, &qd, &qd, &qd, &mut t);
        t
    };
    let mut shared = a.make_data();
    for (m, q) in [(&a, &q1), (&b, &q1), (&b, &q2), (&a, &q2), (&a, &q1)] {
        let mut t = vec![0.0; 5];
        passivity_rnea(m, &mut shared, q, &qd, &qd, &qd, &mut t);
        assert_eq!(t, fresh(m, q));
        let s = kinetic_form(m, &mut shared, q, &qd);
        assert_eq!(s, kinetic_form(m, &mut m.make_data(), q, &qd));
    }
    // A clone has the same parameters, so it may share the cache.
    let c = a.clone();
    let mut t = vec![0.0; 5];
    passivity_rnea(&c, &mut shared, &q1, &qd, &qd, &qd, &mut t);
    assert_eq!(t, fresh(&a, &q1));
}

#[test]
fn the_avx2_and_baseline_copies_give_the_same_bits() {
    // The dispatching functions run the AVX2 copy on a CPU that has it; the `_baseline`
    // copies are the same code for the baseline instruction set. Transforms, model torque,
    // kinetic form and RNEA in turn.
    let mut rng = ChaCha8Rng::seed_from_u64(29);
    for trial in 0..40 {
        let n = 1 + trial % 12;
        let model = TreeModel::new(rand_tree(&mut rng, n, true)).unwrap();
        let (mut d1, mut d2) = (model.make_data(), model.make_data());
        let q = rand_state(&mut rng, n, 3.0);
        let [qd, v, a, s] = [4.0, 4.0, 10.0, 2.0].map(|k| rand_state(&mut rng, n, k));
        joint_xforms(&model, &mut d1, &q);
        joint_xforms_baseline(&model, &mut d2, &q);
        assert_eq!(d1.pxup, d2.pxup);
        let (mut t1, mut t2) = (vec![0.0; n], vec![0.0; n]);
        passivity_pass(&model, &mut d1, None, &qd, &v, &a, &mut t1, false);
        passivity_pass_baseline(&model, &mut d2, None, &qd, &v, &a, &mut t2, false);
        let bits = |t: &[f64]| t.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&t1), bits(&t2), "trial {trial}");
        // The fused form: transforms computed in the pass, damping added.
        let q2 = rand_state(&mut rng, n, 3.0);
        passivity_pass(&model, &mut d1, Some(&q2), &qd, &v, &a, &mut t1, true);
        passivity_pass_baseline(&model, &mut d2, Some(&q2), &qd, &v, &a, &mut t2, true);
        assert_eq!(d1.pxup, d2.pxup);
        assert_eq!(bits(&t1), bits(&t2), "fused, trial {trial}");
        let (k1, k2) = (
            kinetic_pass(&model, &mut d1, &s),
            kinetic_pass_baseline(&model, &mut d2, &s),
        );
        assert_eq!(k1.to_bits(), k2.to_bits(), "trial {trial}");
        rnea_pass(&model, &mut d1, Some(&qd), Some(&a), &mut t1);
        rnea_pass_baseline(&model, &mut d2, Some(&qd), Some(&a), &mut t2);
        assert_eq!(bits(&t1), bits(&t2), "rnea, trial {trial}");
    }
}
