//! Gain tuners (docs/tuners.md): one ask/tell interface, [`Tuner`], over a flat vector of
//! gains in a box, with four schemes: sinusoidal extremum seeking and SPSA (this file,
//! docs/learning.md), CMA-ES ([`Cmaes`], `cmaes.rs`) and Bayesian optimisation ([`Bo`],
//! `bo.rs`), the last two run on the unit cube of the log box by [`BoxSearch`]
//! (`search.rs`).
//!
//! Extremum seeking in two schemes:
//!
//! Iteration I: the plant is reset, the reference is tracked for t_f with the gains held, and
//! the cost `Q_I = integral of e^T C1 e + e_dot^T C2 e_dot dt` is measured.
//!
//! **Sinusoidal dithers** (`scheme = "sinusoid"`, the default): the paper's multi-parametric
//! extremum seeking (Eqs. 23-29) in the discrete-time form of Choi, Krstic, Ariyur and Lee
//! (2002). Each gain i has its own sinusoidal dither of amplitude `a_i` and frequency `w_i`
//! [rad/iteration], given or chosen by the tool ([`auto_frequencies`]):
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
//! coupling (`gamma ~ m^2 / 2`) the reported move from 10 to 1200 is out of reach.
//!
//! **Simultaneous perturbation** (`scheme = "spsa"`, Spall 1992): gradient estimate k uses
//! two consecutive iterations, `2k` with `theta + c_k Delta_k` and `2k + 1` with
//! `theta - c_k Delta_k`, where `Delta_k` has independent random signs (+-1, seeded); then
//! `theta_i <- theta_i - a_k (J+ - J-) / (2 c_k Delta_ki)` with `a_k = a / (k + 1 + A)^alpha`
//! and `c_k = c / (k + 1)^gamma`. Its cost per estimate does not grow with the number of
//! gains.
//!
//! In both, an iteration that diverges scores `divergence_penalty * Q_1` and learning carries
//! on, each update of theta is capped (`max_step`), and gains are kept within bounds by
//! clamping `theta` (anti-windup).

mod bo;
mod cmaes;
mod dither;
pub mod functions;
mod search;

use serde::{Deserialize, Serialize};

use crate::util::error::{Error, Result};

pub use crate::config::learning::{BoConfig, CmaesConfig, LearnScheme};
pub use crate::config::learning::{
    CostSignal, DitherFrequencies, EsConfig, Parametrization, Scheme, SpsaConfig,
};
pub use bo::{Bo, BoState};
pub use cmaes::{default_population, Cmaes, CmaesState};
pub use dither::{auto_frequencies, check_dither_set, fold, separation, washout_corner};
pub use search::{BoxSearch, SearchReport, SearchState};

/// One tuner over a flat vector of gains inside a box, ask/tell: [`Tuner::probe`] gives the
/// gains of the coming episode, [`Tuner::update`] takes its cost (`None`: it diverged). The
/// whole state is [`Tuner::state`]; [`Tuner::restore`] continues from it bit for bit.
pub trait Tuner: Send + Sync {
    /// Which scheme this is.
    fn scheme(&self) -> LearnScheme;
    /// Gains for the coming episode.
    fn probe(&self) -> Vec<f64>;
    /// The current estimate (the gains learning ends with).
    fn estimate(&self) -> Vec<f64>;
    /// Feeds the cost of the episode run with `probe()`.
    fn update(&mut self, cost: Option<f64>) -> EsStep;
    fn state(&self) -> &EsState;
    /// Restores a checkpointed state; refuses one of another scheme.
    fn restore(&mut self, s: EsState) -> Result<()>;
    /// How the tuner was set up (`learning.json`).
    fn report(&self) -> TunerReport;
    /// One line on the scheme's settings.
    fn describe(&self) -> String;
    /// Whether the settings are all as listed in the scenario (nothing chosen by the tool
    /// worth printing).
    fn frequencies_listed(&self) -> bool;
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
    /// SPSA: the cost signal of the `+` run of the pending gradient estimate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pending: Option<f64>,
    /// CMA-ES and Bayesian optimisation: their whole search state.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub search: Option<SearchState>,
}

/// What one update did.
#[derive(Debug, Clone)]
pub struct EsStep {
    pub cost: f64,
    pub signal: f64,
    /// Sinusoid: the high-passed cost signal. SPSA: `(J+ - J-) / 2` after the `-` run of an
    /// estimate, 0 after the `+` run.
    pub highpass: f64,
    pub gradient: Vec<f64>,
}

/// The sinusoidal scheme's resolved settings.
#[derive(Debug, Clone)]
struct Sinusoid {
    /// Per-iteration frequencies [rad/iteration].
    w: Vec<f64>,
    gamma: Vec<f64>,
    /// Separation of the set [rad/iteration], rounded down to 1e-4.
    separation: f64,
    auto: bool,
}

/// SPSA's resolved settings.
#[derive(Debug, Clone)]
struct Spsa {
    a: f64,
    c: f64,
    stability: f64,
    alpha: f64,
    gamma: f64,
    seed: u64,
}

impl Spsa {
    fn a_k(&self, k: u64) -> f64 {
        self.a / (k as f64 + 1.0 + self.stability).powf(self.alpha)
    }

    fn c_k(&self, k: u64) -> f64 {
        self.c / (k as f64 + 1.0).powf(self.gamma)
    }

    fn signs(&self, k: u64, n: usize) -> Vec<f64> {
        crate::util::seeds::rademacher(self.seed, k, n)
    }
}

#[derive(Debug, Clone)]
enum Kind {
    Sinusoid(Sinusoid),
    Spsa(Spsa),
}

/// The automatic dither set of a tuner (`learning.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DitherReport {
    /// `auto` (chosen by the tool) or `list` (as given).
    pub chosen: String,
    /// Per-iteration frequencies [rad/iteration], one per gain.
    pub frequencies: Vec<f64>,
    pub amplitudes: Vec<f64>,
    /// The smallest distance between a frequency and 0, pi, another frequency, a double or a
    /// folded sum or difference of two others [rad/iteration], rounded down to 1e-4.
    pub separation: f64,
    pub min_separation: f64,
}

/// SPSA's resolved sequences (`learning.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpsaReport {
    pub a: f64,
    pub c: f64,
    #[serde(rename = "A")]
    pub stability: f64,
    pub alpha: f64,
    pub gamma: f64,
    pub seed: u64,
    /// Iterations per gradient estimate (`+` and `-`).
    pub runs_per_estimate: u64,
}

/// How a tuner was set up (`learning.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TunerReport {
    /// `sinusoid` (extremum seeking), `spsa`, `cmaes` or `bo`.
    pub scheme: String,
    pub parametrization: Parametrization,
    pub cost_signal: CostSignal,
    pub gains: Vec<String>,
    pub max_step: Vec<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dither: Option<DitherReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spsa: Option<SpsaReport>,
    /// CMA-ES's or Bayesian optimisation's settings.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub search: Option<SearchReport>,
}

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
            crate::util::validate::show(v[i])
        )));
    }
    Ok(())
}

const K: &str = "learning.es";

/// Settings both schemes share: bounds, the penalty, the separation.
fn check_common(cfg: &EsConfig, nominal: &[f64], names: &[String]) -> Result<()> {
    let n = nominal.len();
    check_vec(&format!("{K}.min"), &cfg.min, n, true)?;
    check_vec(&format!("{K}.max"), &cfg.max, n, true)?;
    for i in 0..n {
        if !(cfg.min[i] <= nominal[i] && nominal[i] <= cfg.max[i]) {
            return Err(Error::Config(format!(
                "{K}: the nominal gain {} = {} lies outside [min, max] = [{}, {}]",
                names[i],
                crate::util::validate::show(nominal[i]),
                crate::util::validate::show(cfg.min[i]),
                crate::util::validate::show(cfg.max[i])
            )));
        }
    }
    if !(cfg.divergence_penalty.is_finite() && cfg.divergence_penalty >= 1.0) {
        return Err(Error::Config(format!(
            "{K}.divergence_penalty = {}: must be a finite number >= 1",
            cfg.divergence_penalty
        )));
    }
    let sep = cfg.min_separation;
    if !(sep.is_finite() && sep > 0.0 && sep <= std::f64::consts::FRAC_PI_4) {
        return Err(Error::Config(format!(
            "{K}.min_separation = {}: must be in (0, pi/4]",
            crate::util::validate::show(sep)
        )));
    }
    Ok(())
}

/// The per-iteration frequencies of a sinusoidal scheme: the list (converted from rad/s with
/// `seconds_per_iteration`) or the automatic set, refused when it cannot keep
/// `min_separation`.
fn dither_set(cfg: &EsConfig, n: usize, names: &[String]) -> Result<(Vec<f64>, bool)> {
    let list = match &cfg.frequencies {
        Some(DitherFrequencies::List(v)) => v,
        None | Some(DitherFrequencies::Auto(_)) => {
            if cfg.seconds_per_iteration.is_some() {
                return Err(Error::Config(format!(
                    "{K}.seconds_per_iteration converts listed frequencies from rad/s; \
                     automatic frequencies are per iteration already"
                )));
            }
            let need = auto_threshold(cfg);
            // Refused at once when no set can keep the separation, without searching.
            let foreseen = dither::separation_bound(n) < need;
            let (w, s) = if foreseen {
                (Vec::new(), dither::separation_bound(n))
            } else {
                auto_frequencies(n)
            };
            if s < need {
                let spsa = "scheme = \"spsa\" (simultaneous perturbation: two runs per \
                            gradient estimate, whatever the number of gains)";
                let why = match cfg.washout {
                    Some(h) if washout_corner(h) > cfg.min_separation => format!(
                        "below the -3 dB corner of washout = {h} ({:.4} rad/iteration): the \
                         washout would attenuate the lowest dither. Reduce washout, or \
                         use {spsa}",
                        washout_corner(h)
                    ),
                    _ => format!(
                        "below min_separation = {}: the cross-talk of that many dithers would \
                         beat with a period of about {:.0} iterations. Use {spsa}",
                        cfg.min_separation,
                        std::f64::consts::TAU / s.max(1e-9)
                    ),
                };
                let found = if foreseen {
                    "no non-resonant dither set can keep its frequencies and 0 and pi more \
                     than pi / (n + 1) ="
                } else {
                    "the best non-resonant dither set found keeps its frequencies, their \
                     doubles, sums and differences and 0 and pi only"
                };
                return Err(Error::Config(format!(
                    "{K}.frequencies = \"auto\": for {n} gains {found} {s:.4} rad/iteration \
                     apart, {why}"
                )));
            }
            return Ok((w, true));
        }
    };
    check_vec(&format!("{K}.frequencies"), list, n, true)?;
    let w: Vec<f64> = match cfg.seconds_per_iteration {
        Some(dt) => {
            if !(dt.is_finite() && dt > 0.0) {
                return Err(Error::Config(format!(
                    "{K}.seconds_per_iteration = {dt}: must be > 0"
                )));
            }
            list.iter().map(|w| fold(w * dt)).collect()
        }
        None => list.clone(),
    };
    check_dither_set(&w, names, cfg.min_separation)?;
    Ok((w, false))
}

/// The separation an automatic dither set must reach: `min_separation`, and with a washout
/// its -3 dB corner ([`washout_corner`]). The automatic set's lowest frequency lies one
/// separation above 0, and the washout scales that channel's average gradient by
/// `Re HP(e^jw)`, about `w^2 / (w^2 + corner^2)` for a small h: one half at the corner
/// (0.42 for h = 0.3), a fifth at half of it.
/// (The paper scenario's listed set has its lowest frequency at 1.5 times the corner of its
/// washout 0.3, where the factor is 0.65.)
pub fn auto_threshold(cfg: &EsConfig) -> f64 {
    let w = cfg.washout.map_or(0.0, washout_corner);
    cfg.min_separation.max(w)
}

impl Sinusoid {
    fn new(cfg: &EsConfig, n: usize, names: &[String]) -> Result<Self> {
        if cfg.spsa.is_some() {
            return Err(Error::Config(format!(
                "{K}.spsa: only with scheme = \"spsa\""
            )));
        }
        check_vec(&format!("{K}.amplitudes"), &cfg.amplitudes, n, true)?;
        let gamma = match cfg.adaptation_gain.len() {
            1 => vec![cfg.adaptation_gain[0]; n],
            _ => cfg.adaptation_gain.clone(),
        };
        check_vec(&format!("{K}.adaptation_gain"), &gamma, n, true)?;
        if let Some(h) = cfg.washout {
            if !(h > 0.0 && h <= 1.0) {
                return Err(Error::Config(format!(
                    "{K}.washout = {h}: must be in (0, 1]"
                )));
            }
        }
        let (w, auto) = dither_set(cfg, n, names)?;
        Ok(Sinusoid {
            separation: (separation(&w) * 1e4).floor() / 1e4,
            w,
            gamma,
            auto,
        })
    }
}

impl Spsa {
    fn new(cfg: &EsConfig) -> Result<Self> {
        let only = |key: &str| {
            Err(Error::Config(format!(
                "{K}.{key}: only with scheme = \"sinusoid\" (SPSA's settings are in \
                 [learning.es.spsa])"
            )))
        };
        if !cfg.amplitudes.is_empty() {
            return only("amplitudes");
        }
        if cfg.frequencies.is_some() {
            return only("frequencies");
        }
        if cfg.seconds_per_iteration.is_some() {
            return only("seconds_per_iteration");
        }
        if !cfg.adaptation_gain.is_empty() {
            return only("adaptation_gain");
        }
        if cfg.washout.is_some() {
            return only("washout");
        }
        let s = cfg.spsa.clone().unwrap_or_default();
        let stability = s.stability.unwrap_or(0.0);
        let bad = |key: &str, v: f64, need: &str| {
            Err(Error::Config(format!(
                "{K}.spsa.{key} = {v}: must be {need}"
            )))
        };
        if !(s.a.is_finite() && s.a > 0.0) {
            return bad("a", s.a, "a finite number > 0");
        }
        if !(s.c.is_finite() && s.c > 0.0) {
            return bad("c", s.c, "a finite number > 0");
        }
        if !(stability.is_finite() && stability >= 0.0) {
            return bad("stability", stability, "a finite number >= 0");
        }
        if !(s.alpha > 0.0 && s.alpha <= 1.0) {
            return bad("alpha", s.alpha, "in (0, 1]");
        }
        if !(s.gamma >= 0.0 && s.gamma < s.alpha) {
            return bad("gamma", s.gamma, "in [0, alpha)");
        }
        Ok(Spsa {
            a: s.a,
            c: s.c,
            stability,
            alpha: s.alpha,
            gamma: s.gamma,
            seed: s.seed.unwrap_or(0),
        })
    }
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
            state: EsState {
                iteration: 0,
                theta: vec![0.0; n],
                mean: None,
                first_cost: None,
                best_cost: None,
                best_gains: None,
                pending: None,
                search: None,
            },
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
    pub fn frequencies_listed(&self) -> bool {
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
                "the checkpoint was written by scheme = \"{}\", and this learning uses \"{}\": resume with the scheme it was started with, or pass --force to start over",
                other.scheme().name(),
                self.scheme_name().name()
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

#[cfg(test)]
mod tests {
    use super::*;

    fn names(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("g{i}")).collect()
    }

    fn cfg(p: Parametrization, n: usize) -> EsConfig {
        EsConfig {
            scheme: Scheme::Sinusoid,
            parametrization: p,
            amplitudes: vec![0.1; n],
            frequencies: Some(DitherFrequencies::List(
                vec![0.39, 1.19, 1.97, 2.75][..n].to_vec(),
            )),
            seconds_per_iteration: None,
            adaptation_gain: vec![0.05],
            washout: Some(0.2),
            cost_signal: CostSignal::Raw,
            min: vec![1e-3; n],
            max: vec![1e3; n],
            given_min: None,
            given_max: None,
            divergence_penalty: 10.0,
            max_step: None,
            min_separation: 0.05,
            spsa: None,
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
    fn aliased_dither_sets_are_rejected_with_the_reason() {
        let n = names(4);
        // The paper's 8.5, 6.3, 10, 5.7 rad/s sampled once per second: 6.3 aliases to 0.017.
        let mut c = cfg(Parametrization::Additive, 4);
        c.frequencies = Some(DitherFrequencies::List(vec![8.5, 6.3, 10.0, 5.7]));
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

    fn spsa_cfg(n: usize) -> EsConfig {
        let mut c = cfg(Parametrization::Log, 1);
        c.scheme = Scheme::Spsa;
        c.amplitudes = Vec::new();
        c.frequencies = None;
        c.adaptation_gain = Vec::new();
        c.washout = None;
        c.min = vec![1e-3; n];
        c.max = vec![1e3; n];
        c.spsa = Some(SpsaConfig {
            a: 0.5,
            c: 0.1,
            stability: Some(20.0),
            seed: Some(7),
            ..SpsaConfig::default()
        });
        c
    }

    /// `1 + sum_i (ln k_i - ln target_i)^2`: a quadratic in log-gain space.
    fn log_quadratic(target: &[f64]) -> impl Fn(&[f64]) -> Option<f64> + '_ {
        move |k: &[f64]| {
            Some(
                1.0 + k
                    .iter()
                    .zip(target)
                    .map(|(a, b)| (a / b).ln().powi(2))
                    .sum::<f64>(),
            )
        }
    }

    #[test]
    fn spsa_minimises_a_quadratic_in_twelve_dimensions() {
        // Minimiser spread over three orders of magnitude (ln k* from -1.6 to +1.7), start 1.
        let target: Vec<f64> = (0..12)
            .map(|i| (0.3 * i as f64 - 1.6 + 0.01 * (i * i) as f64).exp())
            .collect();
        let mut es = ExtremumSeeking::new(spsa_cfg(12), vec![1.0; 12], &names(12)).unwrap();
        let f = log_quadratic(&target);
        let q0 = f(&es.estimate()).unwrap();
        descend(&mut es, 2000, &f);
        let est = es.estimate();
        for i in 0..12 {
            assert!((est[i] / target[i]).ln().abs() < 0.03, "{i}: {est:?}");
        }
        let q = f(&est).unwrap();
        assert!(q - 1.0 < 1e-3 * (q0 - 1.0), "{q} vs {q0}");
        assert_eq!(es.state().iteration, 2000);
    }

    #[test]
    fn spsa_perturbs_all_gains_at_once_and_pairs_its_runs() {
        let mut es = ExtremumSeeking::new(spsa_cfg(6), vec![1.0; 6], &names(6)).unwrap();
        let plus = es.probe();
        // +-c_0 on every log-gain, with random signs.
        assert!(
            plus.iter().all(|k| (k.ln().abs() - 0.1).abs() < 1e-12),
            "{plus:?}"
        );
        es.update(Some(2.0));
        assert_eq!(es.state().pending, Some(2.0));
        assert_eq!(es.estimate(), vec![1.0; 6], "no step after the + run");
        let minus = es.probe();
        for (p, m) in plus.iter().zip(&minus) {
            assert!(
                (p.ln() + m.ln()).abs() < 1e-12,
                "the - run mirrors the + run"
            );
        }
        let s = es.update(Some(1.0));
        assert_eq!(s.highpass, 0.5);
        assert_eq!(es.state().pending, None);
        // The step is a_0 (J+ - J-) / (2 c_0 Delta_i), against the + direction.
        let a0 = 0.5 / 21f64.powf(0.602);
        for (i, k) in es.estimate().iter().enumerate() {
            let expect = -(a0 * 0.5 / 0.1).min(0.1) * plus[i].ln().signum();
            assert!((k.ln() - expect).abs() < 1e-12, "{i}: {k}");
        }
    }

    #[test]
    fn spsa_resumed_from_its_serialised_state_continues_bit_for_bit() {
        let target = vec![3.0, 0.2, 8.0, 0.5];
        let f = log_quadratic(&target);
        let mut straight = ExtremumSeeking::new(spsa_cfg(4), vec![1.0; 4], &names(4)).unwrap();
        descend(&mut straight, 41, &f);
        let mut first = ExtremumSeeking::new(spsa_cfg(4), vec![1.0; 4], &names(4)).unwrap();
        descend(&mut first, 17, &f);
        assert!(
            first.state().pending.is_some(),
            "cut between the + and - runs"
        );
        let text = serde_json::to_string(first.state()).unwrap();
        let mut resumed = ExtremumSeeking::new(spsa_cfg(4), vec![1.0; 4], &names(4)).unwrap();
        resumed
            .restore(serde_json::from_str(&text).unwrap())
            .unwrap();
        descend(&mut resumed, 24, &f);
        assert_eq!(straight.state(), resumed.state());
        assert_eq!(straight.probe(), resumed.probe());
    }

    /// Sinusoidal settings for `n` gains with automatic frequencies.
    fn auto_cfg(n: usize) -> EsConfig {
        let mut c = cfg(Parametrization::Log, 1);
        c.amplitudes = vec![0.1; n];
        c.frequencies = None;
        c.min = vec![1e-3; n];
        c.max = vec![1e3; n];
        c
    }

    #[test]
    fn automatic_frequencies_are_chosen_and_reported() {
        let mut c = auto_cfg(12);
        c.frequencies = Some(DitherFrequencies::Auto(
            crate::config::learning::AutoWord::Auto,
        ));
        c.washout = Some(0.05);
        let es = ExtremumSeeking::new(c.clone(), vec![1.0; 12], &names(12)).unwrap();
        let r = es.report().dither.unwrap();
        assert_eq!(r.chosen, "auto");
        assert_eq!(r.frequencies.len(), 12);
        check_dither_set(&r.frequencies, &names(12), r.separation).unwrap();
        assert!(
            es.describe().contains("chosen automatically"),
            "{}",
            es.describe()
        );
        // Omitting the frequencies means the same.
        c.frequencies = None;
        let again = ExtremumSeeking::new(c, vec![1.0; 12], &names(12)).unwrap();
        assert_eq!(again.frequencies(), es.frequencies());
    }

    #[test]
    fn an_automatic_set_too_tight_for_the_settings_is_refused_with_the_recommendation() {
        let mut c = auto_cfg(12);
        // 12 gains reach pi / 24 = 0.1309: below min_separation = 0.2 ...
        c.washout = None;
        c.min_separation = 0.2;
        let e = ExtremumSeeking::new(c.clone(), vec![1.0; 12], &names(12))
            .unwrap_err()
            .to_string();
        assert!(e.contains("only 0.1308 rad/iteration apart"), "{e}");
        assert!(e.contains("below min_separation = 0.2"), "{e}");
        assert!(e.contains("scheme = \"spsa\""), "{e}");
        // ... and below the corner of the paper scenario's washout (0.264).
        c.min_separation = 0.05;
        c.washout = Some(0.3);
        let e = ExtremumSeeking::new(c, vec![1.0; 12], &names(12))
            .unwrap_err()
            .to_string();
        assert!(e.contains("corner of washout = 0.3 (0.2639"), "{e}");
        assert!(e.contains("scheme = \"spsa\""), "{e}");
    }

    #[test]
    fn settings_of_the_other_scheme_are_refused() {
        let mut c = spsa_cfg(4);
        c.washout = Some(0.3);
        let e = ExtremumSeeking::new(c, vec![1.0; 4], &names(4)).unwrap_err();
        assert!(e
            .to_string()
            .contains("learning.es.washout: only with scheme = \"sinusoid\""));
        let mut c = cfg(Parametrization::Log, 4);
        c.spsa = Some(SpsaConfig::default());
        let e = ExtremumSeeking::new(c, vec![1.0; 4], &names(4)).unwrap_err();
        assert!(e
            .to_string()
            .contains("learning.es.spsa: only with scheme = \"spsa\""));
        let mut c = spsa_cfg(4);
        c.spsa.as_mut().unwrap().gamma = 0.7;
        let e = ExtremumSeeking::new(c, vec![1.0; 4], &names(4)).unwrap_err();
        assert!(
            e.to_string().contains("learning.es.spsa.gamma = 0.7"),
            "{e}"
        );
    }
}
