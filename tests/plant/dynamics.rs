//! The nominal dynamics: closed form against the serial chain, both against MuJoCo on the same
//! unperturbed model, and the identities (H symmetric positive definite, H_dot - 2C skew).

use crate::common::{rel_diff, root};
use cobot_track::dynamics::{Dynamics, SerialChain, TwoLink, TwoLinkParams};
use cobot_track::sim::MujocoReference;
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};

fn two_link_chain() -> SerialChain {
    SerialChain::from_urdf(&root("models/two_link.urdf")).unwrap()
}

fn spatial_chain() -> SerialChain {
    SerialChain::from_urdf(&root("tests/models/spatial4.urdf")).unwrap()
}

fn max_abs(m: &DMatrix<f64>) -> f64 {
    m.iter().fold(0.0f64, |a, v| a.max(v.abs()))
}

#[test]
fn closed_form_reads_table_1_from_the_urdf() {
    let t = TwoLink::from_urdf(&root("models/two_link.urdf")).unwrap();
    let p = t.params();
    let paper = TwoLinkParams::paper();
    for (a, b) in [
        (p.m1, paper.m1),
        (p.m2, paper.m2),
        (p.l1, paper.l1),
        (p.lc1, paper.lc1),
        (p.lc2, paper.lc2),
        (p.i1, paper.i1),
        (p.i2, paper.i2),
        (p.s1, paper.s1),
        (p.s2, paper.s2),
    ] {
        assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    }
}

#[test]
fn closed_form_rejects_a_spatial_arm() {
    let e = TwoLink::from_urdf(&root("tests/models/spatial4.urdf")).unwrap_err();
    assert!(e.to_string().contains("not the planar 2-link arm"), "{e}");
}

/// Compares nominal H and bias with MuJoCo's on `file` at `n` random states.
fn agree_with_mujoco(chain: &SerialChain, file: &str, n: usize, seed: u64) -> f64 {
    let model = MujocoReference::load(&root(file)).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let dof = chain.dof();
    let mut worst = 0.0f64;
    for _ in 0..n {
        let q: Vec<f64> = (0..dof).map(|_| rng.gen_range(-3.0..3.0)).collect();
        let qd: Vec<f64> = (0..dof).map(|_| rng.gen_range(-5.0..5.0)).collect();
        let mj = model.dynamics(&q, &qd).unwrap();
        let (m, b) = (mj.mass, mj.bias);
        let qv = DVector::from_vec(q);
        let qdv = DVector::from_vec(qd);
        let h = chain.mass_matrix(&qv);
        let bias = chain.bias(&qv, &qdv);
        for i in 0..dof {
            for j in 0..dof {
                worst = worst.max(rel_diff(h[(i, j)], m[i * dof + j]));
            }
            worst = worst.max(rel_diff(bias[i], b[i]));
        }
    }
    worst
}

#[test]
fn two_link_nominal_equals_mujoco_on_urdf_and_mjcf() {
    let chain = two_link_chain();
    let on_urdf = agree_with_mujoco(&chain, "models/two_link.urdf", 200, 1);
    let on_mjcf = agree_with_mujoco(&chain, "models/two_link.xml", 200, 2);
    assert!(on_urdf <= 1e-9, "URDF: {on_urdf:e}");
    assert!(on_mjcf <= 1e-9, "MJCF: {on_mjcf:e}");
}

#[test]
fn spatial_chain_equals_mujoco() {
    let chain = spatial_chain();
    assert_eq!(chain.dof(), 4);
    let worst = agree_with_mujoco(&chain, "tests/models/spatial4.urdf", 200, 3);
    assert!(worst <= 1e-9, "{worst:e}");
}

#[test]
fn coriolis_matrix_times_qd_is_the_velocity_product_torque() {
    // C qd + G must equal the RNEA bias for the general chain, computed two different ways.
    let chain = spatial_chain();
    let q = DVector::from_vec(vec![0.4, -1.1, 0.2, 2.3]);
    let qd = DVector::from_vec(vec![-0.7, 1.9, 0.5, -2.2]);
    let lhs = chain.coriolis_matrix(&q, &qd) * &qd + chain.gravity(&q);
    let rhs = chain.bias(&q, &qd);
    assert!((lhs - rhs).amax() < 1e-12);
}

/// `H_dot` by central differences along `q(t) = q + t qd`.
fn h_dot<D: Dynamics>(d: &D, q: &DVector<f64>, qd: &DVector<f64>) -> DMatrix<f64> {
    let eps = 1e-6;
    (d.mass_matrix(&(q + qd * eps)) - d.mass_matrix(&(q - qd * eps))) / (2.0 * eps)
}

fn state(n: usize) -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
    (
        prop::collection::vec(-3.2f64..3.2, n),
        prop::collection::vec(-4.0f64..4.0, n),
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn closed_form_equals_chain((q, qd) in state(2)) {
        let chain = two_link_chain();
        let closed = TwoLink::from_urdf(&root("models/two_link.urdf")).unwrap();
        let q = DVector::from_vec(q);
        let qd = DVector::from_vec(qd);
        prop_assert!(max_abs(&(chain.mass_matrix(&q) - closed.mass_matrix(&q))) <= 1e-12);
        prop_assert!(max_abs(&(chain.coriolis_matrix(&q, &qd) - closed.coriolis_matrix(&q, &qd))) <= 1e-12);
        prop_assert!((chain.gravity(&q) - closed.gravity(&q)).amax() <= 1e-12);
        prop_assert!((chain.bias(&q, &qd) - closed.bias(&q, &qd)).amax() <= 1e-12);
        prop_assert!(max_abs(&(chain.damping() - closed.damping())) <= 1e-12);
        // The fused model torque of the closed form equals the matrix form of the chain.
        let v = DVector::from_vec(vec![qd[1] * 0.5, -qd[0]]);
        let a = DVector::from_vec(vec![q[0] - q[1], 0.3]);
        let fused = closed.model_torque(&q, &qd, &v, &a);
        let matrices = chain.mass_matrix(&q) * &a + chain.coriolis_matrix(&q, &qd) * &v + chain.gravity(&q) + chain.damping() * &qd;
        prop_assert!((fused - matrices).amax() <= 1e-12);
        let form = closed.inertia_form(&q, &v);
        prop_assert!((form - v.dot(&(chain.mass_matrix(&q) * &v))).abs() <= 1e-12 * form.abs().max(1.0));
    }

    #[test]
    fn h_is_symmetric_positive_definite((q, _qd) in state(4)) {
        for d in [&spatial_chain(), &two_link_chain()] {
            let n = d.dof();
            let h = d.mass_matrix(&DVector::from_vec(q[..n].to_vec()));
            prop_assert!(max_abs(&(&h - h.transpose())) <= 1e-14 * max_abs(&h));
            let eig = h.clone().symmetric_eigenvalues();
            prop_assert!(eig.min() > 0.0, "eigenvalues {eig}");
        }
    }

    #[test]
    fn h_dot_minus_two_c_is_skew((q, qd) in state(4)) {
        for d in [&spatial_chain(), &two_link_chain()] {
            let n = d.dof();
            let q = DVector::from_vec(q[..n].to_vec());
            let qd = DVector::from_vec(qd[..n].to_vec());
            let n_mat = h_dot(d, &q, &qd) - d.coriolis_matrix(&q, &qd) * 2.0;
            let sym = (&n_mat + n_mat.transpose()) * 0.5;
            let scale = max_abs(&n_mat).max(1.0);
            prop_assert!(max_abs(&sym) <= 1e-7 * scale, "symmetric part {:e}", max_abs(&sym));
        }
    }
}
