//! Sampled-data margins (docs/sampled_data.md): how far the control period and the
//! computation delay can grow before a controller of the paper scenarios diverges or leaves
//! its steady-state spec, and the "hardware-like" variant of a scenario.
//!
//! Per controller and reference, the period is swept at no delay and the delay at the base
//! period (the scenario's own); a point passes when the run neither diverges nor leaves
//! the spec: max |e| over the steady-state window, worst joint, at most `spec_deg`. The spec
//! is the paper's 0.05 deg (section 4.2.2) for PDRF; the paper states none for PD, PDR (at
//! its nominal gains) and computed torque, so theirs is twice their own steady-state max |e|
//! at the base timing ("no more than doubled by the sampling"). Beside these, the largest
//! values up to which no run diverges (whatever its error) are reported too. The margin is the largest swept value up to
//! which every point passes; the controller's is the worst over the references.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::controller::ControllerConfig;
use crate::config::load::LoadOptions;
use crate::config::plant::{EncoderCounts, VelocitySource};
use crate::config::scenario::ScenarioConfig;
use crate::scenario::Scenario;
use crate::util::error::{Error, Result};

/// The paper's steady-state bound [deg] (section 4.2.2, Figs. 9-10).
pub(crate) const PAPER_SPEC_DEG: f64 = 0.05;

/// The bundled paper scenarios the study runs: (reference name, file).
pub(crate) const PAPER_SCENARIOS: [(&str, &str); 2] =
    [("step", "paper_step.toml"), ("sine", "paper_sine.toml")];

/// The "hardware-like" variant of a scenario: 1 kHz control (the physics timestep must
/// divide 1 ms), a one-sample computation delay (1 ms), 2^17 counts per revolution (per
/// metre on a slide) and the velocity differentiated from the quantised position through a
/// first-order low-pass at 100 Hz. The cut-off: a fifth of the 500 Hz Nyquist rate (so the
/// filter's own phase lag at a 10 rad/s loop bandwidth is under 1 deg), and high enough that
/// the quantisation noise of the difference (resolution / T = 0.048 rad/s per count at
/// 1 kHz) is attenuated by the filter's averaging over about 1.6 samples.
pub fn hardware_like(cfg: &ScenarioConfig) -> ScenarioConfig {
    let mut c = cfg.clone();
    c.plant.control_period = Some(0.001);
    c.plant.sampling.delay = Some(0.001);
    c.plant.sampling.encoder_counts = Some(EncoderCounts::All(131072.0));
    c.plant.sampling.velocity = VelocitySource::Filtered;
    c.plant.sampling.velocity_cutoff_hz = Some(HARDWARE_CUTOFF_HZ);
    if let Some(s) = c.plant.perturbation.sensor_noise.as_mut() {
        // The velocity is derived, so it carries no noise of its own.
        s.qd_std.clear();
    }
    c
}

/// Cut-off of [`hardware_like`]'s velocity filter [Hz].
pub(crate) const HARDWARE_CUTOFF_HZ: f64 = 100.0;

/// The grid of the study.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Grid {
    /// Control periods [s], swept at no delay.
    pub periods_s: Vec<f64>,
    /// Delays [s], swept at the scenario's own period.
    pub delays_s: Vec<f64>,
}

impl Grid {
    /// The full grid (13 periods of 1-50 ms, 13 delays of 0-20 ms) or `--quick`'s (3 each).
    pub fn new(quick: bool) -> Self {
        if quick {
            Grid {
                periods_s: vec![0.001, 0.005, 0.01],
                delays_s: vec![0.0, 0.002, 0.01],
            }
        } else {
            Grid {
                periods_s: ms(&[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 15, 20, 50]),
                delays_s: ms(&[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 15, 20]),
            }
        }
    }
}

fn ms(v: &[u32]) -> Vec<f64> {
    v.iter().map(|&k| k as f64 / 1000.0).collect()
}

/// One run of the study.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Point {
    pub reference: String,
    /// `period` or `delay`.
    pub axis: String,
    pub period_s: f64,
    pub delay_s: f64,
    /// Steady-state max |e| of the worst joint [deg]; null when diverged.
    pub ss_max_abs_deg: Option<f64>,
    /// Why the run stopped early, if it did.
    pub diverged: Option<String>,
    pub passes: bool,
}

/// A controller's margins.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ControllerMargins {
    /// Largest swept period up to which every point passes, worst over the references
    /// (null: even the base fails).
    pub max_stable_period_s: Option<f64>,
    /// Likewise for the delay at the base period.
    pub max_stable_delay_s: Option<f64>,
    /// Largest swept period up to which no run diverges, worst over the references.
    pub max_period_without_divergence_s: Option<f64>,
    /// Largest swept delay up to which no run diverges, worst over the references.
    pub max_delay_without_divergence_s: Option<f64>,
    /// The steady-state spec per reference [deg].
    pub spec_deg: BTreeMap<String, f64>,
    /// Where the spec comes from.
    pub spec: String,
    /// The margins per reference.
    pub per_reference: BTreeMap<String, ReferenceMargins>,
    pub points: Vec<Point>,
}

/// Margins on one reference.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ReferenceMargins {
    pub max_stable_period_s: Option<f64>,
    pub max_stable_delay_s: Option<f64>,
    pub max_period_without_divergence_s: Option<f64>,
    pub max_delay_without_divergence_s: Option<f64>,
}

/// One job of the sweep.
#[derive(Debug, Clone)]
struct Job {
    reference: usize,
    controller: usize,
    axis: &'static str,
    period: f64,
    delay: f64,
}

/// A loaded paper scenario.
struct Paper {
    name: String,
    cfg: ScenarioConfig,
    dir: PathBuf,
}

/// Runs controller `k` of `cfg` at one period and delay: (steady-state max |e| of the worst
/// joint [deg], divergence).
fn run_point(
    cfg: &ScenarioConfig,
    dir: &Path,
    k: usize,
    period: f64,
    delay: f64,
) -> Result<(Option<f64>, Option<String>)> {
    let mut c = cfg.clone();
    c.controllers = vec![cfg.controllers[k].clone()];
    c.plant.control_period = Some(period);
    c.plant.sampling.delay = (delay > 0.0).then_some(delay);
    let mut sc: Scenario = c.build(dir)?;
    let run = sc.run_controller(0)?;
    if let Some(d) = run.diverged {
        return Ok((None, Some(format!("at t = {:.4} s: {}", d.time, d.reason))));
    }
    let worst = run
        .metrics
        .iter()
        .map(|m| m.ss_max_abs_deg)
        .fold(0.0f64, f64::max);
    if !worst.is_finite() {
        return Ok((None, Some("non-finite steady-state error".into())));
    }
    Ok((Some(worst), None))
}

/// The largest value up to which every point passes (points in sweep order).
fn margin(points: &[&Point], value: impl Fn(&Point) -> f64) -> Option<f64> {
    margin_by(points, |p| p.passes, value)
}

/// The largest value up to which every point is `ok`.
fn margin_by(
    points: &[&Point],
    ok: impl Fn(&Point) -> bool,
    value: impl Fn(&Point) -> f64,
) -> Option<f64> {
    let mut best = None;
    for p in points {
        if !ok(p) {
            break;
        }
        best = Some(value(p));
    }
    best
}

fn worst(a: Option<Option<f64>>, b: Option<f64>) -> Option<Option<f64>> {
    Some(match (a, b) {
        (None, b) => b,
        (Some(None), _) | (_, None) => None,
        (Some(Some(x)), Some(y)) => Some(x.min(y)),
    })
}

/// Runs the study on the paper scenarios in `scenarios`, with at most `threads` worker
/// threads (the numbers do not depend on the count: each run builds its own plant); their
/// model files are loaded with `load`.
pub fn margins(
    scenarios: &Path,
    grid: &Grid,
    threads: Option<usize>,
    load: &LoadOptions,
) -> Result<BTreeMap<String, ControllerMargins>> {
    let papers: Vec<Paper> = PAPER_SCENARIOS
        .iter()
        .map(|(name, file)| {
            let (mut cfg, dir) = ScenarioConfig::load(&scenarios.join(file))?;
            cfg.load = load.clone();
            Ok(Paper {
                name: name.to_string(),
                cfg,
                dir,
            })
        })
        .collect::<Result<_>>()?;
    let mut jobs = Vec::new();
    for (r, p) in papers.iter().enumerate() {
        let base = p.cfg.plant.control_period.unwrap_or(0.001);
        for k in 0..p.cfg.controllers.len() {
            for &period in &grid.periods_s {
                jobs.push(Job {
                    reference: r,
                    controller: k,
                    axis: "period",
                    period,
                    delay: 0.0,
                });
            }
            for &delay in &grid.delays_s {
                jobs.push(Job {
                    reference: r,
                    controller: k,
                    axis: "delay",
                    period: base,
                    delay,
                });
            }
        }
    }
    let results = run_jobs(&papers, &jobs, threads)?;
    Ok(judge(&papers, &jobs, &results))
}

type PointResult = (Option<f64>, Option<String>);

fn run_jobs(papers: &[Paper], jobs: &[Job], threads: Option<usize>) -> Result<Vec<PointResult>> {
    use rayon::prelude::*;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| Error::msg(format!("starting the worker threads: {e}")))?;
    let total = jobs.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    pool.install(|| {
        jobs.par_iter()
            .map(|j| {
                let p = &papers[j.reference];
                let r = run_point(&p.cfg, &p.dir, j.controller, j.period, j.delay)?;
                let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                outln!(
                    "[{k}/{total}] {} {}: period {} s, delay {} s: {}",
                    p.name,
                    p.cfg.controllers[j.controller].name(),
                    j.period,
                    j.delay,
                    match &r {
                        (Some(e), _) => format!("steady-state max |e| {e:.4} deg"),
                        (None, d) => format!("diverged {}", d.as_deref().unwrap_or("")),
                    }
                );
                Ok(r)
            })
            .collect()
    })
}

/// The spec of controller `name` on a reference whose base-timing error is `base`.
fn spec_of(kind: &str, base: Option<f64>) -> (f64, &'static str) {
    match kind {
        "pdrf" => (PAPER_SPEC_DEG, "the paper's 0.05 deg (section 4.2.2)"),
        _ => (
            2.0 * base.unwrap_or(f64::NAN),
            "twice its own steady-state max |e| at the base timing (the paper states no spec)",
        ),
    }
}

fn judge(
    papers: &[Paper],
    jobs: &[Job],
    results: &[PointResult],
) -> BTreeMap<String, ControllerMargins> {
    let mut out: BTreeMap<String, ControllerMargins> = BTreeMap::new();
    for (r, p) in papers.iter().enumerate() {
        let base_period = p.cfg.plant.control_period.unwrap_or(0.001);
        for (k, c) in p.cfg.controllers.iter().enumerate() {
            let mine: Vec<(&Job, &PointResult)> = jobs
                .iter()
                .zip(results)
                .filter(|(j, _)| j.reference == r && j.controller == k)
                .collect();
            let base = mine
                .iter()
                .find(|(j, _)| j.delay == 0.0 && j.period == base_period)
                .and_then(|(_, res)| res.0);
            let kind = match c {
                ControllerConfig::Pdrf { .. } => "pdrf",
                _ => "other",
            };
            let (spec, basis) = spec_of(kind, base);
            let points: Vec<Point> = mine
                .iter()
                .map(|(j, res)| Point {
                    reference: p.name.clone(),
                    axis: j.axis.to_string(),
                    period_s: j.period,
                    delay_s: j.delay,
                    ss_max_abs_deg: res.0,
                    diverged: res.1.clone(),
                    passes: res.0.is_some_and(|e| e <= spec),
                })
                .collect();
            let on =
                |axis: &str| -> Vec<&Point> { points.iter().filter(|q| q.axis == axis).collect() };
            let rm = ReferenceMargins {
                max_stable_period_s: margin(&on("period"), |q| q.period_s),
                max_stable_delay_s: margin(&on("delay"), |q| q.delay_s),
                max_period_without_divergence_s: margin_by(
                    &on("period"),
                    |q| q.ss_max_abs_deg.is_some(),
                    |q| q.period_s,
                ),
                max_delay_without_divergence_s: margin_by(
                    &on("delay"),
                    |q| q.ss_max_abs_deg.is_some(),
                    |q| q.delay_s,
                ),
            };
            let e = out
                .entry(c.name().to_string())
                .or_insert_with(|| ControllerMargins {
                    max_stable_period_s: None,
                    max_stable_delay_s: None,
                    max_period_without_divergence_s: None,
                    max_delay_without_divergence_s: None,
                    spec_deg: BTreeMap::new(),
                    spec: basis.to_string(),
                    per_reference: BTreeMap::new(),
                    points: Vec::new(),
                });
            e.spec_deg.insert(p.name.clone(), spec);
            e.points.extend(points);
            e.per_reference.insert(p.name.clone(), rm);
        }
    }
    for e in out.values_mut() {
        let (mut per, mut del, mut per_d, mut del_d) = (None, None, None, None);
        for rm in e.per_reference.values() {
            per = worst(per, rm.max_stable_period_s);
            del = worst(del, rm.max_stable_delay_s);
            per_d = worst(per_d, rm.max_period_without_divergence_s);
            del_d = worst(del_d, rm.max_delay_without_divergence_s);
        }
        e.max_stable_period_s = per.flatten();
        e.max_stable_delay_s = del.flatten();
        e.max_period_without_divergence_s = per_d.flatten();
        e.max_delay_without_divergence_s = del_d.flatten();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(v: f64, passes: bool) -> Point {
        Point {
            reference: "step".into(),
            axis: "period".into(),
            period_s: v,
            delay_s: 0.0,
            ss_max_abs_deg: None,
            diverged: None,
            passes,
        }
    }

    #[test]
    fn the_margin_is_the_last_value_before_the_first_failure() {
        let v = [pt(1.0, true), pt(2.0, true), pt(5.0, false), pt(10.0, true)];
        let r: Vec<&Point> = v.iter().collect();
        assert_eq!(margin(&r, |p| p.period_s), Some(2.0));
        let f = [pt(1.0, false), pt(2.0, true)];
        let r: Vec<&Point> = f.iter().collect();
        assert_eq!(margin(&r, |p| p.period_s), None);
    }

    #[test]
    fn the_worst_over_references_is_the_smallest_and_a_failure_wins() {
        assert_eq!(worst(worst(None, Some(2.0)), Some(1.0)), Some(Some(1.0)));
        assert_eq!(worst(worst(None, Some(2.0)), None), Some(None));
        assert_eq!(worst(worst(None, None), Some(3.0)), Some(None));
    }
}
