//! Figures (PNG and SVG) of runs and of learning: the counterparts of the paper's Figs. 1-5
//! and 9-10, plus gains vs iteration and the Lyapunov function V(t).
//!
//! A [`Figure`] is a stack of [`Panel`]s sharing the x axis; every panel has units on both
//! axes and a legend. Each controller keeps one colour in every figure ([`colour`]).

mod bound;
mod learning;
mod plot;
mod run;
mod sweep;

pub use bound::kappa_sweep;
pub(crate) use bound::{phi_norm_with_bound, PhiCurve};
pub(crate) use learning::learning_cost;
pub use learning::{gains, pareto};
pub use plot::{colour, render};
pub(crate) use plot::{Figure, Panel, Series};
pub use run::lyapunov;
pub(crate) use run::{run_figures, step_response, tracking_error_input, tracking_with_zoom};
pub use sweep::sweep_ss_error;

#[cfg(test)]
mod tests {
    use super::plot::{decimate, series};
    use super::*;

    #[test]
    fn controllers_keep_their_colours_and_decimation_keeps_the_ends() {
        assert_eq!(colour("PDRF"), colour("PDRF"));
        assert_ne!(colour("PD"), colour("PDR"));
        let p: Vec<(f64, f64)> = (0..10001).map(|k| (k as f64, 0.0)).collect();
        let d = decimate(&p, 2500);
        assert!(d.len() <= 2501 && d[0] == p[0] && d.last() == p.last());
    }

    #[test]
    fn a_figure_renders_to_png_and_svg() {
        let fig = Figure {
            title: "t".into(),
            panels: vec![Panel {
                title: "p".into(),
                x_label: "x [s]".into(),
                y_label: "y [m]".into(),
                log_y: true,
                x_range: None,
                series: vec![series(
                    "PD",
                    (1..100).map(|k| (k as f64, 1.0 / k as f64)).collect(),
                )],
            }],
        };
        let (png_bytes, svg) = render(&fig).unwrap();
        assert_eq!(&png_bytes[1..4], b"PNG");
        assert!(svg.contains("<svg") && svg.contains("x [s]") && svg.contains("PD"));
    }

    #[test]
    fn the_pareto_figure_has_one_cross_per_rho() {
        let fig = pareto(&[
            (0.1, 1500.0, 0.02),
            (0.0, 2000.0, 0.005),
            (1.0, 1200.0, 0.3),
        ]);
        let s = &fig.panels[0].series;
        assert_eq!(s.len(), 4);
        assert_eq!(s[1].label, "rho = 0");
        assert_eq!(
            s[0].points[0],
            (2000.0, 0.005),
            "joined in the order of rho"
        );
        let (_, svg) = render(&fig).unwrap();
        assert!(svg.contains("rho = 0.1"));
    }
}
