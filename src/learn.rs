//! Iteration-by-iteration gain learning on a scenario (the paper's PDRF): each iteration
//! resets the plant, tracks the reference for the scenario's duration (t_f) with the gains
//! held, and feeds the cost to the extremum seeker.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::control::FeedbackGains;
use crate::error::{Error, Result};
use crate::plant::Plant;
use crate::run::{simulate, Observer, StepRecord};
use crate::scenario::Scenario;
use crate::tune::{EsState, ExtremumSeeking, Scheme, SpsaConfig, TunerReport};

pub use crate::config::learning::{GainsFile, LearningConfig};

/// Accumulates the iteration cost; keeps nothing per step.
pub struct CostObserver {
    c1: Vec<f64>,
    c2: Vec<f64>,
    dt: f64,
    pub q: f64,
}

impl Observer for CostObserver {
    fn record(&mut self, r: &StepRecord) {
        let mut acc = 0.0;
        for j in 0..r.q.len() {
            let e = r.q[j] - r.q_ref[j];
            let ed = r.qd[j] - r.qd_ref[j];
            acc += self.c1[j] * e * e + self.c2[j] * ed * ed;
        }
        self.q += acc * self.dt;
    }

    fn wants_lyapunov(&self) -> bool {
        false
    }
}

/// JSON has no infinities or NaN; a checkpoint must carry them exactly (an iteration that
/// diverged before any finite cost scores infinity). Non-finite values travel as strings.
mod any_f64 {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_str(&v.to_string())
        }
    }

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Repr {
        Num(f64),
        Text(String),
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        match Repr::deserialize(d)? {
            Repr::Num(v) => Ok(v),
            Repr::Text(t) => t.parse().map_err(serde::de::Error::custom),
        }
    }
}

/// One row of `learning.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnRow {
    pub iteration: u64,
    /// Cost of the iteration (the penalty when it diverged; infinite when it diverged before
    /// any iteration had a finite cost).
    #[serde(with = "any_f64")]
    pub cost: f64,
    pub diverged: bool,
    /// Gains used in the iteration (estimate plus dither), flat kp1, kd1, kp2, kd2, ...
    pub gains: Vec<f64>,
    /// ES internals after the update: the cost signal, its high-passed value, theta.
    #[serde(with = "any_f64")]
    pub signal: f64,
    #[serde(with = "any_f64")]
    pub highpass: f64,
    pub theta: Vec<f64>,
}

/// Everything needed to continue a learning run exactly where it stopped.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checkpoint {
    /// Fingerprint of the resolved scenario; resuming another scenario is refused.
    pub fingerprint: String,
    pub state: EsState,
    pub rows: Vec<LearnRow>,
}

/// `learning.json`: how the tuner was set up (scheme, automatic frequencies and their
/// separation, SPSA's sequences) and where the learning stands.
#[derive(Debug, Clone, Serialize)]
pub struct LearningReport {
    pub scenario: String,
    pub iterations: u64,
    pub first_cost: Option<f64>,
    pub last_cost: Option<f64>,
    pub best_cost: Option<f64>,
    pub tuner: TunerReport,
}

/// A learning run in progress.
pub struct Learner {
    sc: Scenario,
    cfg: LearningConfig,
    ctrl: usize,
    es: ExtremumSeeking,
    rows: Vec<LearnRow>,
    fingerprint: String,
}

impl Learner {
    /// Builds the learner from a scenario with a `[learning]` table.
    pub fn new(sc: Scenario) -> Result<Self> {
        let cfg = sc
            .config
            .learning
            .clone()
            .ok_or_else(|| Error::Config("the scenario has no [learning] table".into()))?;
        let n = sc.plant.dof();
        let ctrl = sc
            .controllers
            .iter()
            .position(|(name, _)| name == &cfg.controller)
            .ok_or_else(|| {
                Error::Config(format!(
                    "learning.controller = '{}': no controller of that name in the scenario",
                    cfg.controller
                ))
            })?;
        if !matches!(
            sc.config.controllers[ctrl],
            crate::control::ControllerConfig::Pdr { .. }
        ) {
            return Err(Error::Config(format!(
                "learning.controller = '{}': gains are learned for a controller of type \"pdr\"",
                cfg.controller
            )));
        }
        for (k, v) in [("learning.c1", &cfg.c1), ("learning.c2", &cfg.c2)] {
            if v.len() != n {
                return Err(Error::Config(format!(
                    "{k} has {} entries but the arm has {n} joints",
                    v.len()
                )));
            }
            if let Some(i) = v.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(Error::Config(format!(
                    "{k}[{i}] = {}: must be a finite number >= 0",
                    v[i]
                )));
            }
        }
        if cfg.iterations == 0 {
            return Err(Error::Config(
                "learning.iterations = 0: must be at least 1".into(),
            ));
        }
        let nominal = sc.controllers[ctrl].1.gains().to_flat();
        let names: Vec<String> = (1..=n)
            .flat_map(|j| [format!("kp{j}"), format!("kd{j}")])
            .collect();
        let mut es_cfg = cfg.es.clone();
        if es_cfg.scheme == Scheme::Spsa {
            // The scenario's defaults: A a tenth of the gradient estimates, the plant's seed.
            let sp = es_cfg.spsa.get_or_insert_with(SpsaConfig::default);
            sp.stability.get_or_insert(cfg.iterations as f64 / 20.0);
            sp.seed.get_or_insert(sc.config.plant.seed);
        }
        let es = ExtremumSeeking::new(es_cfg, nominal, &names)?;
        let fingerprint = sc.config.fingerprint();
        Ok(Learner {
            sc,
            cfg,
            ctrl,
            es,
            rows: Vec::new(),
            fingerprint,
        })
    }

    pub fn scenario(&self) -> &Scenario {
        &self.sc
    }

    pub fn config(&self) -> &LearningConfig {
        &self.cfg
    }

    pub fn tuner(&self) -> &ExtremumSeeking {
        &self.es
    }

    /// Iterations done.
    pub fn done(&self) -> u64 {
        self.es.state().iteration
    }

    pub fn rows(&self) -> &[LearnRow] {
        &self.rows
    }

    /// Runs the closed loop once with `gains` and returns its cost, `None` if it diverged.
    pub fn evaluate(&mut self, gains: &FeedbackGains) -> Result<Option<f64>> {
        let (_, ctrl) = &mut self.sc.controllers[self.ctrl];
        ctrl.set_gains(gains.clone())?;
        let mut obs = CostObserver {
            c1: self.cfg.c1.clone(),
            c2: self.cfg.c2.clone(),
            dt: self.sc.plant.control_period(),
            q: 0.0,
        };
        let out = simulate(
            &mut self.sc.plant,
            ctrl.as_mut(),
            self.sc.reference.as_ref(),
            &self.sc.options,
            &mut obs,
        )?;
        Ok(if out.diverged.is_some() {
            None
        } else {
            Some(obs.q)
        })
    }

    /// One learning iteration.
    pub fn step(&mut self) -> Result<&LearnRow> {
        if self.cfg.vary_seed {
            let seed = crate::seeds::sample_seed(
                self.sc.config.plant.seed,
                self.es.state().iteration as usize,
            );
            self.sc.plant.reseed(seed);
        }
        let gains = self.es.probe();
        let cost = self.evaluate(&FeedbackGains::from_flat(&gains))?;
        let it = self.es.state().iteration;
        let s = self.es.update(cost);
        self.rows.push(LearnRow {
            iteration: it + 1,
            cost: s.cost,
            diverged: cost.is_none(),
            gains,
            signal: s.signal,
            highpass: s.highpass,
            theta: self.es.state().theta.clone(),
        });
        Ok(self.rows.last().expect("just pushed"))
    }

    pub fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            fingerprint: self.fingerprint.clone(),
            state: self.es.state().clone(),
            rows: self.rows.clone(),
        }
    }

    /// Continues from a checkpoint of the same scenario.
    pub fn restore(&mut self, cp: Checkpoint) -> Result<()> {
        if cp.fingerprint != self.fingerprint {
            return Err(Error::Config(
                "the checkpoint was written for a different scenario (or different settings)"
                    .into(),
            ));
        }
        if cp.rows.len() as u64 != cp.state.iteration {
            return Err(Error::Config(
                "the checkpoint is inconsistent (rows vs iterations)".into(),
            ));
        }
        self.es.restore(cp.state)?;
        self.rows = cp.rows;
        Ok(())
    }

    /// The gains file for what has been learned so far.
    pub fn gains_file(&self) -> GainsFile {
        let st = self.es.state();
        let best = st.best_gains.clone().unwrap_or_else(|| self.es.estimate());
        GainsFile {
            joints: self.sc.nominal.joint_names(),
            scenario: self.sc.config.name.clone(),
            iterations: st.iteration,
            first_cost: st.first_cost.unwrap_or(f64::NAN),
            last_cost: self.rows.last().map(|r| r.cost).unwrap_or(f64::NAN),
            final_gains: FeedbackGains::from_flat(&self.es.estimate()),
            best: FeedbackGains::from_flat(&best),
            best_cost: st.best_cost.unwrap_or(f64::NAN),
        }
    }

    /// `learning.json`.
    pub fn report(&self) -> LearningReport {
        let st = self.es.state();
        LearningReport {
            scenario: self.sc.config.name.clone(),
            iterations: st.iteration,
            first_cost: st.first_cost,
            last_cost: self.rows.last().map(|r| r.cost).filter(|c| c.is_finite()),
            best_cost: st.best_cost,
            tuner: self.es.report(),
        }
    }

    /// `learning.csv`.
    pub fn csv(&self) -> String {
        let n = self.sc.plant.dof();
        let mut cols = vec!["iteration".to_string(), "cost".into(), "diverged".into()];
        for j in 1..=n {
            cols.push(format!("kp{j}"));
            cols.push(format!("kd{j}"));
        }
        cols.push("es_signal".into());
        cols.push("es_highpass".into());
        for j in 1..=n {
            cols.push(format!("theta_kp{j}"));
            cols.push(format!("theta_kd{j}"));
        }
        let mut out = cols.join(",") + "\n";
        for r in &self.rows {
            let mut row = vec![
                r.iteration.to_string(),
                r.cost.to_string(),
                (r.diverged as u8).to_string(),
            ];
            row.extend(r.gains.iter().map(|v| v.to_string()));
            row.push(r.signal.to_string());
            row.push(r.highpass.to_string());
            row.extend(r.theta.iter().map(|v| v.to_string()));
            out.push_str(&row.join(","));
            out.push('\n');
        }
        out
    }
}

/// Where `learn --out DIR` keeps its checkpoint: `DIR.checkpoint.json`, beside the folder.
pub fn checkpoint_path(out: &Path) -> PathBuf {
    // `file_name` ignores a trailing slash: `res/` keeps its checkpoint beside it too.
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    out.with_file_name(format!("{name}.checkpoint.json"))
}

/// Writes a checkpoint atomically.
pub fn write_checkpoint(path: &Path, cp: &Checkpoint) -> Result<()> {
    let text = serde_json::to_string(cp).map_err(|e| Error::Config(e.to_string()))?;
    crate::output::write_atomic(path, text.as_bytes())
}

/// Reads a checkpoint.
pub fn read_checkpoint(path: &Path) -> Result<Checkpoint> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_str(&text)
        .map_err(|e| Error::Config(format!("{}: not a checkpoint: {e}", path.display())))
}
