//! `instructions`: the work that `scripts/bench-instructions.sh` counts with callgrind.
//!
//! Wall-clock times on a shared machine move by tens of percent from one minute to the next;
//! instruction counts of the same binary on the same inputs do not. This command runs each
//! measured piece of work exactly once inside a function of its own that is never inlined,
//! so that `callgrind_annotate --inclusive=yes` attributes to it everything it executes:
//!
//! | function | what runs |
//! |---|---|
//! | `count_closed_loop` | one run of the controller with its full log (every control step) |
//! | `bare_replay_steps` (in the plant) | bare `mj_step` replaying that run's generalized forces |
//! | `count_model_torque` | `calls` evaluations of the nominal model torque `H a + C v + G + D qd` |
//! | `count_learning_iteration` | one learning iteration (one episode and the tuner's update) |
//!
//! The closed loop and the replay take the same number of physics steps along the same path
//! (checked bit for bit), so their ratio is the controller's cost over the physics floor. The
//! command prints the step and call counts as JSON, for the script to divide by.

use super::LoadOptions;
use std::path::Path;

use serde_json::json;

use crate::closed_loop::RunLog;
use crate::dynamics::Dynamics;
use crate::learning::Learner;
use crate::scenario::Scenario;
use crate::sim::Plant;
use crate::util::error::{Context, Error, Result};

/// What `instructions` runs.
#[derive(Debug, Clone, Default)]
pub struct InstructionOptions {
    /// The controller whose closed loop is run and replayed (by name).
    pub controller: Option<String>,
    /// Calls of the model torque (0: none).
    pub model_torque_calls: usize,
    /// A learning scenario whose first iteration is run.
    pub learning: Option<std::path::PathBuf>,
}

#[inline(never)]
fn count_closed_loop(sc: &mut Scenario, k: usize, log: &mut RunLog) -> Result<()> {
    sc.simulate(k, log).map(|_| ())
}

#[inline(never)]
fn count_model_torque(sc: &Scenario, states: &[[Vec<f64>; 4]], calls: usize) -> f64 {
    use crate::dynamics::ModelTorqueArgs;
    let n = sc.nominal.dof();
    let mut ws = sc.nominal.make_data();
    let mut tau = vec![0.0; n];
    let mut sink = 0.0;
    for k in 0..calls {
        let [q, qd, v, a] = &states[k % states.len()];
        let x = ModelTorqueArgs { q, qd, v, a };
        sc.nominal.model_torque_into(&mut ws, x, &mut tau);
        sink += tau[0];
    }
    sink
}

#[inline(never)]
fn count_learning_iteration(learner: &mut Learner) -> Result<()> {
    learner.step().map(|_| ())
}

/// Seeded random states (q, qd, v, a) for the model torque, in [-1.5, 1.5].
fn random_states(n: usize) -> Vec<[Vec<f64>; 4]> {
    use rand::Rng;
    let mut rng = crate::util::seeds::rng(1, 0);
    (0..64)
        .map(|_| std::array::from_fn(|_| (0..n).map(|_| rng.gen_range(-1.5..1.5)).collect()))
        .collect()
}

/// The closed loop of one controller and its bare replay: the physics steps of each.
fn closed_and_replay(sc: &mut Scenario, name: &str) -> Result<serde_json::Value> {
    let k = sc.controller_index(name).ok_or_else(|| {
        let names: Vec<&str> = sc.controllers.iter().map(|(n, _)| n.as_str()).collect();
        Error::Config(format!(
            "controller '{name}': the scenario has {}",
            names.join(", ")
        ))
    })?;
    let (q0, qd0) = (sc.options.q0.clone(), sc.options.qd0.clone());
    let mut log = RunLog::try_with_capacity(sc.plant.dof(), sc.steps())?;
    count_closed_loop(sc, k, &mut log)?;
    let q_end = sc.plant.true_state().q;
    let replay = sc.plant.time_replay(&q0, &qd0, &log.tau)?;
    Ok(json!({
        "controller": name,
        "physics_steps": log.len() * sc.plant.substeps(),
        "replay_same_path": replay.q_end == q_end,
    }))
}

/// Runs the parts `opts` names on the scenario at `path`; returns their counts as JSON.
pub fn instructions(
    path: &Path,
    opts: &InstructionOptions,
    load: &LoadOptions,
) -> Result<serde_json::Value> {
    crate::util::fsguard::cap_count(
        "model torque calls",
        opts.model_torque_calls as u64,
        10_000_000,
    )?;
    let mut sc = super::run::load_scenario(path, load)?;
    let mut out = json!({"scenario": sc.config.name, "joints": sc.plant.dof(),
                         "simd_copy": crate::dynamics::simd_copy()});
    if let Some(name) = &opts.controller {
        out["closed_loop"] = closed_and_replay(&mut sc, name)?;
    }
    if opts.model_torque_calls > 0 {
        let states = random_states(sc.nominal.dof());
        std::hint::black_box(count_model_torque(&sc, &states, opts.model_torque_calls));
        out["model_torque_calls"] = json!(opts.model_torque_calls);
    }
    if let Some(file) = &opts.learning {
        let lsc = super::run::load_scenario(file, load)?;
        let steps = lsc.steps() * lsc.plant.substeps();
        let mut learner = Learner::new(lsc).context("setting up the learning")?;
        count_learning_iteration(&mut learner)?;
        out["learning_iteration_physics_steps"] = json!(steps);
    }
    Ok(out)
}
