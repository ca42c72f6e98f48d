//! The stopping rule on a cost history.

use crate::config::learning::StopRule;

/// Median of a non-empty slice (the mean of the middle two for an even length).
fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let m = s.len() / 2;
    if s.len() % 2 == 1 {
        s[m]
    } else {
        0.5 * (s[m - 1] + s[m])
    }
}

/// The stopping rule on a cost history: with `s_t` the median of the last `W` costs up to
/// iteration `t`, the relative change `|s_t - s_(t-1)| / |s_(t-1)|` has stayed below
/// `rel_tol` for the last `W` iterations (so at least `2 W` costs are needed). A
/// non-finite cost in the windows never counts as converged.
pub(crate) fn stop_rule_holds(costs: &[f64], rule: &StopRule) -> bool {
    let w = rule.window as usize;
    if w == 0 || costs.len() < 2 * w {
        return false;
    }
    let n = costs.len();
    let smoothed = |t: usize| median(&costs[t + 1 - w..=t]);
    let mut prev = smoothed(n - 1 - w);
    for t in n - w..n {
        let s = smoothed(t);
        let rel = (s - prev).abs() / prev.abs();
        if !(rel.is_finite() && rel < rule.rel_tol) {
            return false;
        }
        prev = s;
    }
    true
}
