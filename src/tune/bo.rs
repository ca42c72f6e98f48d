//! Bayesian optimisation over a box: a Gaussian process on the scores so far, and the next
//! point where the expected improvement is largest. An ask/tell search whose whole state
//! serialises.
//!
//! - Space: the box mapped onto the unit cube, `u = (x - lo) / (hi - lo)`.
//! - Targets: `t = f` or `t = ln f` (`f` floored at 1e-300), standardised to mean 0 and
//!   standard deviation 1, whichever explains the scores better: the two warpings are
//!   compared by the marginal likelihood of the scores themselves, i.e. each one's GP
//!   likelihood of `t` plus the log Jacobian of `f -> t` (`-n ln sd` for both, and
//!   `-sum ln f` for the logarithm). Costs that span orders of magnitude, or hold a
//!   divergence penalty, pick the logarithm; a smooth bowl such as a sphere picks `f`.
//! - Prior: `GP(0, k)` with the isotropic Matern 5/2 kernel
//!   `k(r) = s^2 (1 + sqrt5 r / l + 5 r^2 / (3 l^2)) exp(-sqrt5 r / l) + g delta`, the
//!   amplitude `s^2` profiled out and the length scale `l` and nugget `g` the pair of a grid
//!   with the largest marginal likelihood (the whole grid every [`REFIT_EVERY`] points, the
//!   neighbours of the last choice in between), for each warping.
//! - Acquisition: `EI(u) = (t* - mu - xi) Phi(z) + sd phi(z)`, `z = (t* - mu - xi) / sd`,
//!   `t*` the best target and `xi` = 0, maximised over random points of the cube, points
//!   around the three best so far at three scales, and a short hill climb from the best of
//!   them.
//! - The first points are the start (when given) and a Latin hypercube of the rest of the
//!   initial design.
//!
//! Draws: the design from [`crate::util::seeds::rng`]`(seed, STREAM_BO)`, the candidates of step
//! t from `rng(sample_seed(seed, t), STREAM_BO)`.

use nalgebra::{DMatrix, DVector};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::util::error::{Error, Result};

/// Points between two fits of the whole hyperparameter grid.
pub(crate) const REFIT_EVERY: usize = 10;
/// Length scales of the grid (unit-cube units).
const LENGTHS: [f64; 9] = [0.05, 0.08, 0.13, 0.2, 0.32, 0.5, 0.8, 1.3, 2.0];
/// Nuggets of the grid (relative to the standardised targets' unit variance).
const NUGGETS: [f64; 3] = [1e-6, 1e-3, 3e-2];
/// The expected improvement's margin: zero, the classic EI. (A margin in standardised
/// units, 0.01 sd, kept it from refining a minimum already found: on a 4-dimensional
/// sphere its best value after 50 evaluations was 7.5 times the one at zero.)
const XI: f64 = 0.0;
/// Random candidates of the acquisition per step.
const RANDOM_CANDIDATES: usize = 500;
/// Candidates around each of the three best points, per scale.
const LOCAL_CANDIDATES: usize = 40;
const CLIMB_STEPS: usize = 40;
/// Most points one run may hold (the GP's cost grows as the cube of it).
pub(crate) const MAX_POINTS: usize = 2000;

/// What a checkpoint holds of a Bayesian-optimisation run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoState {
    /// Scored points (unit cube) and their costs.
    pub points: Vec<Vec<f64>>,
    pub costs: Vec<f64>,
    /// The point to score next (unit cube).
    pub next: Vec<f64>,
    /// The GP's current length scale and nugget (indices into the grid).
    pub length: usize,
    pub nugget: usize,
}

/// Bayesian optimisation over the box `[lo, hi]`.
#[derive(Debug, Clone)]
pub struct Bo {
    lo: Vec<f64>,
    hi: Vec<f64>,
    seed: u64,
    design: Vec<Vec<f64>>,
    state: BoState,
}

/// The standard normal cdf.
fn phi_cdf(z: f64) -> f64 {
    crate::util::stats::normal_cdf(z)
}

fn phi_pdf(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (std::f64::consts::TAU).sqrt()
}

fn matern52(r: f64, l: f64) -> f64 {
    let a = 5f64.sqrt() * r / l;
    (1.0 + a + a * a / 3.0) * (-a).exp()
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// A fitted GP on standardised targets.
struct Gp<'a> {
    points: &'a [Vec<f64>],
    l: f64,
    chol: nalgebra::Cholesky<f64, nalgebra::Dyn>,
    alpha: DVector<f64>,
    /// The profiled amplitude s^2.
    s2: f64,
    /// The negative log marginal likelihood (up to a constant).
    nll: f64,
}

impl<'a> Gp<'a> {
    fn fit(points: &'a [Vec<f64>], t: &DVector<f64>, l: f64, g: f64) -> Option<Self> {
        let n = points.len();
        let k = DMatrix::from_fn(n, n, |i, j| {
            matern52(dist(&points[i], &points[j]), l) + if i == j { g } else { 0.0 }
        });
        let chol = k.cholesky()?;
        let alpha = chol.solve(t);
        let s2 = (t.dot(&alpha) / n as f64).max(1e-300);
        let logdet: f64 = chol.l_dirty().diagonal().iter().map(|d| 2.0 * d.ln()).sum();
        let nll = 0.5 * n as f64 * s2.ln() + 0.5 * logdet;
        nll.is_finite().then_some(Gp {
            points,
            l,
            chol,
            alpha,
            s2,
            nll,
        })
    }

    /// Mean and standard deviation of the standardised target at `u`.
    fn predict(&self, u: &[f64]) -> (f64, f64) {
        let ks = DVector::from_iterator(
            self.points.len(),
            self.points.iter().map(|p| matern52(dist(p, u), self.l)),
        );
        let mu = ks.dot(&self.alpha);
        let v = self
            .chol
            .l_dirty()
            .solve_lower_triangular(&ks)
            .unwrap_or_else(|| DVector::zeros(ks.len()));
        let var = self.s2 * (1.0 - v.norm_squared()).max(1e-12);
        (mu, var.sqrt())
    }

    fn ei(&self, u: &[f64], best: f64) -> f64 {
        let (mu, sd) = self.predict(u);
        let imp = best - mu - XI;
        let z = imp / sd;
        imp * phi_cdf(z) + sd * phi_pdf(z)
    }
}

/// The chosen GP: grid indices, warping and the targets it was fitted to.
struct Fit<'a> {
    gp: Gp<'a>,
    length: usize,
    nugget: usize,
    /// Fitted to `ln f` (else to `f`); read by the tests.
    #[cfg_attr(not(test), allow(dead_code))]
    log: bool,
    targets: DVector<f64>,
}

/// A Latin hypercube of `k` points in `[0, 1]^n`.
fn latin_hypercube(k: usize, n: usize, r: &mut impl Rng) -> Vec<Vec<f64>> {
    let mut cols: Vec<Vec<f64>> = Vec::with_capacity(n);
    for _ in 0..n {
        let mut c: Vec<f64> = (0..k)
            .map(|i| (i as f64 + r.gen::<f64>()) / k as f64)
            .collect();
        for i in (1..k).rev() {
            let j = r.gen_range(0..=i);
            c.swap(i, j);
        }
        cols.push(c);
    }
    (0..k)
        .map(|i| cols.iter().map(|c| c[i]).collect())
        .collect()
}

impl Bo {
    /// `initial` points come from the design (the start first, when given) before the GP
    /// proposes; `key` names the settings in messages.
    pub fn new(
        key: &str,
        start: Option<&[f64]>,
        initial: usize,
        lo: &[f64],
        hi: &[f64],
        seed: u64,
    ) -> Result<Self> {
        let n = lo.len();
        if n == 0 || hi.len() != n || start.is_some_and(|s| s.len() != n) {
            return Err(Error::Config(format!(
                "{key}: the start, lower and upper bounds need one entry per parameter"
            )));
        }
        if initial == 0 || initial > MAX_POINTS {
            return Err(Error::Config(format!(
                "{key}.initial = {initial}: must be in 1..={MAX_POINTS}"
            )));
        }
        let mut r = crate::util::seeds::rng(seed, crate::util::seeds::STREAM_BO);
        let mut design = Vec::with_capacity(initial);
        if let Some(s) = start {
            design.push(
                (0..n)
                    .map(|i| ((s[i] - lo[i]) / (hi[i] - lo[i])).clamp(0.0, 1.0))
                    .collect(),
            );
        }
        let rest = initial - design.len();
        design.extend(latin_hypercube(rest, n, &mut r));
        let next = design[0].clone();
        Ok(Bo {
            lo: lo.to_vec(),
            hi: hi.to_vec(),
            seed,
            design,
            state: BoState {
                points: Vec::new(),
                costs: Vec::new(),
                next,
                length: 4,
                nugget: 0,
            },
        })
    }

    pub fn state(&self) -> &BoState {
        &self.state
    }

    /// Restores a state of a run with the same settings (sizes and ranges checked).
    pub fn restore(&mut self, s: BoState) -> Result<()> {
        let n = self.lo.len();
        let unit = |u: &Vec<f64>| u.len() == n && u.iter().all(|v| (0.0..=1.0).contains(v));
        let ok = s.points.len() == s.costs.len()
            && s.points.len() < MAX_POINTS
            && s.points.iter().all(unit)
            && unit(&s.next)
            && s.costs.iter().all(|c| c.is_finite())
            && s.length < LENGTHS.len()
            && s.nugget < NUGGETS.len();
        if !ok {
            return Err(Error::Config(format!(
                "the checkpoint's Bayesian-optimisation state does not fit {n} parameters (or holds points outside the box or non-finite costs)"
            )));
        }
        self.state = s;
        Ok(())
    }

    fn to_box(&self, u: &[f64]) -> Vec<f64> {
        (0..u.len())
            .map(|i| (self.lo[i] + u[i] * (self.hi[i] - self.lo[i])).clamp(self.lo[i], self.hi[i]))
            .collect()
    }

    /// The next point to score.
    pub fn ask(&self) -> Vec<f64> {
        self.to_box(&self.state.next)
    }

    /// The cheapest point scored so far (the start of the design before any).
    pub fn best(&self) -> Vec<f64> {
        let st = &self.state;
        let i =
            (0..st.costs.len()).min_by(|a, b| st.costs[*a].total_cmp(&st.costs[*b]).then(a.cmp(b)));
        match i {
            Some(i) => self.to_box(&st.points[i]),
            None => self.to_box(&self.design[0]),
        }
    }

    /// Scores the point [`Self::ask`] returned (a finite cost) and chooses the next one.
    pub fn tell(&mut self, cost: f64) {
        let u = self.state.next.clone();
        self.state.points.push(u);
        self.state.costs.push(cost);
        let k = self.state.points.len();
        self.state.next = if k < self.design.len() {
            self.design[k].clone()
        } else if k >= MAX_POINTS {
            self.state.next.clone()
        } else {
            self.propose()
        };
    }

    /// The standardised targets of one warping (`log`: `ln f`, else `f`) and that warping's
    /// term of the negative log likelihood of the scores: `n ln sd`, plus `sum ln f` for the
    /// logarithm (the log Jacobian of `f -> t`, negated).
    fn targets(&self, log: bool) -> (DVector<f64>, f64) {
        let t: Vec<f64> = self
            .state
            .costs
            .iter()
            .map(|c| if log { c.max(1e-300).ln() } else { *c })
            .collect();
        let n = t.len() as f64;
        let mean = t.iter().sum::<f64>() / n;
        let var = t.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        let sd = if var > 0.0 { var.sqrt() } else { 1.0 };
        let mut jac = n * sd.ln();
        if log {
            jac += t.iter().sum::<f64>();
        }
        let z = DVector::from_iterator(t.len(), t.iter().map(|v| (v - mean) / sd));
        (z, jac)
    }

    /// The grid points tried at this step: all of them every [`REFIT_EVERY`] points, the
    /// last choice and its neighbours otherwise.
    fn grid(&self) -> Vec<(usize, usize)> {
        let k = self.state.points.len();
        let (l, g) = (self.state.length, self.state.nugget);
        if k == self.design.len() || k.is_multiple_of(REFIT_EVERY) {
            (0..LENGTHS.len())
                .flat_map(|a| (0..NUGGETS.len()).map(move |b| (a, b)))
                .collect()
        } else {
            let mut v = vec![(l, g)];
            if l > 0 {
                v.push((l - 1, g));
            }
            if l + 1 < LENGTHS.len() {
                v.push((l + 1, g));
            }
            v
        }
    }

    /// The GP of the largest marginal likelihood of the scores over the grid and both
    /// warpings, with its standardised targets.
    fn fit<'p>(&self, points: &'p [Vec<f64>]) -> Option<Fit<'p>> {
        let mut fit: Option<(Fit, f64)> = None;
        for log in [false, true] {
            let (t, jac) = self.targets(log);
            for (a, b) in self.grid() {
                let Some(gp) = Gp::fit(points, &t, LENGTHS[a], NUGGETS[b]) else {
                    continue;
                };
                let nll = gp.nll + jac;
                if nll.is_finite() && fit.as_ref().is_none_or(|f| nll < f.1) {
                    let (length, nugget, targets) = (a, b, t.clone());
                    fit = Some((
                        Fit {
                            gp,
                            length,
                            nugget,
                            log,
                            targets,
                        },
                        nll,
                    ));
                }
            }
        }
        fit.map(|f| f.0)
    }

    /// Fits the GP and maximises the expected improvement.
    fn propose(&mut self) -> Vec<f64> {
        let points = self.state.points.clone();
        let fit = self.fit(&points);
        let n = self.lo.len();
        let step = points.len();
        let mut r = crate::util::seeds::rng(
            crate::util::seeds::sample_seed(self.seed, step),
            crate::util::seeds::STREAM_BO,
        );
        let Some(Fit {
            gp,
            length,
            nugget,
            targets: t,
            ..
        }) = fit
        else {
            // No grid point gave a positive-definite matrix: a random point.
            return (0..n).map(|_| r.gen::<f64>()).collect();
        };
        self.state.length = length;
        self.state.nugget = nugget;
        let best_t = t.iter().copied().fold(f64::INFINITY, f64::min);
        let mut order: Vec<usize> = (0..points.len()).collect();
        order.sort_by(|x, y| t[*x].total_cmp(&t[*y]).then(x.cmp(y)));
        let mut cands: Vec<Vec<f64>> = (0..RANDOM_CANDIDATES)
            .map(|_| (0..n).map(|_| r.gen::<f64>()).collect())
            .collect();
        for &i in order.iter().take(3) {
            for scale in [0.1, 0.03, 0.01] {
                for _ in 0..LOCAL_CANDIDATES {
                    cands.push(jitter(&points[i], scale, &mut r));
                }
            }
        }
        let mut best = (f64::NEG_INFINITY, cands[0].clone());
        for c in cands {
            let e = gp.ei(&c, best_t);
            if e > best.0 {
                best = (e, c);
            }
        }
        let mut scale = 0.05;
        for _ in 0..CLIMB_STEPS {
            let c = jitter(&best.1, scale, &mut r);
            let e = gp.ei(&c, best_t);
            if e > best.0 {
                best = (e, c);
            } else {
                scale *= 0.85;
            }
        }
        best.1
    }
}

/// `u` moved by a normal step of standard deviation `scale` on each coordinate, clipped
/// into the cube.
fn jitter(u: &[f64], scale: f64, r: &mut impl Rng) -> Vec<f64> {
    u.iter()
        .map(|v| (v + scale * super::cmaes::normal(r)).clamp(0.0, 1.0))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(x: &[f64]) -> f64 {
        x.iter().map(|v| v * v).sum()
    }

    #[test]
    fn the_normal_cdf_is_accurate() {
        assert!((phi_cdf(0.0) - 0.5).abs() < 1e-7);
        assert!((phi_cdf(1.0) - 0.841_344_746).abs() < 1e-6);
        assert!((phi_cdf(-2.0) - 0.022_750_132).abs() < 1e-6);
    }

    #[test]
    fn finds_the_minimum_of_a_shifted_sphere_in_few_evaluations() {
        let lo = vec![-5.0; 4];
        let hi = vec![5.0; 4];
        let f = |x: &[f64]| 1e-3 + sphere(&x.iter().map(|v| v - 1.0).collect::<Vec<_>>());
        let mut bo = Bo::new("t", Some(&[3.0; 4]), 5, &lo, &hi, 1).unwrap();
        let first = f(&bo.ask());
        let mut best = f64::INFINITY;
        for _ in 0..60 {
            let x = bo.ask();
            assert!(x.iter().all(|v| (-5.0..=5.0).contains(v)));
            let v = f(&x);
            best = best.min(v);
            bo.tell(v);
        }
        assert_eq!(first, 1e-3 + 16.0, "the start is scored first");
        assert!(best < 0.1, "{best}");
        assert!(f(&bo.best()) == best);
    }

    /// Scores `f` at the design's points and returns whether the GP then fitted `ln f`.
    fn picks_log(f: impl Fn(&[f64]) -> f64) -> bool {
        let (lo, hi) = (vec![-5.0; 3], vec![5.0; 3]);
        let mut bo = Bo::new("t", None, 20, &lo, &hi, 3).unwrap();
        for _ in 0..19 {
            let v = f(&bo.ask());
            bo.tell(v);
        }
        bo.state.points.push(bo.state.next.clone());
        bo.state.costs.push(f(&bo.ask()));
        let points = bo.state.points.clone();
        bo.fit(&points).unwrap().log
    }

    #[test]
    fn the_warping_follows_the_likelihood_of_the_scores() {
        assert!(!picks_log(sphere), "a smooth bowl is modelled as it is");
        assert!(
            picks_log(|x| (2.0 * x[0] + x[1]).exp()),
            "a cost spanning decades is modelled in its logarithm"
        );
    }

    #[test]
    fn a_restored_state_continues_bit_for_bit() {
        let lo = vec![0.0; 3];
        let hi = vec![2.0; 3];
        let f = |x: &[f64]| 1.0 + (x[0] - 0.3).powi(2) + (x[1] - 1.7).powi(2) + x[2];
        let go = |bo: &mut Bo, k: usize| {
            for _ in 0..k {
                let v = f(&bo.ask());
                bo.tell(v);
            }
        };
        let mut straight = Bo::new("t", None, 4, &lo, &hi, 5).unwrap();
        go(&mut straight, 25);
        let mut cut = Bo::new("t", None, 4, &lo, &hi, 5).unwrap();
        go(&mut cut, 13);
        let text = serde_json::to_string(cut.state()).unwrap();
        let mut resumed = Bo::new("t", None, 4, &lo, &hi, 5).unwrap();
        resumed
            .restore(serde_json::from_str(&text).unwrap())
            .unwrap();
        go(&mut resumed, 12);
        assert_eq!(resumed.state(), straight.state());
    }
}
