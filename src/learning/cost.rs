//! The cost of an iteration: the observer that integrates it, the plants' scores and the
//! price of effort.

use serde::Serialize;

use crate::closed_loop::simulate;
use crate::control::FeedbackGains;
use crate::scenario::Scenario;
use crate::sim::Plant;
use crate::util::error::Result;

use super::LearningConfig;

/// The iteration cost as the learner's observer of a run (one type with the core's).
pub use crate::closed_loop::IterationCost as CostObserver;

/// One plant's tracking cost Q and effort E of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlantScore {
    pub q: f64,
    pub effort: f64,
}

/// Gains scored on the learning plants.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// Per plant, `None` where the run diverged.
    pub plants: Vec<Option<PlantScore>>,
    /// The combined cost (`None` if any plant diverged).
    pub cost: Option<f64>,
    /// Means over the plants (`None` if any plant diverged).
    pub tracking: Option<f64>,
    pub effort: Option<f64>,
}

/// The start gains' run that prices effort: plant k costs
/// `Q_k + lambda max(E_k - E0_k, 0)` with `lambda = rho Q_0 / E_0` (means over the plants).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EffortPrice {
    pub q0: f64,
    pub e0: f64,
    pub lambda: f64,
    /// Each plant's start-gain effort `E0_k`, the effort the motion costs anyway.
    pub baseline: Vec<f64>,
}

/// Runs `gains` once on `sc`'s controller `ctrl`: Q and E, `None` if it diverged.
pub(super) fn run_plant(
    sc: &mut Scenario,
    ctrl: usize,
    cfg: &LearningConfig,
    gains: &FeedbackGains,
) -> Result<Option<PlantScore>> {
    let (_, c) = &mut sc.controllers[ctrl];
    c.set_gains(gains.clone())?;
    let mut obs = CostObserver::new(&cfg.c1, &cfg.c2, sc.plant.control_period());
    let out = simulate(
        &mut sc.plant,
        c.as_mut(),
        sc.reference.as_ref(),
        &sc.options,
        &mut obs,
    )?;
    Ok(out.diverged.is_none().then_some(PlantScore {
        q: obs.q,
        effort: obs.effort,
    }))
}
