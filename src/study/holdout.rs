//! Held-out plants: gains scored on plants drawn from a scenario's `[sweep]` ranges with
//! sweep indices that learning never uses ([`crate::util::seeds::holdout_plant`]), so that a
//! claim about learned gains can be judged on plants they were not learned on.

use std::path::Path;

use serde::Serialize;

use crate::closed_loop::StepRecord;
use crate::control::FeedbackGains;
use crate::learning::CostObserver;
use crate::scenario::ScenarioConfig;
use crate::sim::Plant;
use crate::util::error::{Error, Result};

/// Most held-out plants one call evaluates.
pub(crate) const MAX_HOLDOUT_PLANTS: u64 = 100_000;

/// One held-out plant's result for the given gains.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HeldOutPlant {
    /// Held-out plant number k (0, 1, ...).
    pub k: u64,
    /// Its sweep index, `seeds::holdout_plant(k)`, and its plant seed.
    pub sample: u64,
    pub seed: u64,
    /// The drawn values, in the order of `[[sweep.parameters]]`.
    pub values: Vec<f64>,
    pub diverged: bool,
    /// The learning's cost with `learning.c1`, `learning.c2` (tracking only, no effort).
    pub cost: f64,
    /// Integral of the applied torque squared, summed over the joints [N^2 m^2 s].
    pub effort: f64,
    /// Per joint (joints counted from 1 at index 0).
    pub rmse_deg: Vec<f64>,
    pub max_abs_deg: Vec<f64>,
    /// Over the scenario's steady-state window; NaN when the run diverged.
    pub ss_max_abs_deg: Vec<f64>,
}

/// Replays a run's log through the learning cost, in the order the learner accumulates it.
fn cost_of(log: &crate::closed_loop::RunLog, c1: &[f64], c2: &[f64], dt: f64) -> (f64, f64) {
    use crate::closed_loop::Observer;
    let n = log.n;
    let mut obs = CostObserver::new(c1, c2, dt);
    for (i, t) in log.t.iter().enumerate() {
        let r = i * n..(i + 1) * n;
        obs.record(&StepRecord {
            t: *t,
            q: &log.q[r.clone()],
            qd: &log.qd[r.clone()],
            q_ref: &log.q_ref[r.clone()],
            qd_ref: &log.qd_ref[r.clone()],
            tau_cmd: &log.tau_cmd[r.clone()],
            tau: &log.tau[r],
            lyapunov: None,
        });
    }
    (obs.q, obs.effort)
}

/// Scores `gains` with the scenario's learning controller (`learning.controller`: a `pd`,
/// `pdr` or `computed_torque`) on held-out plants 0..n of its `[sweep]`, in parallel on `threads` worker threads
/// (`None`: one per core). The result is in plant order and the same at any thread count.
/// Each plant runs the scenario's reference for its duration, with the noise seed of its
/// sweep index.
pub fn evaluate_held_out(
    cfg: &ScenarioConfig,
    dir: &Path,
    gains: &FeedbackGains,
    n: u64,
    threads: Option<usize>,
) -> Result<Vec<HeldOutPlant>> {
    use rayon::prelude::*;
    let learning = cfg.learning.as_ref().ok_or_else(|| {
        Error::Config("held-out plants: the scenario has no [learning] table".into())
    })?;
    let sweep = cfg.sweep.as_ref().ok_or_else(|| {
        Error::Config(
            "held-out plants are drawn from [sweep] ranges, and the scenario has none".into(),
        )
    })?;
    if n == 0 || n > MAX_HOLDOUT_PLANTS {
        return Err(Error::Config(format!(
            "held-out plants: {n}; must be in 1..={MAX_HOLDOUT_PLANTS}"
        )));
    }
    sweep.check(&cfg.plant)?;
    // Every range at both ends before the first held-out plant, as `sweep` does.
    sweep
        .check_ends(cfg, dir)
        .map_err(|e| Error::Config(format!("held-out plants: checking [sweep]: {e}")))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| Error::msg(format!("starting the worker threads: {e}")))?;
    let one = |k: u64| -> Result<HeldOutPlant> {
        let index = crate::util::seeds::holdout_plant(k);
        let (c, values) = crate::sweep::sample_config(cfg, sweep, index)?;
        let seed = c.plant.seed;
        let mut sc = c
            .build(dir)
            .map_err(|e| Error::Config(format!("held-out plant {k} (values {values:?}): {e}")))?;
        let ctrl = sc.controller_index(&learning.controller).ok_or_else(|| {
            Error::Config(format!(
                "learning.controller = '{}': no controller of that name",
                learning.controller
            ))
        })?;
        sc.controllers[ctrl].1.set_gains(gains.clone())?;
        let run = sc.run_controller(ctrl)?;
        let (cost, effort) = cost_of(
            &run.log,
            &learning.c1,
            &learning.c2,
            sc.plant.control_period(),
        );
        Ok(HeldOutPlant {
            k,
            sample: index as u64,
            seed,
            values,
            diverged: run.diverged.is_some(),
            cost,
            effort,
            rmse_deg: run.metrics.iter().map(|m| m.rmse_deg).collect(),
            max_abs_deg: run.metrics.iter().map(|m| m.max_abs_deg).collect(),
            ss_max_abs_deg: run.metrics.iter().map(|m| m.ss_max_abs_deg).collect(),
        })
    };
    pool.install(|| (0..n).into_par_iter().map(one).collect())
}
