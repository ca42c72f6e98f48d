//! The figures of a scenario run: step response, tracking with its zoom, tracking, error and
//! input, the Lyapunov function.

use crate::closed_loop::JointUnit;
use crate::scenario::ControllerRun;

use super::plot::{series, Figure, Panel, Series};

/// Joint j's positions and errors in its display unit (deg or mm), with the unit.
fn display(r: &ControllerRun, j: usize) -> (f64, &'static str) {
    let u = r.log.unit(j);
    (u.display_scale(), u.display())
}

/// The display unit of joint j in a set of runs.
fn unit_of(runs: &[ControllerRun], j: usize) -> &'static str {
    runs.first().map_or("deg", |r| display(r, j).1)
}

/// The force unit of joint j in a set of runs.
fn force_of(runs: &[ControllerRun], j: usize) -> &'static str {
    runs.first()
        .map_or(JointUnit::Angle, |r| r.log.unit(j))
        .force()
}

/// One series per run: `f` gives a run's y values, plotted against its time.
fn per_run(runs: &[ControllerRun], f: impl Fn(&ControllerRun) -> Vec<f64>) -> Vec<Series> {
    runs.iter()
        .map(|r| series(&r.name, r.log.t.iter().copied().zip(f(r)).collect()))
        .collect()
}

fn reference_series(r: &ControllerRun, j: usize) -> Series {
    let mut s = series(
        "reference",
        r.log
            .t
            .iter()
            .zip(r.log.joint(&r.log.q_ref, j))
            .map(|(t, q)| (*t, q * display(r, j).0))
            .collect(),
    );
    s.dashed = true;
    s
}

fn tracking_panel(
    runs: &[ControllerRun],
    j: usize,
    title: String,
    x_range: Option<(f64, f64)>,
) -> Panel {
    let mut s = per_run(runs, |r| {
        let k = display(r, j).0;
        r.log.joint(&r.log.q, j).map(|q| q * k).collect()
    });
    // The reference is drawn last, on top: a controller that tracks it would hide it.
    if let Some(first) = runs.first() {
        s.push(reference_series(first, j));
    }
    Panel {
        title,
        x_label: "time [s]".into(),
        y_label: format!("q{} [{}]", j + 1, unit_of(runs, j)),
        log_y: false,
        x_range,
        series: s,
    }
}

/// Step response of joint `j`, every controller with the reference (paper Figs. 2-3).
pub(crate) fn step_response(runs: &[ControllerRun], j: usize) -> Figure {
    Figure {
        title: format!("Step response, joint {}", j + 1),
        panels: vec![tracking_panel(
            runs,
            j,
            format!("joint {} angle", j + 1),
            None,
        )],
    }
}

/// Tracking of joint `j` with an enlarged steady-state window (paper Figs. 4-5): the whole
/// run, and the tracking error over the last `window` seconds.
pub(crate) fn tracking_with_zoom(runs: &[ControllerRun], j: usize, window: f64) -> Figure {
    let t_end = runs
        .iter()
        .filter_map(|r| r.log.t.last())
        .fold(0.0f64, |a, b| a.max(*b));
    let zoom = Some((t_end - window, t_end));
    let t0 = t_end - window;
    let err = Panel {
        title: format!("enlarged: the last {window} s, |tracking error| on a log scale"),
        x_label: "time [s]".into(),
        y_label: format!("|e{}| [{}]", j + 1, unit_of(runs, j)),
        log_y: true,
        x_range: zoom,
        series: runs
            .iter()
            .map(|r| {
                let pts = r
                    .log
                    .t
                    .iter()
                    .zip(r.log.error(j))
                    .filter(|(t, _)| **t >= t0);
                let k = display(r, j).0;
                series(&r.name, pts.map(|(t, e)| (*t, (e * k).abs())).collect())
            })
            .collect(),
    };
    Figure {
        title: format!("Tracking, joint {}", j + 1),
        panels: vec![
            tracking_panel(runs, j, format!("joint {} angle", j + 1), None),
            err,
        ],
    }
}

/// Tracking, error and control input of joint `j` in stacked panels (paper Figs. 9-10).
pub(crate) fn tracking_error_input(runs: &[ControllerRun], j: usize) -> Figure {
    let err = Panel {
        title: "tracking error".into(),
        x_label: "time [s]".into(),
        y_label: format!("e{} [{}]", j + 1, unit_of(runs, j)),
        log_y: false,
        x_range: None,
        series: per_run(runs, |r| {
            let k = display(r, j).0;
            r.log.error(j).into_iter().map(|e| e * k).collect()
        }),
    };
    let input = Panel {
        title: "control input (applied torque)".into(),
        x_label: "time [s]".into(),
        y_label: format!("tau{} [{}]", j + 1, force_of(runs, j).replace('_', " ")),
        log_y: false,
        x_range: None,
        series: per_run(runs, |r| r.log.joint(&r.log.tau, j).collect()),
    };
    Figure {
        title: format!("Joint {}: tracking, error, control input", j + 1),
        panels: vec![tracking_panel(runs, j, "tracking".into(), None), err, input],
    }
}

/// The Lyapunov function V(t) of paper Eq. 30 for the controllers that define it.
pub fn lyapunov(runs: &[ControllerRun]) -> Option<Figure> {
    let s: Vec<Series> = runs
        .iter()
        .filter(|r| r.log.lyapunov.iter().any(|v| v.is_some()))
        .map(|r| {
            series(
                &r.name,
                r.log
                    .t
                    .iter()
                    .zip(&r.log.lyapunov)
                    .filter_map(|(t, v)| v.map(|v| (*t, v)))
                    .collect(),
            )
        })
        .collect();
    (!s.is_empty()).then(|| Figure {
        title: "Lyapunov function V = 1/2 s^T H s + 1/2 e^T (Kp + S Kd) e".into(),
        panels: vec![Panel {
            title: "V along the run".into(),
            x_label: "time [s]".into(),
            y_label: "V [J]".into(),
            log_y: true,
            x_range: None,
            series: s,
        }],
    })
}

/// The figures of one scenario run: `(file name, figure)`.
pub(crate) fn run_figures(
    runs: &[ControllerRun],
    is_step: bool,
    window: f64,
) -> Vec<(String, Figure)> {
    let n = runs.first().map(|r| r.log.n).unwrap_or(0);
    let mut out = Vec::new();
    for j in 0..n {
        if is_step {
            out.push((format!("step_joint{}", j + 1), step_response(runs, j)));
        } else {
            out.push((
                format!("tracking_joint{}", j + 1),
                tracking_with_zoom(runs, j, window),
            ));
        }
        out.push((
            format!("panels_joint{}", j + 1),
            tracking_error_input(runs, j),
        ));
    }
    if let Some(f) = lyapunov(runs) {
        out.push(("lyapunov".into(), f));
    }
    out
}
