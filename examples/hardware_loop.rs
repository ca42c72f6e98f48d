//! The core in a user's own control loop, without MuJoCo: PDR on the nominal model of a
//! URDF arm, fed by a state-reading closure and writing torques through another, with the
//! tuner adjusting the feedback gains between episodes.
//!
//! `cargo run --release --no-default-features --example hardware_loop [URDF]` (default:
//! models/two_link.urdf). On a real arm `read_state` reads the encoders and `write_torque`
//! commands the drives; here both talk to a stand-in arm: the nominal model with every
//! inertia and bias 25 % larger (an unmodelled payload), integrated at 1 kHz by explicit
//! Euler, which suits the bundled two-link arm at these gains: for a 6- or 7-DOF arm with
//! light wrist joints, scale the start gains to each joint's inertia or the stand-in
//! diverges (the episode says so and scores as a failure).

use std::cell::RefCell;
use std::path::Path;
use std::sync::Arc;

use cobot_track::prelude::*;
use nalgebra::{DMatrix, DVector};

const PERIOD: f64 = 0.001;
const EPISODE_STEPS: usize = 3000;
const EPISODES: usize = 12;

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), cobot_track::Error> {
    let urdf = std::env::args()
        .nth(1)
        .unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/models/two_link.urdf").into());
    let file = UrdfModel::from_urdf_file(Path::new(&urdf))?;
    let nominal = Arc::new(Nominal::Tree(TreeModel::from_urdf_model(&file, &[])?));
    let n = nominal.dof();

    // The reference: a sine on every joint; the cost weights of the iteration cost.
    let reference = Sines::sine(vec![0.0; n], &vec![0.4; n], &vec![2.0; n], &vec![0.0; n])?;
    let (c1, c2) = (vec![1.0; n], vec![0.01; n]);

    // The tuner: SPSA over the flat gains (kp1, kd1, kp2, kd2, ...) in a box around the start.
    let start = FeedbackGains {
        kp: vec![40.0; n],
        kd: vec![8.0; n],
    };
    let x0 = start.to_flat();
    let names: Vec<String> = (0..n)
        .flat_map(|j| [format!("kp{}", j + 1), format!("kd{}", j + 1)])
        .collect();
    let cfg = EsConfig {
        scheme: Scheme::Spsa,
        min: x0.iter().map(|x| x * 0.2).collect(),
        max: x0.iter().map(|x| x * 5.0).collect(),
        ..EsConfig::default()
    };
    let mut tuner = ExtremumSeeking::new(cfg, x0, &names)?;

    // The two closures share the arm (on hardware: the drive's handle).
    let arm = RefCell::new(StandInArm::new(nominal.clone(), 1.25));
    for episode in 1..=EPISODES {
        let gains = FeedbackGains::from_flat(&tuner.probe());
        let bound = UncertaintyBound::uniform(n, 1.0, 0.5, 0.0);
        let mut pdr = Pdr::new(nominal.clone(), gains, vec![5.0; n], vec![0.5; n], bound)?;
        arm.borrow_mut().reset(&reference);
        let mut cost = IterationCost::new(&c1, &c2, PERIOD);
        run_episode(
            &mut pdr,
            &reference,
            &mut cost,
            |x| arm.borrow().read_state(x),
            |tau| arm.borrow_mut().write_torque(tau),
        );
        let finite = Some(cost.q).filter(|q| q.is_finite());
        let step = tuner.update(finite);
        match finite {
            Some(_) => println!("episode {episode:2}: cost {:.6}", step.cost),
            None => println!("episode {episode:2}: diverged (scored as a failure)"),
        }
    }
    let best = FeedbackGains::from_flat(&tuner.estimate());
    println!("tuned kp {:.2?}", best.kp);
    println!("tuned kd {:.2?}", best.kd);
    Ok(())
}

/// One episode of the control loop: read the state, evaluate the reference, compute the
/// torque, write it, accumulate the cost. Nothing here allocates.
fn run_episode(
    ctrl: &mut dyn Controller,
    reference: &dyn Trajectory,
    cost: &mut IterationCost,
    mut read_state: impl FnMut(&mut Sample),
    mut write_torque: impl FnMut(&[f64]),
) {
    let n = reference.dof();
    let mut x = Sample::zeros(n);
    let mut tau = vec![0.0; n];
    for k in 0..EPISODE_STEPS {
        x.t = k as f64 * PERIOD;
        read_state(&mut x);
        reference.eval(
            x.t,
            x.q_ref.as_mut_slice(),
            x.qd_ref.as_mut_slice(),
            x.qdd_ref.as_mut_slice(),
        );
        ctrl.torque(&x, &mut tau);
        write_torque(&tau);
        cost.add(&x, &tau);
    }
}

/// A stand-in for the real arm: `scale` times the nominal inertia and bias, semi-implicit
/// Euler at the control period.
struct StandInArm {
    model: Arc<Nominal>,
    scale: f64,
    q: DVector<f64>,
    qd: DVector<f64>,
}

impl StandInArm {
    fn new(model: Arc<Nominal>, scale: f64) -> Self {
        let n = model.dof();
        StandInArm {
            model,
            scale,
            q: DVector::zeros(n),
            qd: DVector::zeros(n),
        }
    }

    fn reset(&mut self, reference: &dyn Trajectory) {
        self.q = DVector::from_vec(reference.initial_position());
        self.qd.fill(0.0);
    }

    fn read_state(&self, x: &mut Sample) {
        x.q.copy_from(&self.q);
        x.qd.copy_from(&self.qd);
    }

    fn write_torque(&mut self, tau: &[f64]) {
        let h: DMatrix<f64> = self.model.mass_matrix(&self.q) * self.scale;
        let b = self.model.bias(&self.q, &self.qd) * self.scale;
        let rhs = DVector::from_column_slice(tau) - b;
        if let Some(qdd) = h.cholesky().map(|c| c.solve(&rhs)) {
            self.qd += qdd * PERIOD;
            self.q += &self.qd * PERIOD;
        }
    }
}
