//! Extremum seeking over a flat gain vector: sinusoidal dithers or SPSA.

use crate::util::error::{Error, Result};

use super::checks::{check_common, check_vec, K};
use super::schemes::{Kind, Sinusoid, Spsa};
use super::{CostSignal, EsConfig, LearnScheme, Parametrization, Scheme};
use super::{DitherReport, EsState, EsStep, SpsaReport, Tuner, TunerReport};
use crate::util::opt::Opt;

/// Extremum seeking over a flat gain vector.
#[derive(Debug, Clone)]
pub struct ExtremumSeeking {
    cfg: EsConfig,
    names: Vec<String>,
    nominal: Vec<f64>,
    kind: Kind,
    max_step: Vec<f64>,
    state: EsState,
}

impl ExtremumSeeking {
    /// `nominal` are the starting gains; `names` name them in messages. SPSA's `stability`
    /// and `seed` default to 0 here; the learner fills in the scenario's defaults.
    pub fn new(cfg: EsConfig, nominal: Vec<f64>, names: &[String]) -> Result<Self> {
        let n = nominal.len();
        check_common(&cfg, &nominal, names)?;
        let (kind, default_step) = match cfg.scheme {
            Scheme::Sinusoid => (
                Kind::Sinusoid(Sinusoid::new(&cfg, n, names)?),
                cfg.amplitudes.clone(),
            ),
            Scheme::Spsa => {
                let s = Spsa::new(&cfg)?;
                let c = s.c;
                (Kind::Spsa(s), vec![c; n])
            }
        };
        let max_step = cfg.max_step.clone().unwrap_or(default_step);
        check_vec(&format!("{K}.max_step"), &max_step, n, true)?;
        Ok(ExtremumSeeking {
            state: EsState::fresh(n),
            cfg,
            names: names.to_vec(),
            nominal,
            kind,
            max_step,
        })
    }

    /// Per-iteration dither frequencies [rad/iteration] (none for SPSA).
    pub fn frequencies(&self) -> &[f64] {
        match &self.kind {
            Kind::Sinusoid(s) => &s.w,
            Kind::Spsa(_) => &[],
        }
    }

    pub fn state(&self) -> &EsState {
        &self.state
    }

    /// Whether the dither frequencies were listed in the scenario (not chosen by the tool,
    /// and not SPSA).
    pub(crate) fn frequencies_listed(&self) -> bool {
        matches!(&self.kind, Kind::Sinusoid(s) if !s.auto)
    }

    /// How the tuner was set up: scheme, dither set and its separation, SPSA's sequences.
    pub fn report(&self) -> TunerReport {
        let (dither, spsa) = match &self.kind {
            Kind::Sinusoid(s) => (
                Some(DitherReport {
                    chosen: if s.auto { "auto" } else { "list" }.into(),
                    frequencies: s.w.clone(),
                    amplitudes: self.cfg.amplitudes.clone(),
                    separation: s.separation,
                    min_separation: self.cfg.min_separation,
                }),
                None,
            ),
            Kind::Spsa(p) => (
                None,
                Some(SpsaReport {
                    a: p.a,
                    c: p.c,
                    stability: p.stability,
                    alpha: p.alpha,
                    gamma: p.gamma,
                    seed: p.seed,
                    runs_per_estimate: 2,
                }),
            ),
        };
        TunerReport {
            scheme: match self.cfg.scheme {
                Scheme::Sinusoid => "sinusoid",
                Scheme::Spsa => "spsa",
            }
            .to_string(),
            parametrization: self.cfg.parametrization,
            cost_signal: self.cfg.cost_signal,
            gains: self.names.clone(),
            max_step: self.max_step.clone(),
            dither,
            spsa,
            search: None,
        }
    }

    /// One line on the scheme: the automatic set and its separation, or SPSA's sequences.
    pub fn describe(&self) -> String {
        let n = self.nominal.len();
        match &self.kind {
            Kind::Sinusoid(s) => format!(
                "dither: {n} frequencies {} [rad/iteration]: {}; separation {:.4} rad/iteration (min_separation {})",
                if s.auto { "chosen automatically" } else { "as listed" },
                s.w.iter()
                    .map(|w| format!("{w:.4}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                s.separation,
                self.cfg.min_separation
            ),
            Kind::Spsa(p) => format!(
                "SPSA on {n} gains: a_k = {} / (k + 1 + {})^{}, c_k = {} / (k + 1)^{}, seed {}; \
                 two iterations (+, -) per gradient estimate",
                p.a, p.stability, p.alpha, p.c, p.gamma, p.seed
            ),
        }
    }

    /// Restores a checkpointed state.
    pub fn restore(&mut self, s: EsState) -> Result<()> {
        if let Some(other) = &s.search {
            return Err(Error::Config(format!(
                "the checkpoint was written by scheme = \"{}\", and this learning uses \"{}\": resume with the scheme it was started with, or pass {opt_force} to start over",
                other.scheme().name(),
                self.scheme_name().name(),
                opt_force = Opt::Force
            )));
        }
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

    fn scheme_name(&self) -> LearnScheme {
        match self.cfg.scheme {
            Scheme::Sinusoid => LearnScheme::Es,
            Scheme::Spsa => LearnScheme::Spsa,
        }
    }

    fn map(&self, i: usize, x: f64) -> f64 {
        let k = match self.cfg.parametrization {
            Parametrization::Additive => self.nominal[i] + x,
            Parametrization::Log => self.nominal[i] * x.exp(),
        };
        k.clamp(self.cfg.min[i], self.cfg.max[i])
    }

    /// The bounds of theta_i that keep the gain within [min_i, max_i].
    fn theta_bounds(&self, i: usize) -> (f64, f64) {
        match self.cfg.parametrization {
            Parametrization::Additive => (
                self.cfg.min[i] - self.nominal[i],
                self.cfg.max[i] - self.nominal[i],
            ),
            Parametrization::Log => (
                (self.cfg.min[i] / self.nominal[i]).ln(),
                (self.cfg.max[i] / self.nominal[i]).ln(),
            ),
        }
    }

    /// The probe's offsets from theta in this iteration: the dithers, or `+-c_k Delta_k`.
    fn offsets(&self) -> Vec<f64> {
        let it = self.state.iteration;
        match &self.kind {
            Kind::Sinusoid(s) => (0..self.nominal.len())
                .map(|i| self.cfg.amplitudes[i] * (s.w[i] * it as f64).cos())
                .collect(),
            Kind::Spsa(p) => {
                let k = it / 2;
                let side = if it.is_multiple_of(2) { 1.0 } else { -1.0 };
                let ck = p.c_k(k);
                p.signs(k, self.nominal.len())
                    .into_iter()
                    .map(|d| side * ck * d)
                    .collect()
            }
        }
    }

    /// Gains for the coming iteration (estimate plus dither or perturbation).
    pub fn probe(&self) -> Vec<f64> {
        self.offsets()
            .iter()
            .enumerate()
            .map(|(i, d)| self.map(i, self.state.theta[i] + d))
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
        let (hp, grad) = match &self.kind {
            Kind::Sinusoid(s) => {
                let s = s.clone();
                self.sinusoid_update(&s, j)
            }
            Kind::Spsa(p) => {
                let p = p.clone();
                self.spsa_update(&p, j)
            }
        };
        self.state.iteration += 1;
        EsStep {
            cost: q,
            signal: j,
            highpass: hp,
            gradient: grad,
        }
    }

    /// Moves theta_i against `step`, capped and kept within the bounds (anti-windup).
    fn descend(&mut self, i: usize, step: f64) {
        let cap = self.max_step[i];
        let (lo, hi) = self.theta_bounds(i);
        let th = self.state.theta[i] - step.clamp(-cap, cap);
        self.state.theta[i] = th.clamp(lo, hi);
    }

    /// Washout, demodulation and integration; returns the high-passed signal and the
    /// gradient estimate.
    fn sinusoid_update(&mut self, s: &Sinusoid, j: f64) -> (f64, Vec<f64>) {
        let hp = match self.cfg.washout {
            Some(h) => {
                let m = self.state.mean.unwrap_or(j);
                let hp = j - m;
                self.state.mean = Some(m + h * (j - m));
                hp
            }
            None => j,
        };
        let mut grad = vec![0.0; self.nominal.len()];
        for (i, g) in grad.iter_mut().enumerate() {
            let c = (s.w[i] * self.state.iteration as f64).cos();
            *g = 2.0 / self.cfg.amplitudes[i] * hp * c;
            self.descend(i, s.gamma[i] * *g);
        }
        (hp, grad)
    }

    /// After the `+` run: keep its signal. After the `-` run: the two-sided estimate
    /// `(J+ - J-) / (2 c_k Delta_ki)` and the step `a_k` along it.
    fn spsa_update(&mut self, p: &Spsa, j: f64) -> (f64, Vec<f64>) {
        let n = self.nominal.len();
        let it = self.state.iteration;
        if it.is_multiple_of(2) {
            self.state.pending = Some(j);
            return (0.0, vec![0.0; n]);
        }
        let Some(jp) = self.state.pending.take() else {
            // The `+` run had no cost to compare with: no estimate this time.
            return (0.0, vec![0.0; n]);
        };
        let k = it / 2;
        let (ak, ck) = (p.a_k(k), p.c_k(k));
        let half = 0.5 * (jp - j);
        let mut grad = vec![0.0; n];
        for (i, (g, d)) in grad.iter_mut().zip(p.signs(k, n)).enumerate() {
            *g = half / (ck * d);
            self.descend(i, ak * *g);
        }
        (half, grad)
    }
}

impl Tuner for ExtremumSeeking {
    fn scheme(&self) -> LearnScheme {
        self.scheme_name()
    }

    fn probe(&self) -> Vec<f64> {
        ExtremumSeeking::probe(self)
    }

    fn estimate(&self) -> Vec<f64> {
        ExtremumSeeking::estimate(self)
    }

    fn update(&mut self, cost: Option<f64>) -> EsStep {
        ExtremumSeeking::update(self, cost)
    }

    fn state(&self) -> &EsState {
        ExtremumSeeking::state(self)
    }

    fn restore(&mut self, s: EsState) -> Result<()> {
        ExtremumSeeking::restore(self, s)
    }

    fn report(&self) -> TunerReport {
        ExtremumSeeking::report(self)
    }

    fn describe(&self) -> String {
        ExtremumSeeking::describe(self)
    }

    fn frequencies_listed(&self) -> bool {
        ExtremumSeeking::frequencies_listed(self)
    }
}
