//! A control step allocates nothing, for any number of joints: PD with gravity
//! compensation, PDR (also PDRF) and computed torque on the tree nominal model of the bundled
//! 6-DOF arm and the 7-DOF test arm, with the Lyapunov function too.

use std::sync::Arc;

use crate::common::counting::allocations_in;
use crate::common::root;
use cobot_track::control::{
    ComputedTorque, Controller, FeedbackGains, Pd, Pdr, Sample, UncertaintyBound,
};
use cobot_track::dynamics::{Nominal, TreeModel, UrdfModel};
use nalgebra::DVector;

fn controllers(urdf: &str) -> (usize, Vec<Box<dyn Controller>>) {
    let chain = UrdfModel::from_urdf_file(&root(urdf)).unwrap();
    let n = chain.dof();
    let nominal = Arc::new(Nominal::Tree(
        TreeModel::from_urdf_model(&chain, &vec![0.05; n]).unwrap(),
    ));
    let g = FeedbackGains {
        kp: vec![100.0; n],
        kd: vec![20.0; n],
    };
    // Per-joint robust terms: a bound and a kappa of their own on every joint.
    let mut bound = UncertaintyBound::uniform(n, 1.0, 0.5, 0.1);
    bound.d0[n - 1] = 0.2;
    let kappa: Vec<f64> = (0..n).map(|i| 0.5 / (1.0 + i as f64)).collect();
    let list: Vec<Box<dyn Controller>> = vec![
        Box::new(Pd::new(g.clone(), Some(nominal.clone())).unwrap()),
        Box::new(Pdr::new(nominal.clone(), g.clone(), vec![5.0; n], kappa, bound).unwrap()),
        Box::new(ComputedTorque::new(nominal, g).unwrap()),
    ];
    (n, list)
}

#[test]
fn a_control_step_allocates_nothing() {
    for urdf in ["models/ur5e_class.urdf", "tests/models/arm7.urdf"] {
        let (n, mut list) = controllers(urdf);
        let mut x = Sample::zeros(n);
        x.q = DVector::from_fn(n, |i, _| 0.3 - 0.1 * i as f64);
        x.qd = DVector::from_fn(n, |i, _| 0.2 * i as f64 - 0.4);
        x.q_ref = DVector::from_fn(n, |i, _| 0.25 + 0.05 * i as f64);
        x.qd_ref = DVector::from_fn(n, |i, _| 0.1 * i as f64);
        x.qdd_ref = DVector::from_fn(n, |i, _| -0.3 + 0.1 * i as f64);
        let mut tau = vec![0.0; n];
        for c in list.iter_mut() {
            c.torque(&x, &mut tau); // a first call may size lazily held buffers
            let count = allocations_in(|| {
                for _ in 0..1000 {
                    c.torque(&x, &mut tau);
                    let _ = c.lyapunov(&x);
                }
            });
            assert_eq!(
                count, 0,
                "{urdf}: {count} allocations in 1000 control steps"
            );
            assert!(tau.iter().all(|t| t.is_finite() && *t != 0.0), "{tau:?}");
        }
    }
}
