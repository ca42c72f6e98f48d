//! Checkpoints: the rows and state a learning run continues from, checked as strictly as
//! a scenario, and their files.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::learning::{Parametrization, Risk};
use crate::scenario::{describe_change, InputPrint};
use crate::tune::{EsState, LearnScheme};
use crate::util::error::{Error, Result};
use crate::util::fsguard::MAX_ITERATIONS;
use crate::util::validate::show;

use super::Learner;
use crate::util::opt::Opt;

/// JSON has no infinities or NaN; a checkpoint must carry them exactly (an iteration that
/// diverged before any finite cost scores infinity). Non-finite values travel as strings.
mod any_f64 {
    use serde::{Deserialize, Deserializer, Serializer};

    pub(crate) fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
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

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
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
    /// The tuner's gradient estimate of this update, one per gain (empty in checkpoints
    /// written before it was recorded).
    #[serde(default)]
    pub gradient: Vec<f64>,
    /// Tracking cost Q and effort (integral of tau^2) of the iteration, means over the
    /// plants; `None` when it diverged.
    #[serde(default)]
    pub tracking: Option<f64>,
    #[serde(default)]
    pub effort: Option<f64>,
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
    /// The scheme that wrote it (absent in checkpoints written before it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scheme: Option<LearnScheme>,
    /// The parts of the fingerprint, to say which input changed.
    #[serde(default)]
    pub inputs: Vec<InputPrint>,
    /// The cost's settings, to say which of them changed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settings: Option<CostSettings>,
}

/// What defines the cost a checkpoint was learning: the price of effort, the plants and
/// how they combine.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CostSettings {
    pub effort_weight: f64,
    pub plants: u64,
    pub risk: Risk,
}

impl Learner {
    pub fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            fingerprint: self.fingerprint.clone(),
            state: self.es.state().clone(),
            rows: self.rows.clone(),
            inputs: self.inputs.clone(),
            settings: Some(self.cost_settings()),
            scheme: Some(self.scheme),
        }
    }

    /// Continues from a checkpoint of the same scenario, with the same inputs, after
    /// checking every field of it ([`Self::check_checkpoint`]).
    pub fn restore(&mut self, cp: Checkpoint) -> Result<()> {
        let theirs = cp
            .scheme
            .or_else(|| cp.state.search.as_ref().map(|s| s.scheme()));
        if let Some(t) = theirs.filter(|t| *t != self.scheme) {
            return Err(Error::Config(format!(
                "the checkpoint was written by scheme = \"{}\", and the scenario now uses \"{}\": another tuner's state cannot be continued (pass {opt_force} to start over)",
                t.name(),
                self.scheme.name(),
                opt_force = Opt::Force
            )));
        }
        if let Some(old) = &cp.settings {
            let now = self.cost_settings();
            let change = |k: &str, a: String, b: String| {
                Err(Error::Config(format!(
                    "the checkpoint was learned with learning.{k} = {a}, the scenario now has {b}: its costs are of another objective (pass {opt_force} to start over)",
                    opt_force = Opt::Force
                )))
            };
            if old.effort_weight.to_bits() != now.effort_weight.to_bits() {
                return change(
                    "effort_weight",
                    old.effort_weight.to_string(),
                    now.effort_weight.to_string(),
                );
            }
            if old.plants != now.plants {
                return change("plants", old.plants.to_string(), now.plants.to_string());
            }
            if old.risk != now.risk {
                return change("risk", format!("{:?}", old.risk), format!("{:?}", now.risk));
            }
        }
        if cp.fingerprint != self.fingerprint {
            return Err(Error::Config(format!(
                "the checkpoint does not match the scenario: {} (pass {opt_force} to start over)",
                describe_change(&cp.inputs, &self.inputs),
                opt_force = Opt::Force
            )));
        }
        self.check_checkpoint(&cp)?;
        self.es.restore(cp.state)?;
        self.rows = cp.rows;
        Ok(())
    }

    /// The range of theta of gain `i`: the tuner keeps the estimate inside the gain bounds.
    fn theta_range(&self, i: usize) -> (f64, f64) {
        let additive = matches!(self.scheme, LearnScheme::Es | LearnScheme::Spsa)
            && self.cfg.es.parametrization == Parametrization::Additive;
        if additive {
            (self.lo[i] - self.nominal[i], self.hi[i] - self.nominal[i])
        } else {
            (
                (self.lo[i] / self.nominal[i]).ln(),
                (self.hi[i] / self.nominal[i]).ln(),
            )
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
        let gain_bounds: Vec<(f64, f64)> = (0..n).map(|i| (self.lo[i], self.hi[i])).collect();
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
    check_within(&format!("{key}.theta"), &r.theta, theta)?;
    if !(r.gradient.is_empty() || r.gradient.len() == gains.len())
        || r.gradient.iter().any(|g| !g.is_finite())
    {
        return Err(format!(
            "{key}.gradient: must hold {} finite numbers (or none, in older checkpoints)",
            gains.len()
        ));
    }
    for (k, v) in [("tracking", r.tracking), ("effort", r.effort)] {
        if v.is_some_and(|x| !(x.is_finite() && x >= 0.0)) {
            return Err(format!("{key}.{k}: must be a finite number >= 0"));
        }
    }
    Ok(())
}

/// Where `learn --out DIR` keeps its checkpoint: `DIR.checkpoint.json`, beside the folder.
pub(crate) fn checkpoint_path(out: &Path) -> PathBuf {
    // `file_name` ignores a trailing slash: `res/` keeps its checkpoint beside it too.
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    out.with_file_name(format!("{name}.checkpoint.json"))
}

/// Writes a checkpoint atomically, sealed with an integrity hash over its content
/// ([`crate::util::fsguard::seal`]).
pub fn write_checkpoint(path: &Path, cp: &Checkpoint) -> Result<()> {
    let v = serde_json::to_value(cp).map_err(|e| Error::Config(e.to_string()))?;
    crate::util::output::write_atomic(path, crate::util::fsguard::seal(v).as_bytes())
}

/// Reads a checkpoint (a regular file of at most [`crate::util::fsguard::MAX_STATE_BYTES`]): one
/// edited since the tool wrote it, or without an integrity hash, is refused; its fields are
/// then checked against the learner by [`Learner::restore`].
pub fn read_checkpoint(path: &Path) -> Result<Checkpoint> {
    let text = crate::util::fsguard::read_input_text(
        path,
        "checkpoint",
        crate::util::fsguard::MAX_STATE_BYTES,
    )?;
    let v =
        crate::util::fsguard::unseal(path, &text, "learning checkpoint").map_err(Error::Config)?;
    parse_checkpoint(path, &v.to_string())
}

/// Parses the text of a checkpoint; `path` names it in messages.
pub fn parse_checkpoint(path: &Path, text: &str) -> Result<Checkpoint> {
    serde_json::from_str(text).map_err(|e| {
        Error::Config(format!(
            "{}: not a checkpoint: {}",
            path.display(),
            crate::util::fsguard::clip(&e.to_string(), 200)
        ))
    })
}
