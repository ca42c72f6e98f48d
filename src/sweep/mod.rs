//! Monte-Carlo robustness sweeps: every controller of a scenario on many sampled plants.
//!
//! `[sweep]` in a scenario declares perturbation ranges; sample i draws its values from a
//! random stream seeded by (sweep seed, i) alone, and its plant's own random streams
//! (noise disturbances, sensor noise) from a seed derived the same way. Samples are
//! independent, so results are identical for any thread count and any sharding: shard I of K
//! runs the samples with `index % K == I`, and `merge` puts shards back together.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};

use rand::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::scenario::ScenarioConfig;
use crate::sim::config::{BodyPerturbation, DisturbanceConfig, JointPerturbation, PlantConfig};
use crate::util::error::{Error, Result};

pub use crate::config::sweep::{Distribution, Shard, SweepConfig, SweepParameter};

/// Most samples one `sweep` run (one shard) does; larger sweeps are split into shards.
pub const MAX_SAMPLES_PER_RUN: usize = 10_000_000;

/// One sample's metrics for one controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleRow {
    pub sample: usize,
    pub controller: String,
    /// Drawn parameter values, in declaration order.
    pub values: Vec<f64>,
    pub diverged: bool,
    /// When it diverged, the divergence time [s]; `None` exactly when it did not.
    pub diverged_at_s: Option<f64>,
    /// Per joint: steady-state max |e| [deg], RMSE [deg]; then total effort.
    pub ss_max_abs_deg: Vec<f64>,
    pub rmse_deg: Vec<f64>,
    pub effort: f64,
}

/// Summary statistics of one metric.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stats {
    pub mean: f64,
    pub median: f64,
    pub p95: f64,
    pub max: f64,
}

fn stats(v: &mut [f64]) -> Option<Stats> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| {
        // Linear interpolation between order statistics (numpy's default).
        let x = p * (v.len() - 1) as f64;
        let (i, f) = (x.floor() as usize, x.fract());
        if i + 1 < v.len() {
            v[i] + f * (v[i + 1] - v[i])
        } else {
            v[i]
        }
    };
    Some(Stats {
        mean: v.iter().sum::<f64>() / v.len() as f64,
        median: q(0.5),
        p95: q(0.95),
        max: v[v.len() - 1],
    })
}

fn err(m: String) -> Error {
    Error::Config(m)
}

/// splitmix64, to derive independent per-sample seeds.
impl SweepConfig {
    /// Checks the declaration: every distribution sane, every target understood.
    pub fn check(&self, plant: &PlantConfig) -> Result<()> {
        if self.parameters.is_empty() {
            return Err(err("sweep.parameters is empty".into()));
        }
        for (i, p) in self.parameters.iter().enumerate() {
            let key = format!("sweep.parameters[{i}]");
            let fin = |v: Option<f64>| v.is_some_and(f64::is_finite);
            match p.distribution {
                Distribution::Uniform => {
                    let ordered = matches!((p.low, p.high), (Some(a), Some(b)) if a <= b);
                    if !(fin(p.low) && fin(p.high) && ordered) {
                        return Err(err(format!(
                            "{key}: uniform needs finite low <= high (got {:?}, {:?})",
                            p.low, p.high
                        )));
                    }
                    if p.mean.is_some() || p.std.is_some() || p.min.is_some() || p.max.is_some() {
                        return Err(err(format!("{key}: uniform takes low and high only")));
                    }
                }
                Distribution::Normal => {
                    let spread = p.std.is_some_and(|s| s >= 0.0);
                    if !(fin(p.mean) && fin(p.std) && spread) {
                        return Err(err(format!(
                            "{key}: normal needs a finite mean and std >= 0 (got {:?}, {:?})",
                            p.mean, p.std
                        )));
                    }
                    if p.low.is_some() || p.high.is_some() {
                        return Err(err(format!(
                            "{key}: normal takes mean, std, min and max (not low, high)"
                        )));
                    }
                    for (k, v) in [("min", p.min), ("max", p.max)] {
                        if v.is_some_and(|x| !x.is_finite()) {
                            return Err(err(format!("{key}.{k} must be finite")));
                        }
                    }
                    if let (Some(a), Some(b)) = (p.min, p.max) {
                        if a > b {
                            return Err(err(format!("{key}: min {a} must not exceed max {b}")));
                        }
                    }
                }
            }
            let mut probe = plant.clone();
            apply(&mut probe, &p.target, 1.0)
                .map_err(|m| err(format!("{key}.target = '{}': {m}", p.target)))?;
        }
        Ok(())
    }

    /// Checks that every plant the sweep can draw builds, before any sample runs: each
    /// parameter at each end of its range (uniform `low` and `high`, a normal's `min` and
    /// `max`, its mean where a side is open), the others at the scenario's values, built as
    /// a sample's scenario is. A normal without `min` on a quantity that must not be
    /// negative (a scale, a mass, damping, friction, armature, a torque limit, a noise std)
    /// is refused: it can draw any value below its mean.
    pub fn check_ends(&self, cfg: &ScenarioConfig, dir: &std::path::Path) -> Result<()> {
        for (i, p) in self.parameters.iter().enumerate() {
            let key = format!("sweep.parameters[{i}] (target '{}')", p.target);
            let ends = match p.distribution {
                Distribution::Uniform => [
                    ("low", p.low.unwrap_or(0.0)),
                    ("high", p.high.unwrap_or(0.0)),
                ],
                Distribution::Normal => {
                    let mean = p.mean.unwrap_or(0.0);
                    if p.min.is_none() && p.std.unwrap_or(0.0) > 0.0 && non_negative(&p.target) {
                        return Err(err(format!(
                            "{key}: a normal distribution without min can draw a negative value, \
                             which this quantity cannot take; give min (and max) to clip it"
                        )));
                    }
                    [
                        p.min.map_or(("mean", mean), |v| ("min", v)),
                        p.max.map_or(("mean", mean), |v| ("max", v)),
                    ]
                }
            };
            for (which, v) in ends {
                let mut c = cfg.clone();
                apply(&mut c.plant, &p.target, v).map_err(err)?;
                c.build(dir).map_err(|e| match e {
                    Error::Config(m) => err(format!(
                        "{key} at its {which} end {}: {m}",
                        crate::util::validate::show(v)
                    )),
                    other => other,
                })?;
            }
        }
        Ok(())
    }

    /// The values of sample `i`.
    pub fn draw(&self, i: usize) -> Vec<f64> {
        let mut r = crate::closed_loop::disturbance::rng(self.seed, 1000 + i as u64);
        self.parameters
            .iter()
            .map(|p| match p.distribution {
                Distribution::Uniform => {
                    let (low, high) = (p.low.unwrap_or(0.0), p.high.unwrap_or(0.0));
                    low + (high - low) * r.gen::<f64>()
                }
                Distribution::Normal => {
                    let x = p.mean.unwrap_or(0.0)
                        + p.std.unwrap_or(0.0) * crate::closed_loop::disturbance::normal(&mut r);
                    x.clamp(
                        p.min.unwrap_or(f64::NEG_INFINITY),
                        p.max.unwrap_or(f64::INFINITY),
                    )
                }
            })
            .collect()
    }
}

/// Sets the values of one sample (as [`SweepConfig::draw`] gives them) on a plant
/// configuration, with the sample's own plant seed.
pub fn apply_sample(
    sweep: &SweepConfig,
    plant: &mut PlantConfig,
    i: usize,
    values: &[f64],
) -> Result<()> {
    for (p, v) in sweep.parameters.iter().zip(values) {
        apply(plant, &p.target, *v).map_err(err)?;
    }
    plant.seed = crate::util::seeds::sample_seed(sweep.seed, i);
    Ok(())
}

/// Whether a target's quantity must not be negative (the plant refuses a negative value).
fn non_negative(target: &str) -> bool {
    let field = target.rsplit('.').next().unwrap_or("");
    match target.split('.').next() {
        Some("body") => matches!(field, "mass_scale" | "inertia_scale"),
        Some("joint") | Some("payload") => true,
        Some("disturbance") => field == "std",
        _ => false,
    }
}

/// Sets one target of a plant configuration.
fn apply(plant: &mut PlantConfig, target: &str, v: f64) -> std::result::Result<(), String> {
    let parts: Vec<&str> = target.split('.').collect();
    let p = &mut plant.perturbation;
    match parts.as_slice() {
        ["body", name, field] => {
            let idx = match p.bodies.iter().position(|b| b.body == *name) {
                Some(i) => i,
                None => {
                    p.bodies.push(BodyPerturbation {
                        body: name.to_string(),
                        bodies: Vec::new(),
                        mass_scale: 1.0,
                        inertia_scale: 1.0,
                        com_shift: [0.0; 3],
                    });
                    p.bodies.len() - 1
                }
            };
            let b = &mut p.bodies[idx];
            match *field {
                "mass_scale" => b.mass_scale = v,
                "inertia_scale" => b.inertia_scale = v,
                "com_shift_x" => b.com_shift[0] = v,
                "com_shift_y" => b.com_shift[1] = v,
                "com_shift_z" => b.com_shift[2] = v,
                other => return Err(format!("unknown body field '{other}'")),
            }
        }
        ["joint", name, field] => {
            let j = JointPerturbation::entry(&mut p.joints, name);
            match *field {
                "damping" => {
                    j.damping = Some(v);
                    j.damping_scale = None;
                }
                "damping_scale" => {
                    j.damping_scale = Some(v);
                    j.damping = None;
                }
                "frictionloss" => j.frictionloss = Some(v),
                "armature" => j.armature = Some(v),
                "torque_limit" => j.torque_limit = Some(v),
                other => return Err(format!("unknown joint field '{other}'")),
            }
        }
        ["payload", "mass"] => match &mut p.payload {
            Some(pl) => pl.mass = v,
            None => {
                return Err(
                    "declare [plant.perturbation.payload] (its offset) to sweep its mass".into(),
                );
            }
        },
        ["disturbance", idx, field] => {
            let i: usize = idx
                .parse()
                .map_err(|_| format!("'{idx}' is not an index"))?;
            let count = p.disturbance.len();
            let d = p
                .disturbance
                .get_mut(i)
                .ok_or_else(|| format!("the plant declares {count} disturbance terms"))?;
            match (d, *field) {
                (DisturbanceConfig::Constant { value, .. }, "value") => *value = v,
                (DisturbanceConfig::Sine { amplitude, .. }, "amplitude") => *amplitude = v,
                (DisturbanceConfig::Sine { frequency, .. }, "frequency") => *frequency = v,
                (DisturbanceConfig::Noise { std, .. }, "std") => *std = v,
                (_, other) => return Err(format!("disturbance {i} has no field '{other}'")),
            }
        }
        _ => return Err("not a known target (see the sweep documentation)".into()),
    }
    Ok(())
}

/// The two ends of a swept parameter's range: `[low, high]` of a uniform, `[min, max]` of a
/// normal (refused without both: a normal is unbounded).
fn range_ends(key: &str, p: &SweepParameter) -> Result<(f64, f64)> {
    match p.distribution {
        Distribution::Uniform => Ok((p.low.unwrap_or(0.0), p.high.unwrap_or(0.0))),
        Distribution::Normal => match (p.min, p.max) {
            (Some(a), Some(b)) => Ok((a, b)),
            _ => Err(err(format!(
                "{key} (target '{}'): a normal distribution without min and max is unbounded, \
                 so bound = \"derived\" cannot cover it; give min and max, or declare an \
                 [uncertainty] table ({})",
                p.target,
                crate::sim::uncertainty::UNCERTAINTY_DOC
            ))),
        },
    }
}

/// The `[uncertainty]` table a `[sweep]` declares, for `bound = "derived"` without one
/// (docs/control.md#derived-bound): the smallest box holding the plants with every swept
/// parameter at the low end of its range, at the high end, and (disturbance terms) at the end
/// of larger magnitude. Each bounded quantity depends on its parameters monotonically, so
/// the box holds every plant the sweep draws. What the sweep does not draw is held at the
/// scenario's declared value, as in every sample. Refused for what the bound does not cover
/// (a payload, a shifted centre of mass).
pub fn sweep_uncertainty(
    cfg: &ScenarioConfig,
    sweep: &SweepConfig,
    dir: &std::path::Path,
    chain: &crate::dynamics::ChainModel,
) -> Result<crate::config::uncertainty::UncertaintyConfig> {
    use crate::sim::uncertainty::{plant_point, table_from_points};
    sweep.check(&cfg.plant)?;
    let mut ends = [cfg.plant.clone(), cfg.plant.clone(), cfg.plant.clone()];
    for (i, p) in sweep.parameters.iter().enumerate() {
        let (lo, hi) = range_ends(&format!("sweep.parameters[{i}]"), p)?;
        let big = if p.target.starts_with("disturbance.") && lo.abs() > hi.abs() {
            lo
        } else {
            hi
        };
        for (plant, v) in ends.iter_mut().zip([lo, hi, big]) {
            apply(plant, &p.target, v).map_err(err)?;
        }
    }
    let mut points = Vec::new();
    let mut first = None;
    for (which, plant) in ["low", "high", "largest-magnitude"].iter().zip(&ends) {
        let prefix = |e: Error| match e {
            Error::Config(m) => err(format!("[sweep] at the {which} end of its ranges: {m}")),
            other => other,
        };
        let built = plant
            .build_arm_with(dir, &cfg.arm.joints, &cfg.load)
            .map_err(prefix)?;
        points.push(plant_point(&built, chain).map_err(prefix)?);
        first.get_or_insert(built);
    }
    let plant = first.ok_or_else(|| err("[sweep]: no plant was built".into()))?;
    Ok(table_from_points(&points, chain, &plant))
}

/// The scenario of sample `i`: the drawn values applied to the plant and the plant seed
/// `sample_seed(sweep.seed, i)`, as the sweep runs it. Returns the values too.
pub fn sample_config(
    cfg: &ScenarioConfig,
    sweep: &SweepConfig,
    i: usize,
) -> Result<(ScenarioConfig, Vec<f64>)> {
    let values = sweep.draw(i);
    let mut c = cfg.clone();
    for (p, v) in sweep.parameters.iter().zip(&values) {
        apply(&mut c.plant, &p.target, *v).map_err(err)?;
    }
    c.plant.seed = crate::util::seeds::sample_seed(sweep.seed, i);
    Ok((c, values))
}

/// Runs samples (in parallel on the current rayon pool); `None` for a sample means it was
/// skipped because `stop` was raised.
pub fn run_samples(
    cfg: &ScenarioConfig,
    dir: &std::path::Path,
    sweep: &SweepConfig,
    samples: &[usize],
    stop: &AtomicBool,
    done: &(dyn Fn() + Sync),
) -> Result<Vec<Option<Vec<SampleRow>>>> {
    samples
        .par_iter()
        .map(|&i| {
            if stop.load(Ordering::SeqCst) {
                return Ok(None);
            }
            let values = sweep.draw(i);
            let mut c = cfg.clone();
            for (p, v) in sweep.parameters.iter().zip(&values) {
                apply(&mut c.plant, &p.target, *v).map_err(err)?;
            }
            c.plant.seed = crate::util::seeds::sample_seed(sweep.seed, i);
            let mut sc = c
                .build(dir)
                .map_err(|e| err(format!("sample {i} (values {values:?}): {e}")))?;
            let runs = sc.run_all()?;
            let rows = runs
                .into_iter()
                .map(|r| SampleRow {
                    sample: i,
                    controller: r.name,
                    values: values.clone(),
                    diverged: r.diverged.is_some(),
                    diverged_at_s: r.diverged.as_ref().map(|d| d.time),
                    ss_max_abs_deg: r.metrics.iter().map(|m| m.ss_max_abs_deg).collect(),
                    rmse_deg: r.metrics.iter().map(|m| m.rmse_deg).collect(),
                    effort: r.metrics.iter().map(|m| m.effort).sum(),
                })
                .collect();
            done();
            Ok(Some(rows))
        })
        .collect()
}

/// `samples.csv`: one row per sample and controller. `diverged_at_s` is the divergence
/// time, empty for a run that did not diverge.
pub fn to_csv(sweep: &SweepConfig, joints: usize, rows: &[SampleRow]) -> String {
    let mut cols = vec!["sample".to_string(), "controller".into()];
    cols.extend(sweep.parameters.iter().map(|p| p.target.clone()));
    cols.push("diverged".into());
    cols.push(DIVERGED_AT.into());
    for j in 1..=joints {
        cols.push(format!("ss_max_abs_deg_{j}"));
    }
    for j in 1..=joints {
        cols.push(format!("rmse_deg_{j}"));
    }
    cols.push("effort".into());
    let mut s = cols.join(",") + "\n";
    for r in rows {
        let mut v = vec![r.sample.to_string(), r.controller.clone()];
        v.extend(r.values.iter().map(|x| x.to_string()));
        v.push((r.diverged as u8).to_string());
        v.push(r.diverged_at_s.map(|t| t.to_string()).unwrap_or_default());
        v.extend(r.ss_max_abs_deg.iter().map(|x| x.to_string()));
        v.extend(r.rmse_deg.iter().map(|x| x.to_string()));
        v.push(r.effort.to_string());
        s.push_str(&v.join(","));
        s.push('\n');
    }
    s
}

/// The column of the divergence time in `samples.csv`.
const DIVERGED_AT: &str = "diverged_at_s";

/// The header line of `samples.csv`.
fn csv_header(sweep: &SweepConfig, joints: usize) -> String {
    to_csv(sweep, joints, &[]).trim_end().to_string()
}

/// Parses a `samples.csv` written by [`to_csv`] for `sweep`: the header must be the one
/// [`to_csv`] writes.
pub fn from_csv_checked(text: &str, sweep: &SweepConfig, joints: usize) -> Result<Vec<SampleRow>> {
    let header = text.lines().next().unwrap_or("");
    let want = csv_header(sweep, joints);
    if header == want.replace(&format!(",{DIVERGED_AT}"), "") {
        // Written before the divergence time was recorded: that time cannot be made up.
        return Err(err(format!(
            "samples.csv line 1: the header has no `{DIVERGED_AT}` column (written by an older \
             cobot-track, before sweeps recorded divergence times); run that sweep or shard \
             again"
        )));
    }
    if header != want {
        return Err(err(format!(
            "samples.csv line 1: the header is not `{}`",
            crate::util::fsguard::clip(&want, 120)
        )));
    }
    from_csv(text, sweep.parameters.len(), joints)
}

/// What the rows of a `samples.csv` read back must agree with.
#[derive(Debug, Clone)]
pub struct RowsSpec<'a> {
    pub sweep: &'a SweepConfig,
    /// Samples of the whole sweep.
    pub samples: usize,
    pub shard: Shard,
    /// The controllers every sample has, in order; `None`: those of the first sample.
    pub controllers: Option<&'a [String]>,
    /// Every sample of the shard must be there (a finished shard; a checkpoint may lack some).
    pub complete: bool,
}

/// Checks rows read back against the sweep they claim to belong to, as strictly as a
/// scenario: each sample one of the shard's and below the sample count, each (sample,
/// controller) once, every sample with the same controllers, the drawn values exactly the
/// sweep's draw for that sample, metrics >= 0 (NaN or infinite only for a diverged
/// controller).
pub fn check_rows(rows: &[SampleRow], spec: &RowsSpec) -> Result<()> {
    let mut by: BTreeMap<usize, Vec<&SampleRow>> = BTreeMap::new();
    for r in rows {
        let s = r.sample;
        if s >= spec.samples || s % spec.shard.count != spec.shard.index {
            return Err(err(format!(
                "samples.csv: sample {s} is not one of shard {}/{} of a sweep of {} samples",
                spec.shard.index, spec.shard.count, spec.samples
            )));
        }
        let list = by.entry(s).or_default();
        if list.iter().any(|o| o.controller == r.controller) {
            return Err(err(format!(
                "samples.csv: sample {s} of controller {} appears twice (a duplicated row)",
                crate::util::fsguard::clip(&r.controller, 60)
            )));
        }
        list.push(r);
        check_row_values(r, spec.sweep)?;
    }
    let first: Vec<String> = match (spec.controllers, by.values().next()) {
        (Some(c), _) => c.to_vec(),
        (None, Some(l)) => l.iter().map(|r| r.controller.clone()).collect(),
        (None, None) => Vec::new(),
    };
    for (s, list) in &by {
        let names: Vec<&str> = list.iter().map(|r| r.controller.as_str()).collect();
        if names != first.iter().map(String::as_str).collect::<Vec<_>>() {
            return Err(err(format!(
                "samples.csv: sample {s} has controllers {} where the sweep has {}",
                crate::util::fsguard::clip(&names.join(", "), 120),
                crate::util::fsguard::clip(&first.join(", "), 120)
            )));
        }
    }
    let expected = spec.shard.samples(spec.samples).len();
    if spec.complete && by.len() != expected {
        return Err(err(format!(
            "samples.csv: {} samples where shard {}/{} of {} has {expected}",
            by.len(),
            spec.shard.index,
            spec.shard.count,
            spec.samples
        )));
    }
    Ok(())
}

fn check_row_values(r: &SampleRow, sweep: &SweepConfig) -> Result<()> {
    let drawn = sweep.draw(r.sample);
    if r.values.len() != drawn.len()
        || r.values
            .iter()
            .zip(&drawn)
            .any(|(a, b)| a.to_bits() != b.to_bits())
    {
        return Err(err(format!(
            "samples.csv: sample {} has values other than the sweep draws for it",
            r.sample
        )));
    }
    let metrics = r
        .ss_max_abs_deg
        .iter()
        .chain(&r.rmse_deg)
        .chain(std::iter::once(&r.effort));
    for v in metrics {
        let ok = if r.diverged {
            v.is_nan() || *v >= 0.0
        } else {
            v.is_finite() && *v >= 0.0
        };
        if !ok {
            return Err(err(format!(
                "samples.csv: sample {}, controller {}: metric {} is not a number >= 0{}",
                r.sample,
                crate::util::fsguard::clip(&r.controller, 60),
                crate::util::validate::show(*v),
                if r.diverged {
                    ""
                } else {
                    " (finite for a run that did not diverge)"
                }
            )));
        }
    }
    Ok(())
}

/// Parses a `samples.csv` written by [`to_csv`].
pub fn from_csv(text: &str, params: usize, joints: usize) -> Result<Vec<SampleRow>> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let want = 2 + params + 2 + 2 * joints + 1;
        if f.len() != want {
            return Err(err(format!(
                "samples.csv line {}: {} fields, expected {want}",
                n + 1,
                f.len()
            )));
        }
        let num = |s: &str| -> Result<f64> {
            s.parse::<f64>().map_err(|_| {
                err(format!(
                    "samples.csv line {}: '{}' is not a number",
                    n + 1,
                    crate::util::fsguard::clip(s, 40)
                ))
            })
        };
        let nums =
            |a: usize, b: usize| -> Result<Vec<f64>> { f[a..b].iter().map(|s| num(s)).collect() };
        let diverged = match f[2 + params] {
            "1" => true,
            "0" => false,
            other => {
                return Err(err(format!(
                    "samples.csv line {}: diverged = '{}': must be 0 or 1",
                    n + 1,
                    crate::util::fsguard::clip(other, 40)
                )))
            }
        };
        let at = f[3 + params];
        let diverged_at_s = match (diverged, at) {
            (false, "") => None,
            (true, t) => match num(t)? {
                t if t.is_finite() && t >= 0.0 => Some(t),
                t => {
                    return Err(err(format!(
                        "samples.csv line {}: {DIVERGED_AT} = {}: must be a time >= 0",
                        n + 1,
                        crate::util::validate::show(t)
                    )))
                }
            },
            (false, t) => {
                return Err(err(format!(
                    "samples.csv line {}: {DIVERGED_AT} = '{}' for a run that did not diverge \
                     (must be empty)",
                    n + 1,
                    crate::util::fsguard::clip(t, 40)
                )))
            }
        };
        out.push(SampleRow {
            sample: f[0]
                .parse()
                .map_err(|_| err(format!("samples.csv line {}: bad sample index", n + 1)))?,
            controller: f[1].to_string(),
            values: nums(2, 2 + params)?,
            diverged,
            diverged_at_s,
            ss_max_abs_deg: nums(4 + params, 4 + params + joints)?,
            rmse_deg: nums(4 + params + joints, 4 + params + 2 * joints)?,
            effort: num(f[want - 1])?,
        });
    }
    Ok(out)
}

/// Per controller: statistics of each metric over the samples that did not diverge, and the
/// fraction that diverged. Deterministic: rows are taken in (sample, controller) order.
pub fn summary(rows: &[SampleRow]) -> serde_json::Value {
    let mut by: BTreeMap<&str, Vec<&SampleRow>> = BTreeMap::new();
    for r in rows {
        by.entry(r.controller.as_str()).or_default().push(r);
    }
    let mut out = serde_json::Map::new();
    for (name, mut rs) in by {
        rs.sort_by_key(|r| r.sample);
        let ok: Vec<&&SampleRow> = rs.iter().filter(|r| !r.diverged).collect();
        let joints = rs.first().map(|r| r.ss_max_abs_deg.len()).unwrap_or(0);
        let mut m = serde_json::Map::new();
        for j in 0..joints {
            let mut v: Vec<f64> = ok.iter().map(|r| r.ss_max_abs_deg[j]).collect();
            m.insert(
                format!("ss_max_abs_deg_{}", j + 1),
                serde_json::json!(stats(&mut v)),
            );
            let mut v: Vec<f64> = ok.iter().map(|r| r.rmse_deg[j]).collect();
            m.insert(
                format!("rmse_deg_{}", j + 1),
                serde_json::json!(stats(&mut v)),
            );
        }
        let mut v: Vec<f64> = ok.iter().map(|r| r.effort).collect();
        m.insert("effort".into(), serde_json::json!(stats(&mut v)));
        // The divergence times of the samples that diverged (null when none did).
        let mut v: Vec<f64> = rs.iter().filter_map(|r| r.diverged_at_s).collect();
        m.insert(DIVERGED_AT.into(), serde_json::json!(stats(&mut v)));
        m.insert("samples".into(), serde_json::json!(rs.len()));
        m.insert(
            "fraction_diverged".into(),
            serde_json::json!(
                rs.iter().filter(|r| r.diverged).count() as f64 / rs.len().max(1) as f64
            ),
        );
        out.insert(name.to_string(), serde_json::Value::Object(m));
    }
    serde_json::json!({ "controllers": out })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_match_numpy_conventions() {
        let mut v = vec![4.0, 1.0, 3.0, 2.0, 5.0];
        let s = stats(&mut v).unwrap();
        assert_eq!((s.mean, s.median, s.max), (3.0, 3.0, 5.0));
        assert!((s.p95 - 4.8).abs() < 1e-12);
    }

    #[test]
    fn shards_partition_the_samples() {
        let s: Vec<Vec<usize>> = (0..3)
            .map(|i| Shard { index: i, count: 3 }.samples(8))
            .collect();
        let mut all: Vec<usize> = s.concat();
        all.sort();
        assert_eq!(all, (0..8).collect::<Vec<_>>());
        assert!(Shard::parse("3/3").is_err() && Shard::parse("x").is_err());
        assert_eq!(Shard::parse("1/4").unwrap(), Shard { index: 1, count: 4 });
    }

    #[test]
    fn csv_round_trips_exactly() {
        let sw = SweepConfig {
            seed: 1,
            parameters: vec![SweepParameter {
                target: "payload.mass".into(),
                distribution: Distribution::Uniform,
                low: Some(0.0),
                high: Some(1.0),
                mean: None,
                std: None,
                min: None,
                max: None,
            }],
        };
        let rows = vec![SampleRow {
            sample: 3,
            controller: "PD".into(),
            values: vec![0.1 + 0.2],
            diverged: false,
            diverged_at_s: None,
            ss_max_abs_deg: vec![1.0 / 3.0, 2.0f64.sqrt()],
            rmse_deg: vec![1e-300, 7.0],
            effort: std::f64::consts::PI,
        }];
        assert_eq!(from_csv(&to_csv(&sw, 2, &rows), 1, 2).unwrap(), rows);
        // A diverged sample's partial metrics may be NaN or infinite; they survive too.
        let odd = vec![SampleRow {
            ss_max_abs_deg: vec![f64::NAN, f64::INFINITY],
            diverged: true,
            diverged_at_s: Some(0.1 + 0.7),
            ..rows[0].clone()
        }];
        let text = to_csv(&sw, 2, &odd);
        assert!(text.starts_with("sample,controller,payload.mass,diverged,diverged_at_s,"));
        let back = from_csv(&text, 1, 2).unwrap();
        assert!(back[0].ss_max_abs_deg[0].is_nan() && back[0].ss_max_abs_deg[1] == f64::INFINITY);
        assert_eq!(back[0].diverged_at_s, Some(0.1 + 0.7));
        let s = summary(&back);
        assert_eq!(s["controllers"]["PD"]["diverged_at_s"]["max"], 0.1 + 0.7);
        assert!(summary(&rows)["controllers"]["PD"]["diverged_at_s"].is_null());
        // The time and the flag must agree.
        let no_time = text.replace(&format!(",1,{},", 0.1 + 0.7), ",1,,");
        assert_ne!(no_time, text);
        assert!(from_csv(&no_time, 1, 2).is_err());
        let stray = to_csv(&sw, 2, &rows).replace(",0,,", ",0,0.5,");
        let e = from_csv(&stray, 1, 2).unwrap_err().to_string();
        assert!(e.contains("did not diverge"), "{e}");
        // A file from before the column existed is refused with the reason.
        let old = to_csv(&sw, 2, &rows).replacen(",diverged_at_s", "", 1);
        let e = from_csv_checked(&old, &sw, 2).unwrap_err().to_string();
        assert!(e.contains("no `diverged_at_s` column"), "{e}");
    }
}
