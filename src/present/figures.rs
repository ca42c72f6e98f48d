//! Figures (PNG and SVG) of runs and of learning: the counterparts of the paper's Figs. 1-5
//! and 9-10, plus gains vs iteration and the Lyapunov function V(t).
//!
//! A [`Figure`] is a stack of [`Panel`]s sharing the x axis; every panel has units on both
//! axes and a legend. Each controller keeps one colour in every figure ([`colour`]).

use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::closed_loop::JointUnit;
use crate::learning::LearnRow;
use crate::scenario::ControllerRun;
use crate::sweep::SampleRow;
use crate::util::error::{Error, Result};

/// One curve.
#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub colour: RGBColor,
    pub dashed: bool,
    pub points: Vec<(f64, f64)>,
}

/// One set of axes.
#[derive(Debug, Clone)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub log_y: bool,
    /// Shown x range (default: the data's).
    pub x_range: Option<(f64, f64)>,
    pub series: Vec<Series>,
}

/// Panels stacked vertically.
#[derive(Debug, Clone)]
pub struct Figure {
    pub title: String,
    pub panels: Vec<Panel>,
}

/// The fixed colour of a controller (the reference is black).
pub fn colour(name: &str) -> RGBColor {
    match name {
        "reference" => RGBColor(0, 0, 0),
        "PD" => RGBColor(214, 39, 40),
        "PDR" => RGBColor(31, 119, 180),
        "PDRF" => RGBColor(44, 160, 44),
        "CT" => RGBColor(148, 103, 189),
        other => {
            const MORE: [RGBColor; 6] = [
                RGBColor(255, 127, 14),
                RGBColor(140, 86, 75),
                RGBColor(227, 119, 194),
                RGBColor(127, 127, 127),
                RGBColor(188, 189, 34),
                RGBColor(23, 190, 207),
            ];
            let h = other
                .bytes()
                .fold(7u32, |h, b| h.wrapping_mul(31).wrapping_add(b as u32));
            MORE[h as usize % MORE.len()]
        }
    }
}

const FONT_PATHS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

/// Registers the system's DejaVu Sans for bitmap text once (Debian: fonts-dejavu-core).
fn ensure_font() -> Result<()> {
    static FONT: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let bytes = FONT_PATHS
            .iter()
            .find_map(|p| std::fs::read(p).ok())
            .ok_or_else(|| {
                format!(
                    "no DejaVu Sans font found (looked in {}); install fonts-dejavu-core",
                    FONT_PATHS.join(", ")
                )
            })?;
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| "the DejaVu Sans font could not be read".to_string())
    })
    .clone()
    .map_err(Error::Model)
}

/// Keeps at most `max` points (evenly spaced, the last one always kept).
fn decimate(p: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
    if p.len() <= max {
        return p.to_vec();
    }
    let stride = p.len().div_ceil(max);
    let mut out: Vec<(f64, f64)> = p.iter().step_by(stride).copied().collect();
    if let Some(last) = p.last() {
        if out.last() != Some(last) {
            out.push(*last);
        }
    }
    out
}

fn plot_err<E: std::fmt::Display>(e: E) -> Error {
    Error::Model(format!("drawing a figure: {e}"))
}

fn bounds(panel: &Panel) -> ((f64, f64), (f64, f64)) {
    let pts = panel.series.iter().flat_map(|s| s.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    let xr = panel.x_range;
    for &(x, y) in pts {
        if !(x.is_finite() && y.is_finite()) || (panel.log_y && y <= 0.0) {
            continue;
        }
        if let Some((a, b)) = xr {
            if x < a || x > b {
                continue;
            }
        }
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        return (
            (0.0, 1.0),
            if panel.log_y { (0.1, 1.0) } else { (0.0, 1.0) },
        );
    }
    let (x0, x1) = xr.unwrap_or((x0, x1));
    let (x0, x1) = if x1 > x0 {
        (x0, x1)
    } else {
        (x0 - 0.5, x0 + 0.5)
    };
    if panel.log_y {
        let (a, b) = if y1 > y0 {
            (y0, y1)
        } else {
            (y0 * 0.5, y0 * 2.0)
        };
        ((x0, x1), (a / 1.5, b * 1.5))
    } else {
        let pad = if y1 > y0 {
            0.06 * (y1 - y0)
        } else {
            y0.abs().max(1e-9) * 0.1
        };
        ((x0, x1), (y0 - pad, y1 + pad))
    }
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, panel: &Panel) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let ((x0, x1), (y0, y1)) = bounds(panel);
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(&panel.title, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(70);
    macro_rules! finish {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(panel.x_label.as_str())
                .y_desc(panel.y_label.as_str())
                .label_style(("sans-serif", 13))
                .axis_desc_style(("sans-serif", 14))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .map_err(plot_err)?;
            for s in &panel.series {
                let pts: Vec<(f64, f64)> = decimate(&s.points, 2500)
                    .into_iter()
                    .filter(|(x, y)| x.is_finite() && y.is_finite() && (!panel.log_y || *y > 0.0))
                    .collect();
                let style = ShapeStyle::from(s.colour).stroke_width(2);
                let c = s.colour;
                let anno = if s.dashed {
                    chart
                        .draw_series(DashedLineSeries::new(pts, 8, 5, style))
                        .map_err(plot_err)?
                } else {
                    chart
                        .draw_series(LineSeries::new(pts, style))
                        .map_err(plot_err)?
                };
                // A series without a label (a quartile beside its median) stays out of the
                // legend.
                if !s.label.is_empty() {
                    anno.label(s.label.as_str()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
                }
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(180, 180, 180))
                .label_font(("sans-serif", 13))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(plot_err)?;
        }};
    }
    if panel.log_y {
        finish!(builder
            .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
            .map_err(plot_err)?);
    } else {
        finish!(builder
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(plot_err)?);
    }
    Ok(())
}

fn draw_figure<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, fig: &Figure) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(plot_err)?;
    let area = root
        .titled(&fig.title, ("sans-serif", 22))
        .map_err(plot_err)?;
    let rows = area.split_evenly((fig.panels.len().max(1), 1));
    for (panel, a) in fig.panels.iter().zip(rows.iter()) {
        draw_panel(a, panel)?;
    }
    root.present().map_err(plot_err)
}

/// Pixel size of a figure with `panels` stacked panels.
fn size(panels: usize) -> (u32, u32) {
    (1000, 60 + 340 * panels.max(1) as u32)
}

/// Renders a figure to PNG bytes and SVG text.
pub fn render(fig: &Figure) -> Result<(Vec<u8>, String)> {
    ensure_font()?;
    let (w, h) = size(fig.panels.len());
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    draw_figure(
        BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area(),
        fig,
    )?;
    let mut png_bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut png_bytes, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(plot_err)?;
        wr.write_image_data(&rgb).map_err(plot_err)?;
    }
    let mut svg = String::new();
    draw_figure(
        SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area(),
        fig,
    )?;
    Ok((png_bytes, svg))
}

fn series(name: &str, pts: Vec<(f64, f64)>) -> Series {
    Series {
        label: name.to_string(),
        colour: colour(name),
        dashed: false,
        points: pts,
    }
}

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
pub fn step_response(runs: &[ControllerRun], j: usize) -> Figure {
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
pub fn tracking_with_zoom(runs: &[ControllerRun], j: usize, window: f64) -> Figure {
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
pub fn tracking_error_input(runs: &[ControllerRun], j: usize) -> Figure {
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

/// Learning cost vs iteration (paper Fig. 1).
pub fn learning_cost(rows: &[LearnRow], log_y: bool) -> Figure {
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

/// The figures of one scenario run: `(file name, figure)`.
pub fn run_figures(runs: &[ControllerRun], is_step: bool, window: f64) -> Vec<(String, Figure)> {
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
pub fn phi_norm_with_bound(scenario: &str, curves: &[PhiCurve]) -> Figure {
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

#[cfg(test)]
mod tests {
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
