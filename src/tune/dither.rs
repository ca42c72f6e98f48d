//! Sinusoidal dither sets: folding into [0, pi], the non-resonance check, the separation a set
//! achieves, and the automatic choice of a set for any number of gains.
//!
//! A set `w_1..w_N` [rad/iteration] is non-resonant with separation `s` when every frequency
//! lies at least `s` from 0 and from pi, from every other frequency, from every other's double
//! `fold(2 w_j)`, and, for each pair of the others, from their folded sum and difference. The
//! separation of a set is the largest such `s`.

use std::f64::consts::{PI, TAU};

use rand::Rng;

use crate::util::error::{Error, Result};

/// Folds a frequency [rad/iteration] into [0, pi], where a sampled sinusoid lives.
pub fn fold(w: f64) -> f64 {
    let x = w.rem_euclid(TAU);
    if x > PI {
        TAU - x
    } else {
        x
    }
}

/// Checks a dither set: distinct, away from 0 and pi, and free of `w_i + w_j = w_k`,
/// `w_i - w_j = w_k` and `2 w_i = w_j` (all after aliasing). Names the colliding channels.
pub fn check_dither_set(w: &[f64], names: &[String], min_sep: f64) -> Result<()> {
    let bad = |msg: String| Err(Error::Config(format!("learning.es.frequencies: {msg}")));
    for (i, &x) in w.iter().enumerate() {
        if !x.is_finite() {
            return bad(format!("{} has a non-finite frequency", names[i]));
        }
        if x < min_sep || x > PI - min_sep {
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

/// The separation of a set: the smallest of the distances `check_dither_set` compares with
/// `min_separation` (same expressions), so the set passes the check for any `min_sep` up to
/// it. 0 for a set with a non-finite frequency.
pub fn separation(w: &[f64]) -> f64 {
    if w.iter().any(|x| !x.is_finite()) {
        return 0.0;
    }
    let n = w.len();
    let mut s = w.iter().fold(PI, |s, &x| s.min(x).min(PI - x));
    for i in 0..n {
        for j in 0..n {
            if i == j {
                continue;
            }
            if j > i {
                s = s.min((w[i] - w[j]).abs());
            }
            s = s.min((fold(2.0 * w[i]) - w[j]).abs());
            if i < j {
                let (sum, diff) = (fold(w[i] + w[j]), fold(w[i] - w[j]));
                for (k, &wk) in w.iter().enumerate() {
                    if k != i && k != j {
                        s = s.min((sum - wk).abs()).min((diff - wk).abs());
                    }
                }
            }
        }
    }
    s.max(0.0)
}

/// The points frequency `i` must keep away from, given the others, in two classes by the
/// slope of the distance: a constraint `|fold(2 w_i) - w_j| >= s` reads `2 circ(w_i, p) >= s`
/// for the four points p with `2 p = +-w_j` (mod 2 pi); every other one is
/// `circ(w_i, p) >= s`, with `circ` the distance on the circle. Each class comes sorted and
/// repeated one turn down and up, so that the covered stretches of [0, pi] can be swept in
/// order.
struct Obstacles {
    unit: Vec<f64>,
    double: Vec<f64>,
}

impl Obstacles {
    fn new(w: &[f64], i: usize) -> Self {
        let mut unit = vec![0.0, PI];
        let mut double = Vec::new();
        let others: Vec<f64> = (0..w.len()).filter(|&j| j != i).map(|j| w[j]).collect();
        for (a, &wj) in others.iter().enumerate() {
            unit.push(wj);
            unit.push(fold(2.0 * wj));
            double.extend([wj / 2.0, -wj / 2.0, wj / 2.0 + PI, PI - wj / 2.0]);
            for (b, &wk) in others.iter().enumerate() {
                if a == b {
                    continue;
                }
                // w_i as a summand: w_i + w_j or w_i - w_j landing on +-w_k.
                unit.extend([wk - wj, -wk - wj, wj + wk, wj - wk]);
                // w_i as the target of a sum or difference of two others.
                if a < b {
                    unit.push(fold(wj + wk));
                    unit.push(fold(wj - wk));
                }
            }
        }
        let unroll = |v: Vec<f64>| {
            let mut out: Vec<f64> = v
                .iter()
                .map(|p| p.rem_euclid(TAU))
                .flat_map(|c| [c - TAU, c, c + TAU])
                .filter(|c| (-PI..=2.0 * PI).contains(c))
                .collect();
            out.sort_by(f64::total_cmp);
            out
        };
        Obstacles {
            unit: unroll(unit),
            double: unroll(double),
        }
    }

    /// Free stretches of [0, pi] at margin `t` (t <= pi / 2): what no obstacle covers.
    fn free_gaps(&self, t: f64) -> Vec<(f64, f64)> {
        let (mut a, mut b) = (0, 0);
        let (ra, rb) = (t, t / 2.0);
        let mut gaps = Vec::new();
        let mut at = 0.0;
        loop {
            // The next covered stretch in order of its start, from either class.
            let next_a = self.unit.get(a).map(|c| c - ra);
            let next_b = self.double.get(b).map(|c| c - rb);
            let (lo, hi) = match (next_a, next_b) {
                (Some(x), Some(y)) if x <= y => {
                    a += 1;
                    (x, x + 2.0 * ra)
                }
                (Some(x), None) => {
                    a += 1;
                    (x, x + 2.0 * ra)
                }
                (_, Some(y)) => {
                    b += 1;
                    (y, y + 2.0 * rb)
                }
                (None, None) => break,
            };
            if lo >= PI {
                break;
            }
            if lo > at {
                gaps.push((at, lo));
            }
            at = f64::max(at, hi);
        }
        if at < PI {
            gaps.push((at, PI));
        }
        gaps
    }
}

/// The best place for frequency `i` with the others held: the middle of the widest free
/// stretch at the largest margin that leaves one (bisection on the margin).
fn best_place(w: &[f64], i: usize) -> f64 {
    let obs = Obstacles::new(w, i);
    let (mut lo, mut hi) = (0.0, PI / 2.0);
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        if obs.free_gaps(mid).is_empty() {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let widest = obs
        .free_gaps(lo)
        .into_iter()
        .max_by(|a, b| (a.1 - a.0).total_cmp(&(b.1 - b.0)))
        .unwrap_or((w[i], w[i]));
    0.5 * (widest.0 + widest.1)
}

/// The -3 dB corner [rad/iteration] of the washout `HP(z) = (1 - z^-1) / (1 - p z^-1)`,
/// `p = 1 - h`: where `|HP(e^jw)|^2 = 1/2`, i.e. `cos w = (3 - p^2) / (4 - 2 p)`.
pub fn washout_corner(h: f64) -> f64 {
    let p = 1.0 - h;
    ((3.0 - p * p) / (4.0 - 2.0 * p)).clamp(-1.0, 1.0).acos()
}

/// Random starts of the search, besides the two structured ones.
const RANDOM_STARTS: usize = 2;
/// Most sweeps of one coordinate ascent.
const SWEEPS: usize = 30;

/// Coordinate ascent: moves one frequency at a time to its best place, keeps a move only if
/// the set's separation does not fall, and stops when a sweep gains nothing.
fn polish(mut w: Vec<f64>) -> (Vec<f64>, f64) {
    let mut s = separation(&w);
    for _ in 0..SWEEPS {
        let before = s;
        for i in 0..w.len() {
            let old = w[i];
            w[i] = best_place(&w, i);
            let t = separation(&w);
            if t >= s {
                s = t;
            } else {
                w[i] = old;
            }
        }
        if s <= before + 1e-12 {
            break;
        }
    }
    (w, s)
}

/// An upper bound on the separation any set of `n` frequencies can keep: the `n`
/// frequencies and the ends 0 and pi are `n + 2` points of [0, pi] at least `s` apart, so
/// `(n + 1) s <= pi`. A required separation above it is refused before any search (which
/// takes tens of seconds for many gains).
pub(crate) fn separation_bound(n: usize) -> f64 {
    PI / (n as f64 + 1.0)
}

/// The non-resonant set of `n` frequencies with the largest separation the search finds, and
/// that separation, rounded down to 1e-4 rad/iteration (so the set passes
/// `check_dither_set` with it). Deterministic: it depends on `n` only. Sorted ascending.
///
/// The search polishes (coordinate ascent, [`polish`]) two structured starts and a few
/// seeded random ones and keeps the best:
///
/// - odd harmonics `w_k = (2 k - 1) pi / (2 n)`, k = 1..n: with `s = pi / (2 n)` every
///   frequency is an odd multiple of s and every sum, difference and double an even one
///   (2 pi too), so each collision misses by at least s, and the ends are s from 0 and pi:
///   separation `pi / (2 n)`;
/// - the top third, `w_k = pi - k s` with `s = pi / (3 n + 1)`: folded sums and doubles of
///   frequencies above 2 pi / 3 land below them, and differences below the lowest one.
pub fn auto_frequencies(n: usize) -> (Vec<f64>, f64) {
    if n == 0 {
        return (Vec::new(), PI / 2.0);
    }
    let nf = n as f64;
    let odd: Vec<f64> = (1..=n)
        .map(|k| (2 * k - 1) as f64 * PI / (2.0 * nf))
        .collect();
    let top: Vec<f64> = (1..=n)
        .map(|k| PI - k as f64 * PI / (3.0 * nf + 1.0))
        .collect();
    let mut best = polish(odd);
    let mut r = crate::util::seeds::rng(0, crate::util::seeds::STREAM_DITHER_SEARCH);
    let random = RANDOM_STARTS;
    let starts = std::iter::once(top)
        .chain((0..random).map(|_| (0..n).map(|_| r.gen_range(0.05..PI - 0.05)).collect()));
    for start in starts.collect::<Vec<Vec<f64>>>() {
        let cand = polish(start);
        if cand.1 > best.1 {
            best = cand;
        }
    }
    let (mut w, s) = best;
    w.sort_by(f64::total_cmp);
    (w, (s * 1e4).floor() / 1e4)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("g{i}")).collect()
    }

    #[test]
    fn no_set_found_beats_the_separation_bound() {
        for n in [1, 2, 4, 8, 12] {
            let (w, s) = auto_frequencies(n);
            assert!(separation(&w) <= separation_bound(n) + 1e-12, "{n}: {w:?}");
            assert!(s <= separation_bound(n));
        }
        // 80 gains: at most pi / 81 = 0.0388 < the default min_separation 0.05.
        assert!(separation_bound(80) < 0.05);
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
    }

    #[test]
    fn the_separation_is_the_tightest_distance_the_check_looks_at() {
        let w = [1.97, 1.19, 2.75, 0.39];
        let s = separation(&w);
        // The paper scenario's set (docs/learning.md: every collision at least 0.37 away).
        check_dither_set(&w, &names(4), s).unwrap();
        assert!(check_dither_set(&w, &names(4), s + 1e-9).is_err());
        assert!((0.3..0.4).contains(&s), "{s}");
    }

    #[test]
    fn the_automatic_set_for_twelve_gains_is_non_resonant_with_the_separation_it_reports() {
        let (w, s) = auto_frequencies(12);
        assert_eq!(w.len(), 12);
        check_dither_set(&w, &names(12), s).unwrap();
        assert!(separation(&w) >= s);
        // At least the odd harmonics' pi / 24.
        assert!(s >= (PI / 24.0 * 1e4).floor() / 1e4, "{s}");
        assert_eq!(auto_frequencies(12), (w, s), "deterministic");
    }

    #[test]
    fn the_washout_corner_is_where_the_gain_is_minus_3_db() {
        for h in [0.05, 0.3, 1.0] {
            let w = washout_corner(h);
            let p = 1.0 - h;
            let g2 = (2.0 - 2.0 * w.cos()) / (1.0 - 2.0 * p * w.cos() + p * p);
            assert!((g2 - 0.5).abs() < 1e-12, "{h}: {w} {g2}");
        }
        assert!((washout_corner(0.3) - 0.264).abs() < 1e-3);
    }

    #[test]
    #[ignore]
    fn print_automatic_sets() {
        for n in [1usize, 2, 3, 4, 5, 6, 8, 12, 14, 18, 24, 36] {
            let t = std::time::Instant::now();
            let (w, s) = auto_frequencies(n);
            outln!(
                "n {n}: s {s} (pi/(2n) = {:.4}) in {:.3} s: {w:?}",
                PI / (2.0 * n as f64),
                t.elapsed().as_secs_f64()
            );
        }
    }

    #[test]
    fn the_automatic_set_for_four_gains_is_at_least_as_good_as_the_structured_one() {
        let (w, s) = auto_frequencies(4);
        check_dither_set(&w, &names(4), s).unwrap();
        assert!(s >= PI / 8.0 - 1e-4, "{s}");
    }
}
