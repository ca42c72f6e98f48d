//! Tree dynamics (`dynamics::tree`): no heap allocation once the workspace exists. An
//! ignored test times the algorithms: `cargo test --release --test allocation --
//! --ignored --nocapture timings`.

use std::hint::black_box;
use std::time::Instant;

use crate::common::counting::allocations;
use crate::common::tree::*;
use cobot_track::dynamics::tree::{
    bias, coriolis_matrix, crba, damping_torque, forward_kinematics, gravity, kinetic_form,
    model_torque, passivity_rnea, rnea,
};
use cobot_track::dynamics::{Dynamics, TreeData};
use nalgebra::DMatrix;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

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
