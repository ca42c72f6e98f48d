//! The figures of a sweep.

use crate::sweep::SampleRow;

use super::plot::{colour, Figure, Panel, Series};

/// Quantile plot of the worst steady-state error over a sweep's sampled plants.
pub fn sweep_ss_error(rows: &[SampleRow]) -> Figure {
    let mut by: std::collections::BTreeMap<&str, Vec<f64>> = Default::default();
    for r in rows.iter().filter(|r| !r.diverged) {
        let worst = r.ss_max_abs_deg.iter().fold(0.0f64, |a, b| a.max(*b));
        by.entry(r.controller.as_str()).or_default().push(worst);
    }
    let series = by
        .into_iter()
        .map(|(name, mut v)| {
            v.sort_by(f64::total_cmp);
            let n = v.len().max(1) as f64;
            Series {
                label: name.to_string(),
                colour: colour(name),
                dashed: false,
                points: v
                    .iter()
                    .enumerate()
                    .map(|(k, x)| ((k as f64 + 0.5) / n, *x))
                    .collect(),
            }
        })
        .collect();
    Figure {
        title: "Monte-Carlo robustness: steady-state error over sampled plants".into(),
        panels: vec![Panel {
            title: "quantile plot (diverged samples left out)".into(),
            x_label: "fraction of sampled plants".into(),
            y_label: "worst steady-state max |e| over joints [deg]".into(),
            log_y: true,
            x_range: Some((0.0, 1.0)),
            series,
        }],
    }
}
