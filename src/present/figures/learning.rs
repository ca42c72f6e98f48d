//! The figures of learning: cost and gains vs iteration, the Pareto front of a price of
//! effort.

use plotters::prelude::*;

use crate::learning::LearnRow;

use super::plot::{colour, series, Figure, Panel, Series};

/// Learning cost vs iteration (paper Fig. 1).
pub(crate) fn learning_cost(rows: &[LearnRow], log_y: bool) -> Figure {
    Figure {
        title: "Learning cost".into(),
        panels: vec![Panel {
            title: "cost Q per iteration".into(),
            x_label: "iteration".into(),
            y_label: "Q [rad^2 s]".into(),
            log_y,
            x_range: None,
            series: vec![series(
                "PDRF",
                rows.iter().map(|r| (r.iteration as f64, r.cost)).collect(),
            )],
        }],
    }
}

/// Every learned gain vs iteration (log axis).
pub fn gains(rows: &[LearnRow]) -> Figure {
    let n = rows.first().map(|r| r.gains.len()).unwrap_or(0);
    let names: Vec<String> = (0..n)
        .map(|i| format!("{}{}", if i % 2 == 0 { "kp" } else { "kd" }, i / 2 + 1))
        .collect();
    let palette = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
    ];
    let s = (0..n)
        .map(|i| Series {
            label: names[i].clone(),
            colour: palette[i % palette.len()],
            dashed: i % 2 == 1,
            points: rows
                .iter()
                .map(|r| (r.iteration as f64, r.gains[i]))
                .collect(),
        })
        .collect();
    Figure {
        title: "Gains during learning (with dither)".into(),
        panels: vec![Panel {
            title: "gains per iteration".into(),
            x_label: "iteration".into(),
            y_label: "gain [N m/rad, N m s/rad]".into(),
            log_y: true,
            x_range: None,
            series: s,
        }],
    }
}

/// The Pareto front of learning with a price of effort: the learned gains' tracking cost
/// against their effort, one point (a cross) per `rho`, joined in the order of `rho`.
/// `points` are `(rho, effort, tracking)`.
pub fn pareto(points: &[(f64, f64, f64)]) -> Figure {
    let mut sorted = points.to_vec();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (x0, x1) = sorted
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
    let span = if x1 > x0 { x1 - x0 } else { x1.abs().max(1e-9) };
    let dx = 0.012 * span;
    let mut series_all = vec![Series {
        label: "learned gains, in the order of rho".into(),
        colour: RGBColor(127, 127, 127),
        dashed: true,
        points: sorted.iter().map(|p| (p.1, p.2)).collect(),
    }];
    for (rho, e, q) in &sorted {
        let label = format!("rho = {rho}");
        let f = 1.06;
        series_all.push(Series {
            colour: colour(&label),
            label,
            dashed: false,
            points: vec![
                (e - dx, q / f),
                (e + dx, q * f),
                (*e, *q),
                (e - dx, q * f),
                (e + dx, q / f),
            ],
        });
    }
    Figure {
        title: "Tracking against effort: learning with a price of effort rho".into(),
        panels: vec![Panel {
            title: "final gains, without dither, on the learning plants".into(),
            x_label: "effort, integral of tau^2 [N^2 m^2 s]".into(),
            y_label: "tracking cost Q [rad^2 s]".into(),
            log_y: true,
            x_range: Some((x0 - 0.08 * span, x1 + 0.08 * span)),
            series: series_all,
        }],
    }
}
