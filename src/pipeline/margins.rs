//! `study margins`: the largest control period and computation delay at which each
//! controller of the paper scenarios stays stable and within its steady-state spec
//! (docs/sampled_data.md). Writes `margins/margins.json` (per controller
//! `max_stable_period_s`, `max_stable_delay_s`, the spec, the margins per reference and
//! every point), `margins/margins.md` (the table) and `margins/margins.png`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::{refs, Outcome};
use crate::present::figures::{self, colour, Figure, Panel, Series};
use crate::study::margins::{margins, ControllerMargins, Grid};
use crate::util::error::Result;
use crate::util::output::Staging;

use super::LoadOptions;

/// Options of `study margins`.
#[derive(Debug, Clone)]
pub struct MarginsOptions {
    /// Folder holding paper_step.toml and paper_sine.toml.
    pub scenarios: PathBuf,
    pub quick: bool,
    pub threads: Option<usize>,
    pub force: bool,
}

/// `cobot-track study margins`: runs the sweep and writes `out/margins/`; the scenarios'
/// model files are loaded with `load`.
pub fn study_margins(out: &Path, opts: &MarginsOptions, load: &LoadOptions) -> Result<Outcome> {
    if let Some(t) = opts.threads {
        crate::util::fsguard::cap_threads(t)?;
    }
    let inputs = vec![opts.scenarios.clone()];
    let staging = Staging::create(out, opts.force, "study margins", &refs(&inputs))?;
    let grid = Grid::new(opts.quick);
    let md = write_margins(&staging, &opts.scenarios, &grid, opts.threads, load)?;
    let dir = staging.commit()?;
    out!("{md}");
    outln!("wrote {}", dir.join("margins").display());
    Ok(Outcome::Done)
}

/// Runs the margins sweep of the paper scenarios in `scenarios` and writes margins/ into
/// `staging`; returns the table.
pub(crate) fn write_margins(
    staging: &Staging,
    scenarios: &Path,
    grid: &Grid,
    threads: Option<usize>,
    load: &LoadOptions,
) -> Result<String> {
    let m = margins(scenarios, grid, threads, load)?;
    staging.write(
        "margins/margins.json",
        serde_json::to_string_pretty(&m)? + "\n",
    )?;
    let md = table(&m, grid);
    staging.write("margins/margins.md", &md)?;
    let (png, svg) = figures::render(&figure(&m))?;
    staging.write("margins/margins.png", &png)?;
    staging.write("margins/margins.svg", svg)?;
    Ok(md)
}

fn ms(v: Option<f64>) -> String {
    match v {
        Some(x) => format!("{} ms", sig(x * 1000.0)),
        None => "none (fails at the base)".into(),
    }
}

fn sig(x: f64) -> String {
    let s = format!("{x:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The table: margins per controller (worst over the references, then per reference), the
/// spec, and the error at every swept point.
pub fn table(m: &BTreeMap<String, ControllerMargins>, grid: &Grid) -> String {
    let mut s = String::from(
        "| controller | max stable period | max stable delay | step: period, delay | sine: period, delay | without divergence: period, delay | spec (steady-state max abs e) |\n|---|---|---|---|---|---|---|\n",
    );
    for (name, c) in m {
        let per = |r: &str| {
            c.per_reference.get(r).map_or("-".to_string(), |x| {
                format!(
                    "{}, {}",
                    ms(x.max_stable_period_s),
                    ms(x.max_stable_delay_s)
                )
            })
        };
        let specs: Vec<String> = c
            .spec_deg
            .iter()
            .map(|(r, v)| format!("{r} {} deg", sig4(*v)))
            .collect();
        s.push_str(&format!(
            "| {name} | {} | {} | {} | {} | {}, {} | {}: {} |\n",
            ms(c.max_stable_period_s),
            ms(c.max_stable_delay_s),
            per("step"),
            per("sine"),
            ms(c.max_period_without_divergence_s),
            ms(c.max_delay_without_divergence_s),
            c.spec,
            specs.join(", ")
        ));
    }
    for (axis, values) in [("period", &grid.periods_s), ("delay", &grid.delays_s)] {
        s.push_str(&format!(
            "\nSteady-state max |e| [deg], worst joint, against the {axis} ({}; `div` = diverged, `*` = outside the spec):\n\n| controller | reference |",
            if axis == "period" { "no delay" } else { "at the base period" }
        ));
        for v in values.iter() {
            s.push_str(&format!(" {} ms |", sig(v * 1000.0)));
        }
        s.push_str("\n|---|---|");
        s.push_str(&"---|".repeat(values.len()));
        s.push('\n');
        for (name, c) in m {
            for r in c.per_reference.keys() {
                s.push_str(&format!("| {name} | {r} |"));
                for p in c
                    .points
                    .iter()
                    .filter(|p| p.axis == axis && &p.reference == r)
                {
                    let cell = match p.ss_max_abs_deg {
                        None => "div".to_string(),
                        Some(e) => format!("{}{}", sig4(e), if p.passes { "" } else { "*" }),
                    };
                    s.push_str(&format!(" {cell} |"));
                }
                s.push('\n');
            }
        }
    }
    s
}

fn sig4(x: f64) -> String {
    format!("{x:.4}")
}

/// Steady-state error against period and against delay: one curve per controller and
/// reference (step solid, sine dashed); diverged points are left out.
pub fn figure(m: &BTreeMap<String, ControllerMargins>) -> Figure {
    let panel = |axis: &str, label: &str| {
        let mut series = Vec::new();
        for (name, c) in m {
            for (r, dashed) in [("step", false), ("sine", true)] {
                let points: Vec<(f64, f64)> = c
                    .points
                    .iter()
                    .filter(|p| p.axis == axis && p.reference == r)
                    .filter_map(|p| {
                        let x = if axis == "period" {
                            p.period_s
                        } else {
                            p.delay_s
                        };
                        p.ss_max_abs_deg
                            .filter(|e| *e > 0.0)
                            .map(|e| (x * 1000.0, e))
                    })
                    .collect();
                series.push(Series {
                    label: format!("{name} {r}"),
                    colour: colour(name),
                    dashed,
                    points,
                });
            }
        }
        Panel {
            title: format!(
                "steady-state max |e| against the {label} (step solid, sine dashed; diverged runs left out)"
            ),
            x_label: format!("{label} [ms]"),
            y_label: "max |e| [deg]".into(),
            log_y: true,
            x_range: None,
            series,
        }
    };
    Figure {
        title: "Sampled-data margins".into(),
        panels: vec![
            panel("period", "control period"),
            panel("delay", "computation delay"),
        ],
    }
}
