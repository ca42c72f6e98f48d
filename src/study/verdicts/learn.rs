//! The paper scenarios and the learning runs the verdicts stand on: gains written in, learned
//! and scored on the learning cost, and the seeds learning uses.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use crate::closed_loop::{Observer, StepRecord};
use crate::config::controller::{ControllerConfig, FeedbackGains};
use crate::config::scenario::ScenarioConfig;
use crate::config::sweep::SweepConfig;
use crate::learning::{LearnRow, Learner};
use crate::scenario::ControllerRun;
use crate::sim::Plant;
use crate::util::error::{Context, Error, Result};

use super::held_out::held_out_seed;
use super::sensitivity::{finish_learning, Stop};

/// The three paper scenarios, each with the folder its paths resolve against.
#[derive(Debug, Clone)]
pub struct PaperConfigs {
    pub learn: (ScenarioConfig, PathBuf),
    pub step: (ScenarioConfig, PathBuf),
    pub sine: (ScenarioConfig, PathBuf),
}

impl PaperConfigs {
    /// Loads paper_learn.toml, paper_step.toml and paper_sine.toml from `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        let one = |f: &str| {
            let p = dir.join(f);
            ScenarioConfig::load(&p).with_context(|| format!("loading {}", p.display()))
        };
        Ok(PaperConfigs {
            learn: one("paper_learn.toml")?,
            step: one("paper_step.toml")?,
            sine: one("paper_sine.toml")?,
        })
    }

    pub(super) fn all_mut(&mut self) -> [&mut ScenarioConfig; 3] {
        [&mut self.learn.0, &mut self.step.0, &mut self.sine.0]
    }
}

/// `cfg` with every PDRF controller replaced by the same robust law with `gains` written in
/// (no gains file read), and only the controllers in `keep` (all when empty).
pub(crate) fn with_gains(
    cfg: &ScenarioConfig,
    gains: &FeedbackGains,
    keep: &[&str],
) -> ScenarioConfig {
    let mut c = cfg.clone();
    if !keep.is_empty() {
        c.controllers.retain(|k| keep.contains(&k.name()));
    }
    for k in c.controllers.iter_mut() {
        if let ControllerConfig::Pdrf {
            name,
            s,
            kappa,
            bound,
            ..
        } = k
        {
            *k = ControllerConfig::Pdr {
                name: name.clone(),
                kp: gains.kp.clone(),
                kd: gains.kd.clone(),
                gains: None,
                s: s.clone(),
                kappa: kappa.clone(),
                bound: bound.clone(),
            };
        }
    }
    c
}

/// Runs a scenario's controllers.
pub(super) fn run(cfg: &ScenarioConfig, dir: &Path, what: &str) -> Result<Vec<ControllerRun>> {
    let mut sc = cfg
        .build(dir)
        .with_context(|| format!("building the {what}"))?;
    sc.run_all()
}

/// Learns on a learning scenario from scratch, asking `stop` between iterations; the rows
/// and the learned (final) gains.
pub fn learn(
    cfg: &ScenarioConfig,
    dir: &Path,
    stop: Stop,
) -> Result<(Vec<LearnRow>, FeedbackGains)> {
    let sc = cfg.build(dir).context("building the learning scenario")?;
    finish_learning(Learner::new(sc).context("setting up the learning")?, stop)
}

/// Every plant seed a learning run of `cfg` uses: its plant seed, and with `vary_seed` the
/// seed of every iteration.
pub(crate) fn learning_seeds(cfg: &ScenarioConfig) -> BTreeSet<u64> {
    let mut out = BTreeSet::from([cfg.plant.seed]);
    if let Some(l) = &cfg.learning {
        if l.vary_seed {
            out.extend(
                (0..l.iterations as usize)
                    .map(|i| crate::util::seeds::sample_seed(cfg.plant.seed, i)),
            );
        }
    }
    out
}

/// The plant seeds of the first `n` held-out plants.
pub(crate) fn held_out_seeds(sweep: &SweepConfig, n: usize) -> Vec<u64> {
    (0..n).map(|i| held_out_seed(sweep, i)).collect()
}

/// Fails when a held-out plant seed is also a learning seed.
pub(crate) fn check_disjoint(held_out: &[u64], learning: &BTreeSet<u64>) -> Result<()> {
    match held_out.iter().position(|s| learning.contains(s)) {
        Some(i) => Err(Error::Config(format!(
            "held-out plant {} has seed {}, which a learning run also uses; choose another [sweep] seed",
            i + 1,
            held_out[i]
        ))),
        None => Ok(()),
    }
}

/// The nominal gains of the learning scenario's learned controller.
pub(super) fn nominal_gains(learn: &ScenarioConfig) -> Result<FeedbackGains> {
    let name = learn.learning.as_ref().map(|l| l.controller.as_str());
    learn
        .controllers
        .iter()
        .find_map(|c| match c {
            ControllerConfig::Pdr {
                name: n, kp, kd, ..
            } if Some(n.as_str()) == name => Some(FeedbackGains {
                kp: kp.clone(),
                kd: kd.clone(),
            }),
            _ => None,
        })
        .ok_or_else(|| {
            Error::Config("the learning scenario names no PDR controller to learn".into())
        })
}

/// The learning cost Q = integral of e^T C1 e + e_dot^T C2 e_dot (paper Eq. 23) of one run.
struct Cost {
    c1: Vec<f64>,
    c2: Vec<f64>,
    dt: f64,
    q: f64,
}

impl Observer for Cost {
    fn record(&mut self, r: &StepRecord) {
        for j in 0..r.q.len() {
            let (e, ed) = (r.q[j] - r.q_ref[j], r.qd[j] - r.qd_ref[j]);
            self.q += (self.c1[j] * e * e + self.c2[j] * ed * ed) * self.dt;
        }
    }

    fn wants_lyapunov(&self) -> bool {
        false
    }
}

/// The learning cost of one run of the learning scenario's learned controller with `gains`
/// (`None`: the run diverged).
pub(super) fn learning_cost(
    cfg: &ScenarioConfig,
    dir: &Path,
    gains: &FeedbackGains,
) -> Result<Option<f64>> {
    let l = cfg
        .learning
        .as_ref()
        .ok_or_else(|| Error::Config("the learning scenario has no [learning]".into()))?;
    let mut c = cfg.clone();
    for k in c.controllers.iter_mut() {
        if let ControllerConfig::Pdr { name, kp, kd, .. } = k {
            if *name == l.controller {
                (*kp, *kd) = (gains.kp.clone(), gains.kd.clone());
            }
        }
    }
    let mut sc = c.build(dir).context("building the learning scenario")?;
    let k = sc
        .controller_index(&l.controller)
        .ok_or_else(|| Error::Config(format!("no controller '{}'", l.controller)))?;
    let mut obs = Cost {
        c1: l.c1.clone(),
        c2: l.c2.clone(),
        dt: sc.plant.control_period(),
        q: 0.0,
    };
    let out = sc.simulate(k, &mut obs)?;
    Ok(out.diverged.is_none().then_some(obs.q))
}
