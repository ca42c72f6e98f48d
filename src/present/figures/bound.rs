//! The figures of the bound command's kappa sweep.

use plotters::prelude::*;

use super::plot::{Figure, Panel, Series};

/// One run of the bound command's kappa sweep: `‖phi(t)‖`, the predicted ultimate bound and
/// the measured final norm.
#[derive(Debug, Clone)]
pub struct PhiCurve {
    pub kappa: f64,
    pub norm: Vec<(f64, f64)>,
    pub predicted: f64,
    pub measured: f64,
}

/// The colour of the k-th kappa of a sweep.
fn sweep_colour(k: usize) -> RGBColor {
    const C: [RGBColor; 6] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
    ];
    C[k % C.len()]
}

/// `‖phi(t)‖` of PDR with the derived bound for each kappa, with the predicted ultimate
/// bound as a dashed line of the same colour (log y).
pub(crate) fn phi_norm_with_bound(scenario: &str, curves: &[PhiCurve]) -> Figure {
    let mut series = Vec::new();
    for (k, c) in curves.iter().enumerate() {
        let colour = sweep_colour(k);
        let (t0, t1) = (
            c.norm.first().map_or(0.0, |p| p.0),
            c.norm.last().map_or(1.0, |p| p.0),
        );
        series.push(Series {
            label: format!("kappa = {}", c.kappa),
            colour,
            dashed: false,
            points: c.norm.clone(),
        });
        series.push(Series {
            label: format!("predicted bound, kappa = {}", c.kappa),
            colour,
            dashed: true,
            points: vec![(t0, c.predicted), (t1, c.predicted)],
        });
    }
    Figure {
        title: format!(
            "{scenario}: ‖phi‖ = sqrt(‖e‖^2 + ‖e_dot‖^2) against the predicted ultimate bound"
        ),
        panels: vec![Panel {
            title: "PDR with the derived bound".into(),
            x_label: "time [s]".into(),
            y_label: "‖phi‖ [rad, rad/s]".into(),
            log_y: true,
            x_range: None,
            series,
        }],
    }
}

/// Predicted ultimate bound and measured final `‖phi‖` against kappa (log-log).
pub fn kappa_sweep(scenario: &str, curves: &[PhiCurve]) -> Figure {
    let pts = |f: fn(&PhiCurve) -> f64| -> Vec<(f64, f64)> {
        curves.iter().map(|c| (c.kappa.log10(), f(c))).collect()
    };
    Figure {
        title: format!("{scenario}: ultimate bound against kappa"),
        panels: vec![Panel {
            title: "PDR with the derived bound".into(),
            x_label: "log10 kappa [kappa in s/(N m rad)]".into(),
            y_label: "‖phi‖ [rad, rad/s]".into(),
            log_y: true,
            x_range: None,
            series: vec![
                Series {
                    label: "predicted ultimate bound (Eqs. 42-47)".into(),
                    colour: RGBColor(0, 0, 0),
                    dashed: true,
                    points: pts(|c| c.predicted),
                },
                Series {
                    label: "measured max ‖phi‖ over the final window".into(),
                    colour: RGBColor(31, 119, 180),
                    dashed: false,
                    points: pts(|c| c.measured),
                },
            ],
        }],
    }
}
