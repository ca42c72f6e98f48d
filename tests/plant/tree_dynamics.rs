//! Tree dynamics (`dynamics::tree`): the branching arm-plus-gripper tree against MuJoCo (H
//! with armature, qfrc_bias).

use crate::common::root;
use crate::common::tree::*;
use cobot_track::dynamics::tree::{bias, crba};
use nalgebra::DMatrix;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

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
