//! CMA-ES (Hansen's covariance matrix adaptation evolution strategy, in the form of "The
//! CMA Evolution Strategy: A Tutorial", 2016, with negative recombination weights) over a
//! box, as an ask/tell search whose whole state serialises.
//!
//! Generation g samples `lambda` candidates `x_k = m + sigma B D z_k`, `z_k ~ N(0, I)`, with
//! `C = B D^2 B^T`; a candidate outside the box is drawn again (at most
//! [`MAX_RESAMPLES`] times) and then clipped into it. Once all are scored, with `y_k =
//! (x_k - m) / sigma` ranked by cost and weights `w_i` (positive for the best `mu =
//! lambda / 2`, negative for the rest):
//!
//! - `m <- m + sigma y_w`, `y_w = sum_(i <= mu) w_i y_i:lambda`;
//! - `p_s <- (1 - c_s) p_s + sqrt(c_s (2 - c_s) mu_eff) C^(-1/2) y_w`,
//!   `sigma <- sigma exp((c_s / d_s) (|p_s| / E|N(0, I)| - 1))`;
//! - `p_c <- (1 - c_c) p_c + h_s sqrt(c_c (2 - c_c) mu_eff) y_w`;
//! - `C <- (1 + c_1 delta(h_s) - c_1 - c_mu sum w_i) C + c_1 p_c p_c^T
//!   + c_mu sum w°_i y_i y_i^T`, with `w°_i = w_i` for `w_i >= 0` and
//!   `w_i n / |C^(-1/2) y_i|^2` otherwise.
//!
//! The random draws of generation g come from [`crate::util::seeds::rng`]`(`
//! [`crate::util::seeds::sample_seed`]`(seed, g), STREAM_CMAES)`, so a restored state continues bit
//! for bit.

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::util::error::{Error, Result};

/// Draws of one candidate before it is clipped into the box.
pub(crate) const MAX_RESAMPLES: usize = 100;

/// What a checkpoint holds of a CMA-ES run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CmaesState {
    /// Generations completed.
    pub generation: u64,
    pub mean: Vec<f64>,
    pub sigma: f64,
    /// The covariance matrix, row by row.
    pub cov: Vec<f64>,
    pub p_sigma: Vec<f64>,
    pub p_c: Vec<f64>,
    /// The current generation's candidates and the costs told so far (in candidate order).
    pub population: Vec<Vec<f64>>,
    pub told: Vec<f64>,
}

/// The strategy parameters that follow from n and lambda (the tutorial's defaults).
#[derive(Debug, Clone)]
struct Params {
    n: usize,
    lambda: usize,
    mu: usize,
    weights: Vec<f64>,
    mu_eff: f64,
    c_sigma: f64,
    d_sigma: f64,
    c_c: f64,
    c_1: f64,
    c_mu: f64,
    chi_n: f64,
}

/// The default population `4 + floor(3 ln n)`.
pub(crate) fn default_population(n: usize) -> usize {
    4 + (3.0 * (n.max(1) as f64).ln()).floor() as usize
}

impl Params {
    fn new(n: usize, lambda: usize) -> Self {
        let nf = n as f64;
        let mu = lambda / 2;
        let raw: Vec<f64> = (1..=lambda)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - (i as f64).ln())
            .collect();
        let pos: f64 = raw[..mu].iter().sum();
        let pos2: f64 = raw[..mu].iter().map(|w| w * w).sum();
        let mu_eff = pos * pos / pos2;
        let neg: f64 = raw[mu..].iter().map(|w| w.abs()).sum();
        let neg2: f64 = raw[mu..].iter().map(|w| w * w).sum();
        let mu_eff_neg = if neg2 > 0.0 { neg * neg / neg2 } else { 0.0 };
        let alpha_cov = 2.0;
        let c_1 = alpha_cov / ((nf + 1.3).powi(2) + mu_eff);
        let c_mu = (1.0 - c_1).min(
            alpha_cov * (mu_eff - 2.0 + 1.0 / mu_eff)
                / ((nf + 2.0).powi(2) + alpha_cov * mu_eff / 2.0),
        );
        let alpha_mu_neg = 1.0 + c_1 / c_mu;
        let alpha_eff_neg = 1.0 + 2.0 * mu_eff_neg / (mu_eff + 2.0);
        let alpha_posdef_neg = (1.0 - c_1 - c_mu) / (nf * c_mu);
        let scale_neg = alpha_mu_neg.min(alpha_eff_neg).min(alpha_posdef_neg);
        let weights = raw
            .iter()
            .map(|&w| {
                if w >= 0.0 {
                    w / pos
                } else if neg > 0.0 {
                    scale_neg * w / neg
                } else {
                    0.0
                }
            })
            .collect();
        let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        Params {
            n,
            lambda,
            mu,
            weights,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n,
        }
    }
}

/// A standard normal draw (Box-Muller on two uniforms).
pub(crate) fn normal(r: &mut impl Rng) -> f64 {
    let u1: f64 = 1.0 - r.gen::<f64>(); // (0, 1]
    let u2: f64 = r.gen();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// CMA-ES over the box `[lo, hi]`.
#[derive(Debug, Clone)]
pub struct Cmaes {
    p: Params,
    lo: Vec<f64>,
    hi: Vec<f64>,
    seed: u64,
    state: CmaesState,
}

/// `B`, `D` of `C = B D^2 B^T` (eigenvalues floored at a tiny positive number).
fn decompose(cov: &DMatrix<f64>) -> (DMatrix<f64>, DVector<f64>) {
    let e = SymmetricEigen::new(cov.clone());
    let d = e.eigenvalues.map(|v| v.max(1e-300).sqrt());
    (e.eigenvectors, d)
}

impl Cmaes {
    /// Starts at `x0` with step size `sigma0` and population `lambda` (default
    /// [`default_population`]); `key` names the settings in messages.
    pub fn new(
        key: &str,
        x0: &[f64],
        sigma0: f64,
        lambda: Option<usize>,
        lo: &[f64],
        hi: &[f64],
        seed: u64,
    ) -> Result<Self> {
        let n = x0.len();
        if n == 0 || lo.len() != n || hi.len() != n {
            return Err(Error::Config(format!(
                "{key}: the start, lower and upper bounds need one entry per parameter (got {n}, {}, {})",
                lo.len(),
                hi.len()
            )));
        }
        if !(sigma0.is_finite() && sigma0 > 0.0) {
            return Err(Error::Config(format!(
                "{key}.sigma0 = {sigma0}: must be a finite number > 0"
            )));
        }
        let lambda = lambda.unwrap_or_else(|| default_population(n));
        if !(2..=100_000).contains(&lambda) {
            return Err(Error::Config(format!(
                "{key}.population = {lambda}: must be in 2..=100000"
            )));
        }
        let mut eye = vec![0.0; n * n];
        for i in 0..n {
            eye[i * n + i] = 1.0;
        }
        let mut c = Cmaes {
            p: Params::new(n, lambda),
            lo: lo.to_vec(),
            hi: hi.to_vec(),
            seed,
            state: CmaesState {
                generation: 0,
                mean: x0.to_vec(),
                sigma: sigma0,
                cov: eye,
                p_sigma: vec![0.0; n],
                p_c: vec![0.0; n],
                population: Vec::new(),
                told: Vec::new(),
            },
        };
        c.sample_generation();
        Ok(c)
    }

    pub fn population(&self) -> usize {
        self.p.lambda
    }

    pub fn state(&self) -> &CmaesState {
        &self.state
    }

    /// Restores a state of a run with the same settings (sizes checked).
    pub fn restore(&mut self, s: CmaesState) -> Result<()> {
        let n = self.p.n;
        let ok = s.mean.len() == n
            && s.cov.len() == n * n
            && s.p_sigma.len() == n
            && s.p_c.len() == n
            && s.population.len() == self.p.lambda
            && s.population.iter().all(|x| x.len() == n)
            && s.told.len() < self.p.lambda
            && s.sigma.is_finite()
            && s.sigma > 0.0
            && s.mean
                .iter()
                .chain(&s.cov)
                .chain(&s.p_sigma)
                .chain(&s.p_c)
                .chain(s.population.iter().flatten())
                .chain(&s.told)
                .all(|v| v.is_finite());
        if !ok {
            return Err(Error::Config(format!(
                "the checkpoint's CMA-ES state does not fit {n} parameters and a population of {} (or holds non-finite numbers)",
                self.p.lambda
            )));
        }
        let inside = |x: &Vec<f64>| (0..n).all(|i| (self.lo[i]..=self.hi[i]).contains(&x[i]));
        if !inside(&s.mean) || !s.population.iter().all(inside) {
            return Err(Error::Config(
                "the checkpoint's CMA-ES state holds a mean or a candidate outside the box".into(),
            ));
        }
        let c = DMatrix::from_row_slice(n, n, &s.cov);
        let symmetric = (0..n).all(|i| (0..i).all(|j| c[(i, j)] == c[(j, i)]));
        if !symmetric || c.cholesky().is_none() {
            return Err(Error::Config(
                "the checkpoint's CMA-ES covariance is not symmetric positive definite".into(),
            ));
        }
        self.state = s;
        Ok(())
    }

    /// The next candidate to score.
    pub fn ask(&self) -> &[f64] {
        &self.state.population[self.state.told.len()]
    }

    /// The mean, clipped into the box.
    pub fn mean(&self) -> Vec<f64> {
        (0..self.p.n)
            .map(|i| self.state.mean[i].clamp(self.lo[i], self.hi[i]))
            .collect()
    }

    /// Scores the candidate [`Self::ask`] returned; after the last of a generation, updates
    /// the distribution and samples the next one.
    pub fn tell(&mut self, cost: f64) {
        self.state.told.push(cost);
        if self.state.told.len() == self.p.lambda {
            self.update();
            self.state.generation += 1;
            self.state.told.clear();
            self.sample_generation();
        }
    }

    fn cov(&self) -> DMatrix<f64> {
        DMatrix::from_row_slice(self.p.n, self.p.n, &self.state.cov)
    }

    fn inside(&self, x: &[f64]) -> bool {
        x.iter()
            .zip(self.lo.iter().zip(&self.hi))
            .all(|(v, (l, h))| *v >= *l && *v <= *h)
    }

    fn sample_generation(&mut self) {
        let n = self.p.n;
        let (b, d) = decompose(&self.cov());
        let mut r = crate::util::seeds::rng(
            crate::util::seeds::sample_seed(self.seed, self.state.generation as usize),
            crate::util::seeds::STREAM_CMAES,
        );
        let m = DVector::from_column_slice(&self.state.mean);
        let sigma = self.state.sigma;
        let mut pop = Vec::with_capacity(self.p.lambda);
        for _ in 0..self.p.lambda {
            let mut x = Vec::new();
            for _ in 0..MAX_RESAMPLES {
                let z = DVector::from_fn(n, |_, _| normal(&mut r));
                let y = &b * z.component_mul(&d);
                x = (&m + sigma * y).iter().copied().collect();
                if self.inside(&x) {
                    break;
                }
            }
            for (i, v) in x.iter_mut().enumerate() {
                *v = v.clamp(self.lo[i], self.hi[i]);
            }
            pop.push(x);
        }
        self.state.population = pop;
    }

    /// The generation's update of the mean, the paths, the step size and the covariance.
    fn update(&mut self) {
        let p = self.p.clone();
        let n = p.n;
        let st = &self.state;
        let mut order: Vec<usize> = (0..p.lambda).collect();
        order.sort_by(|a, b| st.told[*a].total_cmp(&st.told[*b]).then(a.cmp(b)));
        let m = DVector::from_column_slice(&st.mean);
        let sigma = st.sigma;
        let ys: Vec<DVector<f64>> = order
            .iter()
            .map(|&k| (DVector::from_column_slice(&st.population[k]) - &m) / sigma)
            .collect();
        let mut y_w = DVector::zeros(n);
        for (y, w) in ys.iter().zip(&p.weights).take(p.mu) {
            y_w += y * *w;
        }
        let cov = self.cov();
        let (b, d) = decompose(&cov);
        let inv_sqrt = &b * DMatrix::from_diagonal(&d.map(|v| 1.0 / v)) * b.transpose();
        let new_m = &m + sigma * &y_w;
        let ps = DVector::from_column_slice(&st.p_sigma) * (1.0 - p.c_sigma)
            + (&inv_sqrt * &y_w) * (p.c_sigma * (2.0 - p.c_sigma) * p.mu_eff).sqrt();
        let ps_norm = ps.norm();
        let new_sigma = sigma * ((p.c_sigma / p.d_sigma) * (ps_norm / p.chi_n - 1.0)).exp();
        let g = (st.generation + 1) as f64;
        let h_sigma_bound = (1.0 - (1.0 - p.c_sigma).powf(2.0 * g)).sqrt();
        let h_sigma = ps_norm / h_sigma_bound < (1.4 + 2.0 / (n as f64 + 1.0)) * p.chi_n;
        let h = if h_sigma { 1.0 } else { 0.0 };
        let pc = DVector::from_column_slice(&st.p_c) * (1.0 - p.c_c)
            + &y_w * (h * (p.c_c * (2.0 - p.c_c) * p.mu_eff).sqrt());
        let delta = (1.0 - h) * p.c_c * (2.0 - p.c_c);
        let w_sum: f64 = p.weights.iter().sum();
        let mut new_c =
            &cov * (1.0 + p.c_1 * delta - p.c_1 - p.c_mu * w_sum) + (&pc * pc.transpose()) * p.c_1;
        for (y, &w) in ys.iter().zip(&p.weights) {
            let wo = if w >= 0.0 {
                w
            } else {
                let s = (&inv_sqrt * y).norm_squared();
                w * n as f64 / s.max(1e-300)
            };
            new_c += (y * y.transpose()) * (p.c_mu * wo);
        }
        // Symmetric by construction; enforce it against rounding.
        let new_c = (&new_c + new_c.transpose()) * 0.5;
        let healthy = new_sigma.is_finite()
            && new_sigma > 0.0
            && new_c.iter().all(|v| v.is_finite())
            && new_m.iter().all(|v| v.is_finite());
        if !healthy {
            // Keep the last distribution; the next generation samples it again.
            return;
        }
        let st = &mut self.state;
        st.mean = new_m.iter().copied().collect();
        st.sigma = new_sigma.min(1e30);
        st.p_sigma = ps.iter().copied().collect();
        st.p_c = pc.iter().copied().collect();
        let mut flat = Vec::with_capacity(n * n);
        for i in 0..n {
            for j in 0..n {
                flat.push(new_c[(i, j)]);
            }
        }
        st.cov = flat;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(x: &[f64]) -> f64 {
        x.iter().map(|v| v * v).sum()
    }

    fn rosenbrock(x: &[f64]) -> f64 {
        x.windows(2)
            .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
            .sum()
    }

    fn run(f: fn(&[f64]) -> f64, n: usize, evals: usize, seed: u64) -> (f64, Cmaes) {
        let lo = vec![-5.0; n];
        let hi = vec![5.0; n];
        let mut c = Cmaes::new("t", &vec![3.0; n], 1.0, None, &lo, &hi, seed).unwrap();
        let mut best = f64::INFINITY;
        for _ in 0..evals {
            let v = f(c.ask());
            best = best.min(v);
            c.tell(v);
        }
        (best, c)
    }

    #[test]
    fn the_default_weights_match_the_tutorial() {
        let p = Params::new(10, default_population(10));
        assert_eq!(p.lambda, 10);
        assert_eq!(p.mu, 5);
        let pos: f64 = p.weights[..5].iter().sum();
        assert!((pos - 1.0).abs() < 1e-12);
        assert!(p.weights[5..].iter().all(|w| *w <= 0.0));
        assert!((p.mu_eff - 3.1672).abs() < 1e-3, "{}", p.mu_eff);
    }

    #[test]
    fn minimises_sphere_and_rosenbrock() {
        let (s, _) = run(sphere, 4, 1500, 1);
        assert!(s < 1e-10, "{s}");
        let (r, _) = run(rosenbrock, 4, 4000, 2);
        assert!(r < 1e-6, "{r}");
    }

    #[test]
    fn candidates_stay_in_the_box() {
        let lo = vec![0.0; 3];
        let hi = vec![1.0; 3];
        let mut c = Cmaes::new("t", &[0.9, 0.9, 0.9], 2.0, Some(6), &lo, &hi, 3).unwrap();
        for _ in 0..120 {
            assert!(c.ask().iter().all(|v| (0.0..=1.0).contains(v)));
            let v = -sphere(c.ask());
            c.tell(v);
        }
        // Pushed against the upper corner.
        assert!(c.mean().iter().all(|v| *v > 0.85), "{:?}", c.mean());
    }

    #[test]
    fn a_restored_state_continues_bit_for_bit() {
        let (_, straight) = run(rosenbrock, 5, 203, 9);
        let (_, cut) = run(rosenbrock, 5, 97, 9);
        let text = serde_json::to_string(cut.state()).unwrap();
        let lo = vec![-5.0; 5];
        let hi = vec![5.0; 5];
        let mut resumed = Cmaes::new("t", &[3.0; 5], 1.0, None, &lo, &hi, 9).unwrap();
        resumed
            .restore(serde_json::from_str(&text).unwrap())
            .unwrap();
        for _ in 97..203 {
            let v = rosenbrock(resumed.ask());
            resumed.tell(v);
        }
        assert_eq!(resumed.state(), straight.state());
    }

    #[test]
    fn bad_settings_are_refused() {
        let b = vec![0.0; 2];
        let h = vec![1.0; 2];
        for s in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = Cmaes::new("learning.cmaes", &b, s, None, &b, &h, 0).unwrap_err();
            assert!(e.to_string().contains("learning.cmaes.sigma0"), "{e}");
        }
        let e = Cmaes::new("k", &b, 0.3, Some(1), &b, &h, 0).unwrap_err();
        assert!(e.to_string().contains("k.population = 1"), "{e}");
    }
}
