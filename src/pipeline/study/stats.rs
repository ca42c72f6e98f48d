//! The medians, quantiles and curves of a scheme's runs on an arm, and the held-out cost of
//! its best gains.

use crate::control::FeedbackGains;
use crate::util::error::Result;

use super::{Arm, Curve, Row, RunResult, StudyOptions};

/// The median of the values, `None` counting as larger than any (so the median is `None`
/// when the middle of the sorted list is).
fn median_opt(v: &[Option<f64>]) -> Option<f64> {
    let mut s: Vec<f64> = v.iter().map(|x| x.unwrap_or(f64::INFINITY)).collect();
    s.sort_by(f64::total_cmp);
    let m = s.len() / 2;
    let x = if s.len() % 2 == 1 {
        s[m]
    } else {
        0.5 * (s[m - 1] + s[m])
    };
    x.is_finite().then_some(x)
}

/// The quantile `q` of sorted values (linear interpolation).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos - pos.floor());
    if i + 1 < sorted.len() {
        sorted[i] * (1.0 - f) + sorted[i + 1] * f
    } else {
        sorted[i]
    }
}

/// The first episode (counted from 1) whose best cost so far is at most `frac` of `start`.
fn episodes_to(best: &[f64], start: f64, frac: f64) -> Option<f64> {
    best.iter()
        .position(|b| *b <= frac * start)
        .map(|i| (i + 1) as f64)
}

/// Rounds to 6 significant digits (the curves in `tuners.json`).
fn sig6(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let p = 10f64.powi(5 - x.abs().log10().floor() as i32);
    (x * p).round() / p
}

fn curve(runs: &[&RunResult], start: f64) -> Curve {
    let len = runs.iter().map(|r| r.best.len()).min().unwrap_or(0);
    let mut c = Curve {
        median: Vec::with_capacity(len),
        q1: Vec::with_capacity(len),
        q3: Vec::with_capacity(len),
    };
    for t in 0..len {
        let mut v: Vec<f64> = runs.iter().map(|r| r.best[t] / start).collect();
        v.sort_by(f64::total_cmp);
        c.median.push(sig6(quantile(&v, 0.5)));
        c.q1.push(sig6(quantile(&v, 0.25)));
        c.q3.push(sig6(quantile(&v, 0.75)));
    }
    c
}

/// The row of one arm and scheme, with the held-out cost of the median seed's best gains.
pub(super) fn summarise(arm: &Arm, runs: &[&RunResult], opts: &StudyOptions) -> Result<Row> {
    let s = arm.start_cost;
    let finals: Vec<f64> = runs
        .iter()
        .map(|r| *r.best.last().unwrap_or(&f64::NAN))
        .collect();
    let mut order: Vec<usize> = (0..runs.len()).collect();
    order.sort_by(|a, b| finals[*a].total_cmp(&finals[*b]).then(a.cmp(b)));
    let mid = order[(runs.len() - 1) / 2];
    let final_cost =
        median_opt(&finals.iter().map(|v| Some(*v)).collect::<Vec<_>>()).unwrap_or(f64::NAN);
    let held = held_out(arm, &runs[mid].best_gains, opts)?;
    let mut ms: Vec<f64> = runs
        .iter()
        .map(|r| 1e3 * r.seconds / r.best.len().max(1) as f64)
        .collect();
    ms.sort_by(f64::total_cmp);
    let to = |frac| {
        median_opt(
            &runs
                .iter()
                .map(|r| episodes_to(&r.best, s, frac))
                .collect::<Vec<_>>(),
        )
    };
    Ok(Row {
        arm: arm.problem.arm.to_string(),
        scheme: runs[0].scheme.name().to_string(),
        seeds: runs.len() as u64,
        episodes_to_20pct: to(0.2),
        episodes_to_5pct: to(0.05),
        final_cost,
        final_cost_rel: Some(sig6(final_cost / s)),
        start_cost: Some(s),
        gains: Some(arm.nominal.len()),
        budget: Some(opts.budget),
        ms_per_episode: Some(sig6(quantile(&ms, 0.5))),
        held_out_plants: Some(opts.held_out),
        held_out_cost: Some(held.0),
        held_out_start_cost: None,
        held_out_diverged: Some(held.1),
        curve: Some(curve(runs, s)),
    })
}

/// The mean cost of `gains` over the held-out plants, and how many diverged.
pub(super) fn held_out(arm: &Arm, gains: &[f64], opts: &StudyOptions) -> Result<(f64, u64)> {
    let plants = crate::study::holdout::evaluate_held_out(
        &arm.sweep_cfg,
        &arm.dir,
        &FeedbackGains::from_flat(gains),
        opts.held_out,
        opts.threads,
    )?;
    let diverged = plants.iter().filter(|p| p.diverged).count() as u64;
    let mean = plants.iter().map(|p| p.cost).sum::<f64>() / plants.len().max(1) as f64;
    Ok((mean, diverged))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_counts_a_missed_target_as_larger_than_any() {
        assert_eq!(median_opt(&[Some(3.0), Some(1.0), Some(2.0)]), Some(2.0));
        assert_eq!(
            median_opt(&[Some(3.0), None, Some(1.0), Some(2.0)]),
            Some(2.5)
        );
        assert_eq!(median_opt(&[Some(3.0), None, None, Some(2.0)]), None);
        assert_eq!(median_opt(&[None]), None);
    }

    #[test]
    fn episodes_count_from_one_to_the_first_best_cost_at_the_target() {
        let best = [10.0, 5.0, 2.0, 1.9, 0.4];
        assert_eq!(episodes_to(&best, 10.0, 0.2), Some(3.0));
        assert_eq!(episodes_to(&best, 10.0, 0.05), Some(5.0));
        assert_eq!(episodes_to(&best, 10.0, 0.01), None);
        assert_eq!(quantile(&[1.0, 2.0, 3.0, 4.0], 0.25), 1.75);
    }
}
