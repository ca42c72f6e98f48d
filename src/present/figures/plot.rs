//! Series, panels and figures, and their rendering to PNG and SVG.

use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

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
pub(super) fn decimate(p: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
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

pub(super) fn series(name: &str, pts: Vec<(f64, f64)>) -> Series {
    Series {
        label: name.to_string(),
        colour: colour(name),
        dashed: false,
        points: pts,
    }
}
