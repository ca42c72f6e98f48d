//! Sensitivity: the variants of the open choices, each re-learned and re-judged.

use rayon::prelude::*;

use crate::config::controller::{ControllerConfig, FeedbackGains, PerJoint};
use crate::config::learning::LearnScheme;
use crate::config::scenario::{InitialConfig, ScenarioConfig};
use crate::learning::{Checkpoint, LearnRow, Learner};
use crate::sim::config::{JointPerturbation, PlantConfig};
use crate::study::claims;
use crate::study::claims::Evidence;
use crate::util::error::{Context, Error, Result};

use super::learn::{learn, nominal_gains, run, with_gains, PaperConfigs};
use super::{CLAIMED, TORQUE_LIMITS};

/// One edit of the open choices.
#[derive(Debug, Clone, PartialEq)]
pub enum Edit {
    /// The learning's upper gain bounds (kp1, kd1, kp2, kd2, ...).
    GainMax(Vec<f64>),
    /// The learning's upper gain bounds times a factor.
    GainMaxScale(f64),
    /// The learning's iterations times a factor.
    Iterations(f64),
    /// The plant seed of all three scenarios.
    Seed(u64),
    /// Each learning iteration starts at rest at q = 0 instead of on the reference.
    FromRest,
    /// Torque limits per joint [N m] on the plant of all three scenarios.
    TorqueLimits(Vec<f64>),
    /// kappa of every robust controller (PDR, PDRF and the learned one).
    Kappa(f64),
    /// Hardware-like sampling on all three scenarios ([`crate::study::margins::hardware_like`]).
    HardwareLike,
}

/// The name of the hardware-like variant, whose verdicts the claims table shows as a column.
pub(crate) const HARDWARE_VARIANT: &str =
    "hardware-like sampling: 1 kHz, 1 ms delay, 2^17 counts/rev, velocity filtered at 100 Hz";

/// A variant of the open choices: a label and the edit.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    pub name: String,
    pub edit: Edit,
}

/// The variants of the reproduction's sensitivity study (the baseline, the scenarios as
/// they are, is not among them).
pub fn variants() -> Vec<Variant> {
    let v = |name: &str, edit| Variant {
        name: name.into(),
        edit,
    };
    vec![
        v(
            "gain box: upper bounds at the paper's learned gains (1200, 120, 300, 20)",
            Edit::GainMax(vec![1200.0, 120.0, 300.0, 20.0]),
        ),
        v("gain box: twice the upper bounds", Edit::GainMaxScale(2.0)),
        v("iterations: half", Edit::Iterations(0.5)),
        v("iterations: double", Edit::Iterations(2.0)),
        v("seed 2", Edit::Seed(2)),
        v("seed 3", Edit::Seed(3)),
        v("learning starts at rest", Edit::FromRest),
        v(
            "torque limits 50 / 15 N m (learning and comparisons)",
            Edit::TorqueLimits(TORQUE_LIMITS.to_vec()),
        ),
        v("kappa 5 (10 x the scenarios' 0.5)", Edit::Kappa(5.0)),
        v(HARDWARE_VARIANT, Edit::HardwareLike),
    ]
}

/// Sets a torque limit on every joint of a plant configuration (joints named as in
/// `names`, limits in the same order).
pub(crate) fn set_torque_limits(plant: &mut PlantConfig, names: &[String], limits: &[f64]) {
    let joints = &mut plant.perturbation.joints;
    for (name, lim) in names.iter().zip(limits) {
        JointPerturbation::entry(joints, name).torque_limit = Some(*lim);
    }
}

/// The joint names of the paper arm's plant, in order.
pub(crate) const PAPER_JOINTS: [&str; 2] = ["joint1", "joint2"];

/// Applies an edit to the three scenarios.
pub fn apply(cfgs: &mut PaperConfigs, edit: &Edit) -> Result<()> {
    let learning = cfgs
        .learn
        .0
        .learning
        .as_mut()
        .ok_or_else(|| Error::Config("paper_learn.toml has no [learning]".into()))?;
    match edit {
        Edit::GainMax(m) => learning.es.max = m.clone(),
        Edit::GainMaxScale(f) => learning.es.max.iter_mut().for_each(|m| *m *= f),
        Edit::Iterations(f) => {
            learning.iterations = ((learning.iterations as f64 * f).round() as u64).max(1)
        }
        Edit::Seed(s) => cfgs.all_mut().into_iter().for_each(|c| c.plant.seed = *s),
        Edit::FromRest => {
            let n = PAPER_JOINTS.len();
            cfgs.learn.0.initial = Some(InitialConfig {
                q: vec![0.0; n],
                qd: vec![0.0; n],
                keyframe: None,
            });
        }
        Edit::TorqueLimits(l) => {
            let names: Vec<String> = PAPER_JOINTS.iter().map(|s| s.to_string()).collect();
            for c in cfgs.all_mut() {
                set_torque_limits(&mut c.plant, &names, l);
            }
        }
        Edit::Kappa(k) => {
            for c in cfgs.all_mut() {
                for ctrl in c.controllers.iter_mut() {
                    if let ControllerConfig::Pdr { kappa, .. }
                    | ControllerConfig::Pdrf { kappa, .. } = ctrl
                    {
                        *kappa = PerJoint::All(*k);
                    }
                }
            }
        }
        Edit::HardwareLike => {
            for c in cfgs.all_mut() {
                *c = crate::study::margins::hardware_like(c);
            }
        }
    }
    Ok(())
}

/// One variant's outcome: the learned gains and the verdicts of claims 1 to 5.
#[derive(Debug, Clone, PartialEq)]
pub struct VariantOutcome {
    pub name: String,
    pub gains: FeedbackGains,
    pub verdicts: Vec<bool>,
}

/// Whether every plant seed of the paper scenarios goes unused when learning: no plant draws
/// random numbers, learning runs on the scenario's own plant, and the tuner is the
/// sinusoidal extremum seeking (SPSA draws its signs from the plant seed by default).
pub(super) fn seeds_unused(cfgs: &PaperConfigs) -> bool {
    let learning = cfgs.learn.0.learning.as_ref();
    learning.is_some_and(|l| l.plants <= 1 && sinusoidal_es(&cfgs.learn.0))
        && [&cfgs.learn.0, &cfgs.step.0, &cfgs.sine.0]
            .iter()
            .all(|c| !c.plant.has_random_streams())
}

/// Whether the learning scenario's tuner is the sinusoidal extremum seeking (whose steps
/// depend on neither the budget nor any seed).
fn sinusoidal_es(learn: &ScenarioConfig) -> bool {
    let (Some(l), Ok(g)) = (learn.learning.as_ref(), nominal_gains(learn)) else {
        return false;
    };
    matches!(
        l.resolved_scheme(g.kp.len() + g.kd.len()),
        Ok(LearnScheme::Es)
    )
}

/// Whether variant `v` provably learns, for a while, what the baseline learning (the
/// unedited scenarios') learns, so that it can start from the baseline's result
/// ([`continued_learning`]): another plant seed when the seeds go unused ([`seeds_unused`]),
/// or more iterations with the sinusoidal extremum seeking and no stopping rule.
pub(crate) fn starts_from_baseline(base: &PaperConfigs, v: &Variant) -> bool {
    let Some(l) = base.learn.0.learning.as_ref() else {
        return false;
    };
    match &v.edit {
        Edit::Seed(_) => seeds_unused(base),
        Edit::Iterations(f) => *f >= 1.0 && sinusoidal_es(&base.learn.0) && l.stop.is_none(),
        _ => false,
    }
}

/// A learning of the variant `v` that starts from the baseline's (the reproduction's own
/// learning on the unedited scenarios, as its checkpoint) instead of from scratch, where
/// the variant provably learns the same iterations as the baseline:
///
/// - another plant seed, when the seeds go unused ([`seeds_unused`]): the same run, so the
///   baseline as it is;
/// - more iterations, with the sinusoidal extremum seeking and no stopping rule (its steps
///   do not depend on the budget): the baseline's iterations, then the rest.
///
/// `None`: learn from scratch.
pub(super) fn continued_learning(
    cfgs: &PaperConfigs,
    v: &Variant,
    base: &PaperConfigs,
    baseline: Option<&Checkpoint>,
    stop: Stop,
) -> Result<Option<(Vec<LearnRow>, FeedbackGains)>> {
    let (Some(cp), Some(l)) = (baseline, cfgs.learn.0.learning.as_ref()) else {
        return Ok(None);
    };
    if !starts_from_baseline(base, v) || l.iterations < cp.state.iteration {
        return Ok(None);
    }
    let sc = cfgs
        .learn
        .0
        .build(&cfgs.learn.1)
        .context("building the learning scenario")?;
    let mut learner = Learner::new(sc).context("setting up the learning")?;
    // The checkpoint is the baseline's, whose settings differ from the variant's in the
    // seed or the budget only: tie it to the variant's inputs. Its state and rows are still
    // checked against the variant's bounds.
    let own = learner.checkpoint();
    let mut cp = cp.clone();
    (cp.fingerprint, cp.inputs) = (own.fingerprint, own.inputs);
    if learner.restore(cp).is_err() {
        // Not the baseline's scenario after all: learn from scratch.
        return Ok(None);
    }
    Ok(Some(finish_learning(learner, stop)?))
}

/// Asked between learning iterations: `true` stops the learning with an error (the
/// command was interrupted).
pub type Stop<'a> = &'a (dyn Fn() -> bool + Sync);

/// Runs a learner to its budget; the rows and the learned (final) gains.
pub(super) fn finish_learning(
    mut learner: Learner,
    stop: Stop,
) -> Result<(Vec<LearnRow>, FeedbackGains)> {
    let total = learner.config().iterations;
    while learner.done() < total {
        if stop() {
            return Err(Error::Usage(format!(
                "interrupted at learning iteration {}",
                learner.done()
            )));
        }
        learner.step()?;
    }
    if learner.tuner().state().first_cost.is_none() {
        return Err(Error::Config(format!(
            "every one of the {total} learning iterations diverged; no gains were learned"
        )));
    }
    Ok((learner.rows().to_vec(), learner.gains_file().final_gains))
}

/// Re-learns and re-judges under one variant. With `baseline`, the checkpoint of the
/// learning on the unedited scenarios, a variant that provably repeats some of it starts
/// from there (the same numbers, bit for bit, as learning it from scratch).
pub(crate) fn judge_variant(
    base: &PaperConfigs,
    v: &Variant,
    baseline: Option<&Checkpoint>,
    stop: Stop,
) -> Result<VariantOutcome> {
    let mut cfgs = base.clone();
    apply(&mut cfgs, &v.edit)?;
    let ctx = || format!("sensitivity variant '{}'", v.name);
    let continued = continued_learning(&cfgs, v, base, baseline, stop).with_context(ctx)?;
    let (rows, gains) = match continued {
        Some(learned) => learned,
        None => learn(&cfgs.learn.0, &cfgs.learn.1, stop).with_context(ctx)?,
    };
    let step = run(
        &with_gains(&cfgs.step.0, &gains, &CLAIMED),
        &cfgs.step.1,
        "step",
    )
    .with_context(ctx)?;
    let sine = run(
        &with_gains(&cfgs.sine.0, &gains, &CLAIMED),
        &cfgs.sine.1,
        "sine",
    )
    .with_context(ctx)?;
    let verdicts = claims::verdicts(&Evidence {
        learning: &rows,
        step: &step,
        sine: &sine,
        sine_limited: None,
    });
    Ok(VariantOutcome {
        name: v.name.clone(),
        gains,
        verdicts,
    })
}

/// Every variant, in parallel (each learning is sequential), in the order given; `baseline`
/// as in [`judge_variant`].
pub fn sensitivity(
    base: &PaperConfigs,
    vs: &[Variant],
    baseline: Option<&Checkpoint>,
    stop: Stop,
) -> Result<Vec<VariantOutcome>> {
    vs.par_iter()
        .map(|v| judge_variant(base, v, baseline, stop))
        .collect()
}
