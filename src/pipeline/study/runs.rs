//! One arm loaded, and one learning run of a scheme on it.

use super::LoadOptions;
use std::path::Path;
use std::time::Instant;

use crate::bail;
use crate::config::learning::{
    AutoWord, BoConfig, CmaesConfig, DitherFrequencies, EsConfig, LearnScheme, LearningConfig,
    Scheme, SpsaConfig,
};
use crate::control::FeedbackGains;
use crate::learning::Learner;
use crate::util::error::{Context, Error, Result};

use super::{Arm, Problem, RunResult};

pub(super) fn load_arm(p: Problem, scenarios: &Path, load: &LoadOptions) -> Result<Arm> {
    let path = scenarios.join(p.scenario);
    let (cfg, dir) = super::run::load_config(&path, load)
        .with_context(|| format!("loading {}", path.display()))?;
    let sc = cfg
        .build(&dir)
        .with_context(|| format!("building {}", path.display()))?;
    let mut learner = Learner::new(sc).with_context(|| format!("{}", path.display()))?;
    let nominal = learner
        .scenario()
        .controllers
        .iter()
        .find(|(n, _)| *n == learner.config().controller)
        .map(|(_, c)| c.gains().to_flat())
        .ok_or_else(|| Error::msg("the learning controller is missing"))?;
    let (lo, hi) = learner.gain_box();
    let (lo, hi) = (lo.to_vec(), hi.to_vec());
    let start_cost = learner
        .evaluate(&FeedbackGains::from_flat(&nominal))?
        .ok_or_else(|| Error::msg(format!("{}: the start gains diverge", path.display())))?;
    let base = learner.config().clone();
    let mut sweep_cfg = cfg.clone();
    if let Some(f) = p.held_out_sweep {
        let sp = scenarios.join(f);
        let (other, _) = super::run::load_config(&sp, load)
            .with_context(|| format!("loading {}", sp.display()))?;
        sweep_cfg.sweep = other.sweep;
    }
    if sweep_cfg.sweep.is_none() {
        bail!(
            "{}: held-out plants are drawn from a [sweep], and it has none",
            path.display()
        );
    }
    Ok(Arm {
        problem: p,
        cfg,
        dir,
        base,
        nominal,
        lo,
        hi,
        start_cost,
        sweep_cfg,
    })
}

/// The scenario's own settings when it uses `scheme`, else the preset: extremum seeking
/// with automatic frequencies, 0.1 log-unit dithers, gamma 0.05, washout 0.05 and ln Q;
/// SPSA, CMA-ES and Bayesian optimisation with their defaults. Every scheme gets the
/// scenario's box, the budget and the seed.
pub(super) fn variant(
    arm: &Arm,
    scheme: LearnScheme,
    seed: u64,
    budget: u64,
) -> Result<LearningConfig> {
    let base = &arm.base;
    let own = base.resolved_scheme(arm.nominal.len())?;
    let mut l = base.clone();
    l.iterations = budget;
    l.stop = None;
    l.scheme = Some(scheme);
    l.cmaes = None;
    l.bo = None;
    let n = arm.nominal.len();
    let boxed = |mut es: EsConfig| {
        es.min = arm.lo.clone();
        es.max = arm.hi.clone();
        es.divergence_penalty = base.es.divergence_penalty;
        es
    };
    let keep = own == scheme;
    match scheme {
        LearnScheme::Es if keep => {}
        LearnScheme::Es => {
            l.min = None;
            l.max = None;
            l.es = boxed(EsConfig {
                amplitudes: vec![0.1; n],
                frequencies: Some(DitherFrequencies::Auto(AutoWord::Auto)),
                adaptation_gain: vec![0.05],
                washout: Some(0.05),
                ..EsConfig::default()
            });
        }
        LearnScheme::Spsa => {
            if !keep {
                l.min = None;
                l.max = None;
                l.es = boxed(EsConfig {
                    scheme: Scheme::Spsa,
                    ..EsConfig::default()
                });
            }
            l.es.spsa.get_or_insert_with(SpsaConfig::default).seed = Some(seed);
        }
        LearnScheme::Cmaes | LearnScheme::Bo => {
            let penalty = base.es.divergence_penalty;
            l.es = EsConfig::default();
            l.min = Some(arm.lo.clone().into());
            l.max = Some(arm.hi.clone().into());
            if scheme == LearnScheme::Cmaes {
                l.cmaes = Some(CmaesConfig {
                    seed: Some(seed),
                    divergence_penalty: penalty,
                    ..CmaesConfig::default()
                });
            } else {
                l.bo = Some(BoConfig {
                    seed: Some(seed),
                    divergence_penalty: penalty,
                    ..BoConfig::default()
                });
            }
        }
    }
    Ok(l)
}

pub(super) fn run_one(
    arm: &Arm,
    ai: usize,
    scheme: LearnScheme,
    seed: u64,
    budget: u64,
) -> Result<RunResult> {
    let mut cfg = arm.cfg.clone();
    cfg.learning = Some(variant(arm, scheme, seed, budget)?);
    let sc = cfg.build(&arm.dir)?;
    let mut learner = Learner::new(sc)
        .with_context(|| format!("{} with scheme {}", arm.problem.arm, scheme.name()))?;
    learner.set_threads(1)?;
    let t0 = Instant::now();
    for _ in 0..budget {
        learner.step()?;
    }
    let seconds = t0.elapsed().as_secs_f64();
    let mut best = Vec::with_capacity(budget as usize);
    let mut b = f64::INFINITY;
    for r in learner.rows() {
        if !r.diverged && r.cost.is_finite() {
            b = b.min(r.cost);
        }
        best.push(b);
    }
    let best_gains = learner
        .tuner()
        .state()
        .best_gains
        .clone()
        .unwrap_or_else(|| arm.nominal.clone());
    Ok(RunResult {
        arm: ai,
        scheme,
        best,
        best_gains,
        seconds,
    })
}
