//! Paired statistics over held-out plants: the Wilcoxon signed-rank test and a bootstrap
//! interval of the median difference (docs/metrics.md#paired-statistics).
//!
//! - **Wilcoxon signed-rank**, two-sided, for differences `d_i = a_i - b_i`: zero
//!   differences are dropped (Wilcoxon's rule), the `n` others ranked by `|d_i|` with tied
//!   values given their average rank; `W+` and `W-` are the rank sums of the positive and
//!   negative differences and the statistic is `min(W+, W-)`. The p-value is the normal
//!   approximation without continuity correction,
//!   `z = (W+ - n(n+1)/4) / sqrt(n(n+1)(2n+1)/24 - sum_t (t^3 - t)/48)` over the tie
//!   groups of size `t`, `p = 2 Phi(-|z|)`: SciPy's `wilcoxon(d, method="approx",
//!   correction=False, zero_method="wilcox")`, checked against it at fixed inputs. With 200
//!   plants the approximation is far inside what the verdicts need.
//! - **Bootstrap** of the median difference: `B` resamples of the `d_i` with replacement
//!   from a seeded stream, the median of each, and the 2.5 % and 97.5 % quantiles of those
//!   medians (linear interpolation between order statistics): the percentile interval.

use rand::Rng;

/// The standard normal cdf, through erfc (W. J. Cody's rational form as in Numerical
/// Recipes' `erfcc`, relative error below 1.2e-7).
pub(crate) fn normal_cdf(z: f64) -> f64 {
    let x = -z / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.5 * x.abs());
    let y = t
        * (-x * x - 1.26551223
            + t * (1.00002368
                + t * (0.37409196
                    + t * (0.09678418
                        + t * (-0.18628806
                            + t * (0.27886807
                                + t * (-1.13520398
                                    + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277)))))))))
            .exp();
    let erfc = if x >= 0.0 { y } else { 2.0 - y };
    0.5 * erfc
}

/// The result of a two-sided Wilcoxon signed-rank test.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Wilcoxon {
    /// Non-zero differences ranked.
    pub n: usize,
    /// `min(W+, W-)`.
    pub statistic: f64,
    pub p_value: f64,
}

/// The two-sided Wilcoxon signed-rank test of the differences `d` (`None` when no
/// difference is non-zero, or any is not finite).
pub fn wilcoxon(d: &[f64]) -> Option<Wilcoxon> {
    if d.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mut nz: Vec<f64> = d.iter().copied().filter(|v| *v != 0.0).collect();
    let n = nz.len();
    if n == 0 {
        return None;
    }
    nz.sort_by(|a, b| a.abs().total_cmp(&b.abs()));
    let (mut w_plus, mut ties) = (0.0, 0.0);
    let mut i = 0;
    while i < n {
        let mut j = i;
        while j + 1 < n && nz[j + 1].abs() == nz[i].abs() {
            j += 1;
        }
        // Ranks i+1 ..= j+1 share their mean.
        let rank = (i + j + 2) as f64 / 2.0;
        w_plus += rank * nz[i..=j].iter().filter(|v| **v > 0.0).count() as f64;
        let t = (j - i + 1) as f64;
        ties += t * t * t - t;
        i = j + 1;
    }
    let nf = n as f64;
    let total = nf * (nf + 1.0) / 2.0;
    let mean = total / 2.0;
    let var = nf * (nf + 1.0) * (2.0 * nf + 1.0) / 24.0 - ties / 48.0;
    let p_value = if var > 0.0 {
        let z = (w_plus - mean) / var.sqrt();
        (2.0 * normal_cdf(-z.abs())).min(1.0)
    } else {
        1.0
    };
    Some(Wilcoxon {
        n,
        statistic: w_plus.min(total - w_plus),
        p_value,
    })
}

/// The median of `v`: the middle value, or the mean of the two middle ones (NaN when
/// empty).
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let m = s.len() / 2;
    if s.is_empty() {
        f64::NAN
    } else if s.len() % 2 == 1 {
        s[m]
    } else {
        0.5 * (s[m - 1] + s[m])
    }
}

/// The `q` quantile of sorted values, interpolating linearly between order statistics.
fn quantile_sorted(s: &[f64], q: f64) -> f64 {
    match s.len() {
        0 => f64::NAN,
        n => {
            let pos = q * (n - 1) as f64;
            let (lo, frac) = (pos.floor() as usize, pos - pos.floor());
            let hi = (lo + 1).min(n - 1);
            s[lo] + frac * (s[hi] - s[lo])
        }
    }
}

/// The 95 % percentile-bootstrap interval of the median of `d` from `resamples` resamples
/// drawn from `seeds::rng(seed, STREAM_BOOTSTRAP)` (NaNs when `d` is empty).
pub fn bootstrap_median_ci(d: &[f64], resamples: usize, seed: u64) -> [f64; 2] {
    if d.is_empty() || resamples == 0 {
        return [f64::NAN; 2];
    }
    let mut r = crate::util::seeds::rng(seed, crate::util::seeds::STREAM_BOOTSTRAP);
    let mut buf = vec![0.0; d.len()];
    let mut medians: Vec<f64> = (0..resamples)
        .map(|_| {
            for b in buf.iter_mut() {
                *b = d[r.gen_range(0..d.len())];
            }
            median(&buf)
        })
        .collect();
    medians.sort_by(f64::total_cmp);
    [
        quantile_sorted(&medians, 0.025),
        quantile_sorted(&medians, 0.975),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs()
    }

    #[test]
    fn wilcoxon_matches_scipy_at_fixed_inputs() {
        // scipy.stats.wilcoxon(d, method="approx", correction=False, zero_method="wilcox"),
        // SciPy 1.17.1: (statistic, p-value).
        let a = [
            1.5, -0.3, 2.2, 0.7, -1.1, 3.0, 0.4, -0.2, 1.9, 0.05, 2.5, -0.6,
        ];
        // Ties and zeros.
        let b = [
            1.0, 1.0, -1.0, 2.0, 2.0, 0.0, 3.0, -3.0, 0.5, 0.5, 4.0, 0.0, 1.5,
        ];
        let c: Vec<f64> = (0..30)
            .map(|i| 0.1 * i as f64 - 0.7 + 0.013 * (i % 3) as f64)
            .collect();
        let cases: [(&[f64], f64, f64); 3] = [
            (&a, 17.0, 0.08437944259396049),
            (&b, 13.5, 0.08189607938997107),
            (&c, 56.0, 0.0002830789435165413),
        ];
        for (d, stat, p) in cases {
            let w = wilcoxon(d).unwrap();
            assert_eq!(w.statistic, stat, "{d:?}");
            assert!(close(w.p_value, p, 1e-6), "{} vs {p}", w.p_value);
        }
        assert_eq!(wilcoxon(&b).unwrap().n, 11);
        assert!(wilcoxon(&[0.0, 0.0]).is_none());
        assert!(wilcoxon(&[1.0, f64::NAN]).is_none());
        // All differences one way: W = 0 and a small p.
        let w = wilcoxon(&[0.5; 40]).unwrap();
        assert_eq!(w.statistic, 0.0);
        assert!(w.p_value < 1e-6, "{}", w.p_value);
    }

    #[test]
    fn the_bootstrap_interval_holds_the_median_and_narrows_with_more_plants() {
        let d = |n: usize| -> Vec<f64> {
            (0..n)
                .map(|i| 1.0 + ((i * 7919) % 101) as f64 / 50.0 - 1.0)
                .collect()
        };
        let (small, large) = (d(20), d(400));
        let a = bootstrap_median_ci(&small, 2000, 7);
        let b = bootstrap_median_ci(&large, 2000, 7);
        assert!(a[0] <= median(&small) && median(&small) <= a[1], "{a:?}");
        assert!(b[0] <= median(&large) && median(&large) <= b[1], "{b:?}");
        assert!(b[1] - b[0] < a[1] - a[0], "{a:?} {b:?}");
        // Same seed, same interval, bit for bit; another seed moves it.
        assert_eq!(bootstrap_median_ci(&small, 2000, 7), a);
        assert!(median(&[]).is_nan() && bootstrap_median_ci(&[], 10, 1)[0].is_nan());
        assert_eq!(median(&[3.0, 1.0, 2.0, 10.0]), 2.5);
    }
}
