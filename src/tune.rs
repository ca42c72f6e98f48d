//! Gain learning by multi-parametric extremum seeking (paper Eqs. 23-29; docs/learning.md), in
//! the discrete-time form of Choi, Krstic, Ariyur and Lee (2002).
//!
//! Iteration I: the plant is reset, the reference is tracked for t_f with the gains held, and
//! the cost `Q_I = integral of e^T C1 e + e_dot^T C2 e_dot dt` is measured. Each gain i has
//! its own sinusoidal dither of amplitude `a_i` and frequency `w_i` [rad/iteration]:
//!
//! - gains: additive `k_i = k0_i + theta_i + a_i cos(w_i I)` (the paper's form, Eq. 27-28 with
//!   `eta_i = x_i + m_i sin(w_i t + pi/2)`), or log `k_i = k0_i exp(theta_i + a_i cos(w_i I))`;
//! - cost signal `J = Q` (`raw`, the paper's), `Q / Q_1` (`normalized`) or `ln Q` (`log`);
//! - washout (optional): `J_hp = J - m`, `m <- m + h (J - m)` removes the cost's mean;
//! - demodulation and integration: `theta_i <- theta_i - gamma_i (2 / a_i) J_hp cos(w_i I)`,
//!   which on average is gradient descent `theta' = -gamma dJ/dtheta` (the paper's
//!   `sin(wt - pi/2) sin(wt + pi/2) = -cos^2(wt)`).
//!
//! The adaptation gain `gamma` is separate from the dither amplitude: with the paper's
//! coupling (`gamma ~ m^2 / 2`) the reported move from 10 to 1200 is out of reach. An iteration
//! that diverges scores `divergence_penalty * Q_1`; learning carries on. Gains are kept
//! within bounds by clamping `theta` (anti-windup).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

pub use crate::config::learning::{CostSignal, EsConfig, Parametrization};

/// Folds a frequency [rad/iteration] into [0, pi], where a sampled sinusoid lives.
pub fn fold(w: f64) -> f64 {
    let x = w.rem_euclid(std::f64::consts::TAU);
    if x > std::f64::consts::PI {
        std::f64::consts::TAU - x
    } else {
        x
    }
}

/// Checks a dither set: distinct, away from 0 and pi, and free of `w_i + w_j = w_k`,
/// `w_i - w_j = w_k` and `2 w_i = w_j` (all after aliasing). Names the colliding channels.
pub fn check_dither_set(w: &[f64], names: &[String], min_sep: f64) -> Result<()> {
    let bad = |msg: String| Err(Error::Config(format!("learning.es.frequencies: {msg}")));
    let pi = std::f64::consts::PI;
    for (i, &x) in w.iter().enumerate() {
        if !x.is_finite() {
            return bad(format!("{} has a non-finite frequency", names[i]));
        }
        if x < min_sep || x > pi - min_sep {
            return bad(format!(
                "{} runs at {x:.4} rad/iteration, aliased near {} (allowed: {min_sep} to pi - {min_sep}); \
                 its dither would drift instead of estimating a gradient",
                names[i],
                if x < min_sep { "0" } else { "pi" }
            ));
        }
    }
    let n = w.len();
    for i in 0..n {
        for j in 0..n {
            if i != j && j > i && (w[i] - w[j]).abs() < min_sep {
                return bad(format!(
                    "{} and {} have (nearly) equal frequencies {:.4}",
                    names[i], names[j], w[i]
                ));
            }
            if i != j && (fold(2.0 * w[i]) - w[j]).abs() < min_sep {
                return bad(format!(
                    "2 w({}) = {:.4} collides with w({}) = {:.4}",
                    names[i],
                    fold(2.0 * w[i]),
                    names[j],
                    w[j]
                ));
            }
            for k in 0..n {
                if i < j && k != i && k != j {
                    for (op, v) in [("+", fold(w[i] + w[j])), ("-", fold(w[i] - w[j]))] {
                        if (v - w[k]).abs() < min_sep {
                            return bad(format!(
                                "w({}) {op} w({}) = {v:.4} collides with w({}) = {:.4}",
                                names[i], names[j], names[k], w[k]
                            ));
                        }
                    }
                }
            }
        }
    }
    Ok(())
}

/// The learning state (what a checkpoint holds).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EsState {
    /// Iterations done.
    pub iteration: u64,
    pub theta: Vec<f64>,
    /// Washout filter state (the running mean of J).
    pub mean: Option<f64>,
    /// First iteration's cost Q_1.
    pub first_cost: Option<f64>,
    pub best_cost: Option<f64>,
    pub best_gains: Option<Vec<f64>>,
}

/// What one update did.
#[derive(Debug, Clone)]
pub struct EsStep {
    pub cost: f64,
    pub signal: f64,
    pub highpass: f64,
    pub gradient: Vec<f64>,
}

/// Multi-parametric extremum seeking over a flat gain vector.
#[derive(Debug, Clone)]
pub struct ExtremumSeeking {
    cfg: EsConfig,
    nominal: Vec<f64>,
    w: Vec<f64>,
    gamma: Vec<f64>,
    max_step: Vec<f64>,
    state: EsState,
}

fn check_vec(key: &str, v: &[f64], n: usize, positive: bool) -> Result<()> {
    if v.len() != n {
        return Err(Error::Config(format!(
            "{key} has {} entries but {n} gains are tuned",
            v.len()
        )));
    }
    if let Some(i) = v
        .iter()
        .position(|x| !x.is_finite() || (positive && *x <= 0.0))
    {
        let need = if positive { " > 0" } else { "" };
        return Err(Error::Config(format!(
            "{key}[{i}] = {}: must be a finite number{need}",
            v[i]
        )));
    }
    Ok(())
}

impl ExtremumSeeking {
    /// `nominal` are the starting gains; `names` name them in messages.
    pub fn new(cfg: EsConfig, nominal: Vec<f64>, names: &[String]) -> Result<Self> {
        let n = nominal.len();
        let k = "learning.es";
        check_vec(&format!("{k}.amplitudes"), &cfg.amplitudes, n, true)?;
        check_vec(&format!("{k}.frequencies"), &cfg.frequencies, n, true)?;
        check_vec(&format!("{k}.min"), &cfg.min, n, true)?;
        check_vec(&format!("{k}.max"), &cfg.max, n, true)?;
        let gamma = match cfg.adaptation_gain.len() {
            1 => vec![cfg.adaptation_gain[0]; n],
            _ => cfg.adaptation_gain.clone(),
        };
        check_vec(&format!("{k}.adaptation_gain"), &gamma, n, true)?;
        let max_step = cfg
            .max_step
            .clone()
            .unwrap_or_else(|| cfg.amplitudes.clone());
        check_vec(&format!("{k}.max_step"), &max_step, n, true)?;
        for i in 0..n {
            if !(cfg.min[i] <= nominal[i] && nominal[i] <= cfg.max[i]) {
                return Err(Error::Config(format!(
                    "{k}: the nominal gain {} = {} lies outside [min, max] = [{}, {}]",
                    names[i], nominal[i], cfg.min[i], cfg.max[i]
                )));
            }
        }
        if let Some(h) = cfg.washout {
            if !(h > 0.0 && h <= 1.0) {
                return Err(Error::Config(format!(
                    "{k}.washout = {h}: must be in (0, 1]"
                )));
            }
        }
        if !(cfg.divergence_penalty.is_finite() && cfg.divergence_penalty >= 1.0) {
            return Err(Error::Config(format!(
                "{k}.divergence_penalty = {}: must be a finite number >= 1",
                cfg.divergence_penalty
            )));
        }
        let w: Vec<f64> = match cfg.seconds_per_iteration {
            Some(dt) => {
                if !(dt.is_finite() && dt > 0.0) {
                    return Err(Error::Config(format!(
                        "{k}.seconds_per_iteration = {dt}: must be > 0"
                    )));
                }
                cfg.frequencies.iter().map(|w| fold(w * dt)).collect()
            }
            None => cfg.frequencies.clone(),
        };
        let sep = cfg.min_separation;
        if !(sep.is_finite() && sep > 0.0 && sep <= std::f64::consts::FRAC_PI_4) {
            return Err(Error::Config(format!(
                "{k}.min_separation = {sep}: must be in (0, pi/4]"
            )));
        }
        check_dither_set(&w, names, sep)?;
        Ok(ExtremumSeeking {
            state: EsState {
                iteration: 0,
                theta: vec![0.0; n],
                mean: None,
                first_cost: None,
                best_cost: None,
                best_gains: None,
            },
            cfg,
            nominal,
            w,
            gamma,
            max_step,
        })
    }

    /// Per-iteration dither frequencies [rad/iteration].
    pub fn frequencies(&self) -> &[f64] {
        &self.w
    }

    pub fn state(&self) -> &EsState {
        &self.state
    }

    /// Restores a checkpointed state.
    pub fn restore(&mut self, s: EsState) -> Result<()> {
        if s.theta.len() != self.nominal.len() {
            return Err(Error::Config(format!(
                "checkpoint has {} gains but {} are tuned",
                s.theta.len(),
                self.nominal.len()
            )));
        }
        self.state = s;
        Ok(())
    }

    fn map(&self, i: usize, x: f64) -> f64 {
        let k = match self.cfg.parametrization {
            Parametrization::Additive => self.nominal[i] + x,
            Parametrization::Log => self.nominal[i] * x.exp(),
        };
        k.clamp(self.cfg.min[i], self.cfg.max[i])
    }

    fn dither(&self, i: usize) -> f64 {
        self.cfg.amplitudes[i] * (self.w[i] * self.state.iteration as f64).cos()
    }

    /// Gains for the coming iteration (estimate plus dither).
    pub fn probe(&self) -> Vec<f64> {
        (0..self.nominal.len())
            .map(|i| self.map(i, self.state.theta[i] + self.dither(i)))
            .collect()
    }

    /// Current estimate without dither.
    pub fn estimate(&self) -> Vec<f64> {
        (0..self.nominal.len())
            .map(|i| self.map(i, self.state.theta[i]))
            .collect()
    }

    /// Feeds the cost of the iteration run with `probe()`; `None` means it diverged.
    ///
    /// A diverged iteration scores `divergence_penalty * Q_1`. Until a first finite cost
    /// `Q_1` exists there is nothing to scale a penalty by: such an iteration is recorded with
    /// an infinite cost and leaves the estimate alone (the dither still moves on).
    pub fn update(&mut self, cost: Option<f64>) -> EsStep {
        let probe = self.probe();
        let finite = cost.filter(|q| q.is_finite() && *q >= 0.0);
        let q = match (finite, self.state.first_cost) {
            (Some(q), _) => q,
            (None, Some(q1)) => self.cfg.divergence_penalty * q1,
            (None, None) => {
                self.state.iteration += 1;
                return EsStep {
                    cost: f64::INFINITY,
                    signal: f64::NAN,
                    highpass: 0.0,
                    gradient: vec![0.0; self.nominal.len()],
                };
            }
        };
        if self.state.first_cost.is_none() {
            self.state.first_cost = Some(q);
        }
        if finite.is_some() && self.state.best_cost.is_none_or(|b| q < b) {
            self.state.best_cost = Some(q);
            self.state.best_gains = Some(probe);
        }
        let q1 = self.state.first_cost.unwrap_or(1.0).max(f64::MIN_POSITIVE);
        let j = match self.cfg.cost_signal {
            CostSignal::Raw => q,
            CostSignal::Normalized => q / q1,
            CostSignal::Log => q.max(f64::MIN_POSITIVE).ln(),
        };
        let hp = match self.cfg.washout {
            Some(h) => {
                let m = self.state.mean.unwrap_or(j);
                let hp = j - m;
                self.state.mean = Some(m + h * (j - m));
                hp
            }
            None => j,
        };
        let n = self.nominal.len();
        let mut grad = vec![0.0; n];
        for (i, g) in grad.iter_mut().enumerate() {
            let c = (self.w[i] * self.state.iteration as f64).cos();
            *g = 2.0 / self.cfg.amplitudes[i] * hp * c;
            let cap = self.max_step[i];
            let mut th = self.state.theta[i] - (self.gamma[i] * *g).clamp(-cap, cap);
            // Anti-windup: keep the estimate inside the gain bounds.
            let (lo, hi) = match self.cfg.parametrization {
                Parametrization::Additive => (
                    self.cfg.min[i] - self.nominal[i],
                    self.cfg.max[i] - self.nominal[i],
                ),
                Parametrization::Log => (
                    (self.cfg.min[i] / self.nominal[i]).ln(),
                    (self.cfg.max[i] / self.nominal[i]).ln(),
                ),
            };
            th = th.clamp(lo, hi);
            self.state.theta[i] = th;
        }
        self.state.iteration += 1;
        EsStep {
            cost: q,
            signal: j,
            highpass: hp,
            gradient: grad,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("g{i}")).collect()
    }

    fn cfg(p: Parametrization, n: usize) -> EsConfig {
        EsConfig {
            parametrization: p,
            amplitudes: vec![0.1; n],
            frequencies: vec![0.39, 1.19, 1.97, 2.75][..n].to_vec(),
            seconds_per_iteration: None,
            adaptation_gain: vec![0.05],
            washout: Some(0.2),
            cost_signal: CostSignal::Raw,
            min: vec![1e-3; n],
            max: vec![1e3; n],
            divergence_penalty: 10.0,
            max_step: None,
            min_separation: 0.05,
        }
    }

    /// Runs ES on a static cost map.
    fn descend(es: &mut ExtremumSeeking, iters: usize, f: impl Fn(&[f64]) -> Option<f64>) {
        for _ in 0..iters {
            let k = es.probe();
            es.update(f(&k));
        }
    }

    #[test]
    fn converges_to_the_minimiser_of_a_quadratic_in_additive_mode() {
        let target = [3.0, 7.0, 5.0, 2.0];
        let mut c = cfg(Parametrization::Additive, 4);
        c.amplitudes = vec![0.2; 4];
        c.adaptation_gain = vec![0.01];
        let mut es = ExtremumSeeking::new(c, vec![1.0; 4], &names(4)).unwrap();
        let quad = |k: &[f64]| {
            Some(
                k.iter()
                    .zip(&target)
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>(),
            )
        };
        descend(&mut es, 3000, quad);
        let est = es.estimate();
        for i in 0..4 {
            assert!((est[i] - target[i]).abs() < 0.05, "{est:?}");
        }
    }

    #[test]
    fn converges_in_log_mode_with_log_cost() {
        // Minimiser at k = (20, 0.5), starting from (1, 1): 3 and 0.7 log units away.
        let target = [20.0f64, 0.5];
        let mut c = cfg(Parametrization::Log, 2);
        c.cost_signal = CostSignal::Log;
        c.adaptation_gain = vec![0.01];
        let mut es = ExtremumSeeking::new(c, vec![1.0, 1.0], &names(2)).unwrap();
        let f = |k: &[f64]| {
            Some(
                1.0 + k
                    .iter()
                    .zip(&target)
                    .map(|(a, b)| (a / b).ln().powi(2))
                    .sum::<f64>(),
            )
        };
        descend(&mut es, 3000, f);
        let est = es.estimate();
        for i in 0..2 {
            assert!((est[i] / target[i]).ln().abs() < 0.05, "{est:?}");
        }
    }

    #[test]
    fn colliding_dither_sets_are_rejected_with_the_reason() {
        let n = names(4);
        let msg = |w: &[f64]| check_dither_set(w, &n, 0.05).unwrap_err().to_string();
        assert!(msg(&[1.0, 1.0, 2.5, 0.4]).contains("equal frequencies"));
        assert!(msg(&[0.5, 0.7, 1.2, 2.9]).contains("w(g0) + w(g1) = 1.2000 collides with w(g2)"));
        assert!(msg(&[0.6, 1.2, 2.5, 2.9]).contains("2 w(g0) = 1.2000 collides with w(g1)"));
        assert!(msg(&[0.01, 1.2, 2.5, 1.9]).contains("near 0"));
        assert!(msg(&[3.13, 1.2, 2.5, 0.4]).contains("near pi"));
        check_dither_set(&[1.97, 1.19, 2.75, 0.39], &n, 0.05).unwrap();
        // The paper's 8.5, 6.3, 10, 5.7 rad/s sampled once per second: 6.3 aliases to 0.017.
        let mut c = cfg(Parametrization::Additive, 4);
        c.frequencies = vec![8.5, 6.3, 10.0, 5.7];
        c.seconds_per_iteration = Some(1.0);
        let e = ExtremumSeeking::new(c, vec![1.0; 4], &n)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("g1 runs at 0.0168 rad/iteration, aliased near 0"),
            "{e}"
        );
    }

    #[test]
    fn a_diverged_iteration_is_penalised_and_learning_carries_on() {
        let mut es =
            ExtremumSeeking::new(cfg(Parametrization::Additive, 2), vec![1.0, 1.0], &names(2))
                .unwrap();
        let first = es.update(Some(4.0));
        assert_eq!(first.cost, 4.0);
        let pen = es.update(None);
        assert_eq!(pen.cost, 40.0);
        assert_eq!(es.state().iteration, 2);
        assert_eq!(es.state().best_cost, Some(4.0));
        let again = es.update(Some(3.0));
        assert_eq!(again.cost, 3.0);
        assert!(es.estimate().iter().all(|k| k.is_finite()));
    }

    #[test]
    fn divergence_before_any_finite_cost_leaves_the_estimate_alone() {
        let mut es =
            ExtremumSeeking::new(cfg(Parametrization::Log, 2), vec![1.0, 1.0], &names(2)).unwrap();
        let before = es.estimate();
        let s = es.update(None);
        assert!(s.cost.is_infinite());
        assert_eq!(es.estimate(), before);
        assert_eq!(es.state().first_cost, None);
        es.update(Some(f64::NAN));
        es.update(Some(2.0));
        assert_eq!(es.state().first_cost, Some(2.0));
        assert_eq!(es.update(None).cost, 20.0);
        assert!(es
            .estimate()
            .iter()
            .chain(es.probe().iter())
            .all(|k| k.is_finite()));
    }

    #[test]
    fn gains_stay_within_bounds() {
        let mut c = cfg(Parametrization::Log, 2);
        c.max = vec![2.0, 2.0];
        c.adaptation_gain = vec![1.0];
        let mut es = ExtremumSeeking::new(c, vec![1.0, 1.0], &names(2)).unwrap();
        // A cost that always rewards larger gains pushes them to the bound, no further.
        descend(&mut es, 500, |k| Some(1.0 / (k[0] * k[1])));
        assert!(es
            .probe()
            .iter()
            .chain(es.estimate().iter())
            .all(|k| *k <= 2.0 && *k > 0.0));
        // ... and to within one dither amplitude (0.1 log units) of it.
        let est = es.estimate();
        assert!(
            est.iter().all(|k| *k >= 2.0 * (-0.1f64).exp() - 1e-9),
            "{est:?}"
        );
    }
}
