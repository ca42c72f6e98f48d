//! CMA-ES and Bayesian optimisation on analytic test functions, for the checks against
//! PyPI's `cmaes`, `scikit-optimize` and `optuna` (bench/tuner_check.py): the same
//! function, start, step size, population and box, over seeds 1..=K.
//!
//! - sphere `f(x) = sum x_i^2`;
//! - Rosenbrock `f(x) = sum_(i < n) 100 (x_(i+1) - x_i^2)^2 + (1 - x_i)^2`.

use serde::Serialize;

use super::bo::Bo;
use super::cmaes::Cmaes;
use crate::config::learning::LearnScheme;
use crate::util::error::{Error, Result};
use crate::util::opt::Opt;

/// A test function.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TestFunction {
    Sphere,
    Rosenbrock,
}

impl TestFunction {
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "sphere" => Ok(TestFunction::Sphere),
            "rosenbrock" => Ok(TestFunction::Rosenbrock),
            other => Err(Error::Config(format!(
                "unknown function '{}': must be sphere or rosenbrock",
                crate::util::fsguard::clip(other, 40)
            ))),
        }
    }

    pub fn eval(self, x: &[f64]) -> f64 {
        match self {
            TestFunction::Sphere => x.iter().map(|v| v * v).sum(),
            TestFunction::Rosenbrock => x
                .windows(2)
                .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
                .sum(),
        }
    }
}

/// The settings of a run on a test function.
#[derive(Debug, Clone, Serialize)]
pub struct FunctionRun {
    pub scheme: LearnScheme,
    pub function: TestFunction,
    pub dim: usize,
    /// Start (every coordinate), box `[lower, upper]` (every coordinate).
    pub x0: f64,
    pub lower: f64,
    pub upper: f64,
    /// CMA-ES's step size (in the function's units) and population.
    pub sigma0: f64,
    pub population: Option<usize>,
    /// Bayesian optimisation's initial design (random, no start point).
    pub initial: usize,
    pub budget: usize,
    /// Stop a seed's run once the best value reaches it.
    pub target: f64,
    pub seeds: u64,
}

/// What the seeds did.
#[derive(Debug, Clone, Serialize)]
pub struct FunctionResult {
    #[serde(flatten)]
    pub run: FunctionRun,
    /// Per seed: evaluations until the best value first reached the target (`None`: not
    /// within the budget), and the best value.
    pub evals_to_target: Vec<Option<usize>>,
    pub best: Vec<f64>,
    pub median_evals_to_target: Option<f64>,
    pub median_best: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

/// Runs the scheme (CMA-ES or Bayesian optimisation) on the function for each seed.
pub fn run_function(r: &FunctionRun) -> Result<FunctionResult> {
    let n = r.dim;
    if n == 0 || n > 1000 || r.budget == 0 || r.seeds == 0 || r.seeds > 1000 {
        return Err(Error::Config(format!(
            "{} (1..=1000), {} and {} (1..=1000) must be at least 1",
            Opt::Dim,
            Opt::Budget,
            Opt::Seeds
        )));
    }
    if !(r.lower < r.upper && r.lower <= r.x0 && r.x0 <= r.upper) {
        return Err(Error::Config(format!(
            "the box [{}, {}] must be non-empty and hold x0 = {}",
            r.lower, r.upper, r.x0
        )));
    }
    if !(r.sigma0.is_finite() && r.sigma0 > 0.0) {
        return Err(Error::Config(format!(
            "{opt_sigma0} = {}: must be a finite number > 0",
            r.sigma0,
            opt_sigma0 = Opt::Sigma0
        )));
    }
    if r.population.is_some_and(|p| p < 2) || r.initial == 0 {
        return Err(Error::Config(format!(
            "{} must be at least 2 and {} at least 1",
            Opt::Population,
            Opt::Initial
        )));
    }
    let (lo, hi, x0) = (vec![r.lower; n], vec![r.upper; n], vec![r.x0; n]);
    let mut evals = Vec::new();
    let mut bests = Vec::new();
    for seed in 1..=r.seeds {
        let mut best = f64::INFINITY;
        let mut hit = None;
        // Records a value; true once the target is reached.
        let mut score = |k: usize, v: f64| {
            best = best.min(v);
            if hit.is_none() && best <= r.target {
                hit = Some(k + 1);
            }
            hit.is_some()
        };
        match r.scheme {
            LearnScheme::Cmaes => {
                let mut c = Cmaes::new("the run", &x0, r.sigma0, r.population, &lo, &hi, seed)?;
                for k in 0..r.budget {
                    let v = r.function.eval(c.ask());
                    c.tell(v);
                    if score(k, v) {
                        break;
                    }
                }
            }
            LearnScheme::Bo => {
                let mut b = Bo::new("the run", None, r.initial.min(r.budget), &lo, &hi, seed)?;
                for k in 0..r.budget {
                    let v = r.function.eval(&b.ask());
                    b.tell(v);
                    if score(k, v) {
                        break;
                    }
                }
            }
            other => {
                return Err(Error::Config(format!(
                    "{opt_scheme} {}: the function checks run cmaes or bo",
                    other.name(),
                    opt_scheme = Opt::Scheme
                )))
            }
        }
        evals.push(hit);
        bests.push(best);
    }
    let finite: Vec<f64> = evals
        .iter()
        .map(|e| e.map_or(f64::INFINITY, |v| v as f64))
        .collect();
    let m = median(finite);
    Ok(FunctionResult {
        run: r.clone(),
        median_evals_to_target: m.is_finite().then_some(m),
        median_best: median(bests.clone()),
        evals_to_target: evals,
        best: bests,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cmaes_reaches_the_sphere_target_on_every_seed() {
        let r = run_function(&FunctionRun {
            scheme: LearnScheme::Cmaes,
            function: TestFunction::Sphere,
            dim: 4,
            x0: 3.0,
            lower: -5.0,
            upper: 5.0,
            sigma0: 2.0,
            population: None,
            initial: 5,
            budget: 5000,
            target: 1e-8,
            seeds: 3,
        })
        .unwrap();
        assert!(r.evals_to_target.iter().all(|e| e.is_some()), "{r:?}");
        // About 600 evaluations for the tutorial's CMA-ES in 4 dimensions.
        let m = r.median_evals_to_target.unwrap();
        assert!((300.0..1200.0).contains(&m), "{m}");
    }
}
