//! Iteration-by-iteration gain learning on a scenario (the paper's PDRF): each iteration
//! resets the plant, tracks the reference for the scenario's duration (t_f) with the gains
//! held, and feeds the cost to the extremum seeker.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::learning::Parametrization;
use crate::control::FeedbackGains;
use crate::error::{Error, Result};
use crate::fsguard::MAX_ITERATIONS;
use crate::plant::Plant;
use crate::run::{simulate, Observer, StepRecord};
use crate::scenario::Scenario;
use crate::scenario::{combined_print, describe_change, input_prints, InputPrint};
use crate::tune::{EsState, ExtremumSeeking, Scheme, SpsaConfig, TunerReport};
use crate::validate::{show, Kind, Sign};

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
    /// Fingerprint of the scenario's settings and of the content of every file it reads
    /// ([`crate::scenario::input_prints`]); resuming after any of them changed is refused.
    pub fingerprint: String,
    pub state: EsState,
    pub rows: Vec<LearnRow>,
    /// The parts of the fingerprint, to say which input changed.
    #[serde(default)]
    pub inputs: Vec<InputPrint>,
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
    inputs: Vec<InputPrint>,
    /// The starting gains, flat.
    nominal: Vec<f64>,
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
            // Joints count from 1, as everywhere else.
            crate::validate::vector(k, v, Some(n), Sign::NonNegative, Kind::Config)?;
        }
        if cfg.iterations == 0 {
            return Err(Error::Config(
                "learning.iterations = 0: must be at least 1".into(),
            ));
        }
        if cfg.iterations > MAX_ITERATIONS {
            return Err(Error::Config(format!(
                "learning.iterations = {}: at most {MAX_ITERATIONS}",
                cfg.iterations
            )));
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
        let es = ExtremumSeeking::new(es_cfg, nominal.clone(), &names)?;
        let inputs = input_prints(&sc.config, &sc.dir)?;
        let fingerprint = combined_print(&inputs);
        Ok(Learner {
            sc,
            cfg,
            ctrl,
            es,
            rows: Vec::new(),
            fingerprint,
            inputs,
            nominal,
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
            inputs: self.inputs.clone(),
        }
    }

    /// Continues from a checkpoint of the same scenario, with the same inputs, after
    /// checking every field of it ([`Self::check_checkpoint`]).
    pub fn restore(&mut self, cp: Checkpoint) -> Result<()> {
        if cp.fingerprint != self.fingerprint {
            return Err(Error::Config(format!(
                "the checkpoint does not match the scenario: {} (pass --force to start over)",
                describe_change(&cp.inputs, &self.inputs)
            )));
        }
        self.check_checkpoint(&cp)?;
        self.es.restore(cp.state)?;
        self.rows = cp.rows;
        Ok(())
    }

    /// The range of theta of gain `i`: the tuner keeps the estimate inside the gain bounds.
    fn theta_range(&self, i: usize) -> (f64, f64) {
        let es = &self.cfg.es;
        match es.parametrization {
            Parametrization::Additive => (es.min[i] - self.nominal[i], es.max[i] - self.nominal[i]),
            Parametrization::Log => (
                (es.min[i] / self.nominal[i]).ln(),
                (es.max[i] / self.nominal[i]).ln(),
            ),
        }
    }

    /// Checks a checkpoint as strictly as a scenario: the iteration count within its cap
    /// and equal to the rows; theta, the best gains and every row's gains of the tuned size
    /// and inside their bounds; the costs non-negative and consistent with the rows.
    pub fn check_checkpoint(&self, cp: &Checkpoint) -> Result<()> {
        let st = &cp.state;
        let n = self.nominal.len();
        let bad = |m: String| Err(Error::Config(format!("the checkpoint's {m}")));
        if st.iteration > MAX_ITERATIONS {
            return bad(format!(
                "state.iteration = {}: at most {MAX_ITERATIONS}",
                st.iteration
            ));
        }
        if cp.rows.len() as u64 != st.iteration {
            return bad(format!(
                "state.iteration = {} but it holds {} rows",
                st.iteration,
                cp.rows.len()
            ));
        }
        let lo_hi: Vec<(f64, f64)> = (0..n).map(|i| self.theta_range(i)).collect();
        let gain_bounds: Vec<(f64, f64)> = (0..n)
            .map(|i| (self.cfg.es.min[i], self.cfg.es.max[i]))
            .collect();
        check_within("state.theta", &st.theta, &lo_hi).or_else(bad)?;
        if let Some(g) = &st.best_gains {
            check_within("state.best_gains", g, &gain_bounds).or_else(bad)?;
        }
        for (k, v) in [
            ("state.mean", st.mean),
            ("state.first_cost", st.first_cost),
            ("state.best_cost", st.best_cost),
        ] {
            if let Some(v) = v {
                let ok = v.is_finite() && (k == "state.mean" || v >= 0.0);
                if !ok {
                    return bad(format!(
                        "{k} = {}: must be a finite number{}",
                        show(v),
                        if k == "state.mean" { "" } else { " >= 0" }
                    ));
                }
            }
        }
        if st.best_cost.is_some() != st.best_gains.is_some() {
            return bad(
                "state.best_cost and state.best_gains: one is set without the other".into(),
            );
        }
        for (k, r) in cp.rows.iter().enumerate() {
            check_row(k, r, &gain_bounds, &lo_hi).or_else(bad)?;
        }
        self.check_consistency(cp).or_else(bad)
    }

    /// The state must be what the rows lead to: theta the last row's, the first cost the
    /// first finite one, the best cost the lowest of the healthy iterations.
    fn check_consistency(&self, cp: &Checkpoint) -> std::result::Result<(), String> {
        let st = &cp.state;
        if let Some(last) = cp.rows.last() {
            if last
                .theta
                .iter()
                .zip(&st.theta)
                .any(|(a, b)| a.to_bits() != b.to_bits())
            {
                return Err("state.theta differs from the last row's theta".into());
            }
        }
        let first = cp.rows.iter().map(|r| r.cost).find(|c| c.is_finite());
        if first != st.first_cost {
            return Err("state.first_cost differs from the first finite cost of the rows".into());
        }
        // The best cost is the cheapest healthy iteration's. (A healthy iteration whose
        // cost was not finite is recorded with the penalty, which is never the best.)
        let healthy: Vec<f64> = cp
            .rows
            .iter()
            .filter(|r| !r.diverged)
            .map(|r| r.cost)
            .collect();
        let consistent = match st.best_cost {
            Some(b) => healthy.contains(&b) && healthy.iter().all(|c| b <= *c),
            None => first.is_none(),
        };
        if !consistent {
            return Err("state.best_cost is not the lowest cost of the rows".into());
        }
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

/// Checks a vector of the tuned size whose entries lie within their bounds.
fn check_within(key: &str, v: &[f64], bounds: &[(f64, f64)]) -> std::result::Result<(), String> {
    if v.len() != bounds.len() {
        return Err(format!(
            "{key} has {} entries but {} gains are tuned",
            v.len(),
            bounds.len()
        ));
    }
    // Room for rounding at the bounds.
    let slack = |x: f64| 1e-9 * x.abs().max(1.0);
    for (i, (x, (lo, hi))) in v.iter().zip(bounds).enumerate() {
        if !(x.is_finite() && *x >= lo - slack(*lo) && *x <= hi + slack(*hi)) {
            return Err(format!(
                "{key}, entry {} = {}: must be a finite number in [{}, {}]",
                i + 1,
                show(*x),
                show(*lo),
                show(*hi)
            ));
        }
    }
    Ok(())
}

/// Checks row `k` of a checkpoint.
fn check_row(
    k: usize,
    r: &LearnRow,
    gains: &[(f64, f64)],
    theta: &[(f64, f64)],
) -> std::result::Result<(), String> {
    let key = format!("rows[{k}]");
    if r.iteration != k as u64 + 1 {
        return Err(format!(
            "{key}.iteration = {}: must be {}",
            r.iteration,
            k + 1
        ));
    }
    // Infinite when no finite cost existed yet to scale a penalty by.
    if r.cost.is_nan() || r.cost < 0.0 {
        return Err(format!(
            "{key}.cost = {}: must be a number >= 0",
            show(r.cost)
        ));
    }
    if r.highpass.is_infinite() || r.signal.is_infinite() {
        return Err(format!("{key}: the tuner's signals must not be infinite"));
    }
    check_within(&format!("{key}.gains"), &r.gains, gains)?;
    check_within(&format!("{key}.theta"), &r.theta, theta)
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

/// Reads a checkpoint (a regular file of at most [`crate::fsguard::MAX_STATE_BYTES`]); its
/// fields are checked against the learner by [`Learner::restore`].
pub fn read_checkpoint(path: &Path) -> Result<Checkpoint> {
    let text =
        crate::fsguard::read_input_text(path, "checkpoint", crate::fsguard::MAX_STATE_BYTES)?;
    parse_checkpoint(path, &text)
}

/// Parses the text of a checkpoint; `path` names it in messages.
pub fn parse_checkpoint(path: &Path, text: &str) -> Result<Checkpoint> {
    serde_json::from_str(text).map_err(|e| {
        Error::Config(format!(
            "{}: not a checkpoint: {}",
            path.display(),
            crate::fsguard::clip(&e.to_string(), 200)
        ))
    })
}
