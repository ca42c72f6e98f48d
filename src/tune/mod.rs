//! Gain tuners (docs/tuners.md): one ask/tell interface, [`Tuner`], over a flat vector of
//! gains in a box, with four schemes: sinusoidal extremum seeking and SPSA (`es.rs`,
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
mod checks;
mod cmaes;
mod dither;
mod es;
pub mod functions;
mod schemes;
mod search;

use serde::{Deserialize, Serialize};

use crate::util::error::Result;

pub use crate::config::learning::{BoConfig, CmaesConfig, LearnScheme};
pub(crate) use crate::config::learning::{CostSignal, DitherFrequencies, Parametrization};
pub use crate::config::learning::{EsConfig, Scheme, SpsaConfig};
pub use bo::Bo;

pub use cmaes::Cmaes;

pub use dither::{auto_frequencies, check_dither_set, fold, separation, washout_corner};
pub use es::ExtremumSeeking;
pub(crate) use search::SearchReport;
pub use search::{BoxSearch, SearchState};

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

impl EsState {
    /// The state of a search over `n` gains that has not run yet.
    pub(crate) fn fresh(n: usize) -> Self {
        EsState {
            iteration: 0,
            theta: vec![0.0; n],
            mean: None,
            first_cost: None,
            best_cost: None,
            best_gains: None,
            pending: None,
            search: None,
        }
    }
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
