//! Samples: the checks of a `[sweep]`, the draw of sample `i` and its application to a plant,
//! the derived uncertainty box, and the parallel runs.

use std::sync::atomic::{AtomicBool, Ordering};

use rand::Rng;
use rayon::prelude::*;

use crate::config::scenario::ScenarioConfig;
use crate::config::sweep::{Distribution, SweepConfig, SweepParameter};
use crate::sim::config::{BodyPerturbation, DisturbanceConfig, JointPerturbation, PlantConfig};
use crate::util::error::{Error, Result};

use super::SampleRow;

pub(super) fn err(m: String) -> Error {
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
    pub(crate) fn check_ends(&self, cfg: &ScenarioConfig, dir: &std::path::Path) -> Result<()> {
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
                c.build(dir).map_err(|e| {
                    e.map_config(|m| {
                        format!(
                            "{key} at its {which} end {}: {m}",
                            crate::util::validate::show(v)
                        )
                    })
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
pub(crate) fn apply_sample(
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
pub(crate) fn sweep_uncertainty(
    cfg: &ScenarioConfig,
    sweep: &SweepConfig,
    dir: &std::path::Path,
    chain: &crate::dynamics::UrdfModel,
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
        let prefix =
            |e: Error| e.map_config(|m| format!("[sweep] at the {which} end of its ranges: {m}"));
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
pub(crate) fn run_samples(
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
