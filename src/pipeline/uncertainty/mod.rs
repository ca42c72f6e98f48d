//! `study uncertainty`: does the derived bound hold where it is declared to, and only there?
//! (docs/control.md#the-uncertainty-study). The scenario's first `pdr` controller runs with
//! `bound = "derived"` (d from the scenario's declared `[uncertainty]`, or its `[sweep]`) on
//! plants drawn inside the declared box (`in_range`) and on plants drawn from the box widened
//! by [`OUT_OF_RANGE_FACTOR`] about its centre with the inside excluded (`out_of_range`). Per
//! plant: the fraction of steps where `|Xi_i| > d_i` on some joint (paper Eq. 19, as
//! `cobot-track bound` computes it), and the measured final `‖phi‖` against the predicted
//! ultimate bound (paper Eqs. 42-47), which is in force only where Eq. 19 held on every step.

use super::LoadOptions;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;
use serde_json::{json, Value};

use super::bound::{final_norm, sample_box, xi_and_d, INERTIA_SAMPLES};
use super::{refs, Outcome};
use crate::config::controller::{BoundSpec, ControllerConfig};
use crate::config::scenario::ScenarioConfig;
use crate::control::bound::{inertia_eigen_range, ultimate_bound, violation_fractions};
use crate::control::{DerivedInputs, FeedbackGains};
use crate::scenario::Scenario;
use crate::sim::Plant;
use crate::util::error::{Context, Error, Result};
use crate::util::opt::Opt;
use crate::util::output::Staging;

mod plants;

use plants::{dims, draw, drawn_plant};

/// The out-of-range plants come from the declared box widened about its centre by this
/// factor (each half-width times 2; physical limits kept: scales > 0, the rest >= 0), with the
/// declared box itself excluded.
pub(crate) const OUT_OF_RANGE_FACTOR: f64 = 2.0;
/// Most plants per set.
pub(crate) const MAX_PLANTS: usize = 10_000;
/// Plants per set when none are given.
pub const DEFAULT_PLANTS: usize = 100;
/// Smallest scale an out-of-range plant is given (a body needs a positive mass).
const MIN_SCALE: f64 = 0.05;
/// Frequency of the sine disturbance given to a joint that has none in the scenario [rad/s].
const ADDED_DISTURBANCE_FREQUENCY: f64 = 3.0;

/// One varied parameter of the declared box.
#[derive(Debug, Clone)]
struct Dim {
    /// `body.<name>.mass_scale`, `joint.<name>.damping`, ... (plant names).
    key: String,
    lo: f64,
    hi: f64,
    /// Lowest value a plant may have (0, or [`MIN_SCALE`] for a scale).
    floor: f64,
}
/// What every plant of the study shares: the base scenario, its PDR and the prediction.
struct Setup {
    cfg: ScenarioConfig,
    dir: PathBuf,
    pdr: ControllerConfig,
    box_: Vec<Dim>,
    predicted: f64,
}

/// One plant's outcome.
#[derive(Debug, Clone, Serialize)]
struct PlantRow {
    index: usize,
    values: serde_json::Map<String, Value>,
    diverged: bool,
    violation_fraction: f64,
    violation_fraction_per_joint: Vec<f64>,
    measured_final_norm: f64,
    /// Measured final `‖phi‖` within the predicted ultimate bound.
    within_prediction: bool,
}

/// Summary of one set of plants.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SetSummary {
    pub plants: usize,
    pub median_violation_fraction: f64,
    pub max_violation_fraction: f64,
    /// Fraction of plants with `|Xi| > d` on at least one step.
    pub plants_with_violation: f64,
    pub diverged: usize,
    /// Among the plants where Eq. 19 held on every step (so the prediction is in force): how
    /// many there were and the fraction whose final `‖phi‖` is within the predicted bound.
    pub plants_prediction_in_force: usize,
    pub within_prediction_where_in_force: Option<f64>,
    /// Median measured final `‖phi‖` over the set (rad, rad/s mixed as `phi` is).
    pub median_measured_final_norm: f64,
}

/// What `uncertainty_study` returns (also in `uncertainty.json` under `summary`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UncertaintySummary {
    pub scenario: String,
    pub controller: String,
    /// Where the ranges came from: `"uncertainty"` or `"sweep"`.
    pub source: String,
    pub out_of_range_factor: f64,
    pub predicted_ultimate_bound: f64,
    pub in_range: SetSummary,
    pub out_of_range: SetSummary,
}

fn setup(scenario: &Path, load: &LoadOptions) -> Result<(Setup, Scenario)> {
    let (mut cfg, dir) = super::run::load_config(scenario, load).context("loading the scenario")?;
    let name = cfg.name.clone();
    let Some(mut pdr) = cfg
        .controllers
        .iter()
        .find(|c| matches!(c, ControllerConfig::Pdr { .. }))
        .cloned()
    else {
        return Err(Error::Config(format!(
            "{name}: the uncertainty study needs a controller of type \"pdr\""
        )));
    };
    // The scenario's PDR alone, with the derived bound: the table, or the [sweep]'s box.
    if let ControllerConfig::Pdr { bound, .. } = &mut pdr {
        *bound = BoundSpec::Derived(None);
    }
    cfg.controllers = vec![pdr];
    let sc = cfg
        .build(&dir)
        .with_context(|| format!("{name}: the uncertainty study (PDR with bound = \"derived\")"))?;
    let (
        Some(u),
        Some(ControllerConfig::Pdr {
            name: cname,
            kp,
            kd,
            s,
            kappa,
            ..
        }),
    ) = (sc.config.uncertainty.clone(), sc.config.controllers.first())
    else {
        return Err(crate::sim::uncertainty::missing_uncertainty(&format!(
            "{name}: the uncertainty study (PDR with bound = \"derived\")"
        )));
    };
    let derived = ControllerConfig::Pdr {
        name: cname.clone(),
        kp: kp.clone(),
        kd: kd.clone(),
        gains: None,
        s: s.clone(),
        kappa: kappa.clone(),
        bound: BoundSpec::Derived(None),
    };
    let inputs = sc.derived.as_ref().map(|r| DerivedInputs {
        chain: &sc.chain,
        record: r,
    });
    let key = format!("controller '{cname}'");
    let (lambda, kappas, _) = derived
        .robust_parts(&sc.nominal, &key, inputs)?
        .ok_or_else(|| Error::Config(format!("{key}: not a pdr controller")))?;
    let mu = inertia_eigen_range(sc.nominal.as_ref(), &sample_box(&sc)?, INERTIA_SAMPLES);
    let gains = FeedbackGains {
        kp: kp.clone(),
        kd: kd.clone(),
    };
    let predicted = ultimate_bound(&gains, &lambda, &kappas, mu)?.bound;
    // Every plant uses the table itself (not its [sweep] again), so d is the same on all.
    let mut cfg = sc.config.clone();
    cfg.controllers = vec![derived.clone()];
    cfg.uncertainty = Some(u.clone());
    let setup = Setup {
        box_: dims(&u, &sc),
        cfg,
        dir: sc.dir.clone(),
        pdr: derived,
        predicted,
    };
    Ok((setup, sc))
}

/// Checks that the drawn plant has the drawn mass and inertia scales against the nominal
/// model (the study sets them on the model file's values).
fn check_drawn(s: &Setup, sc: &Scenario, values: &[f64]) -> Result<()> {
    for (d, &v) in s.box_.iter().zip(values) {
        let parts: Vec<&str> = d.key.splitn(3, '.').collect();
        if parts[0] != "body" {
            continue;
        }
        let Some(i) = sc.chain.bodies.iter().position(|b| b.name == parts[1]) else {
            continue;
        };
        let Some((mass, inertia)) = crate::sim::uncertainty::body_scale(&sc.plant, &sc.chain, i)
        else {
            continue;
        };
        let got = if parts[2] == "mass_scale" {
            mass
        } else {
            inertia
        };
        if (got - v).abs() > 1e-9 * v.abs().max(1.0) {
            return Err(Error::Config(format!(
                "{}: the plant's scale is {got} for a drawn {v}; the study sets scales on the \
                 model file's values, which must then be the nominal model's",
                d.key
            )));
        }
    }
    Ok(())
}

fn run_plant(s: &Setup, inside: bool, k: usize) -> Result<PlantRow> {
    let values = draw(&s.box_, inside, k)?;
    let mut cfg = s.cfg.clone();
    cfg.plant = drawn_plant(&s.cfg.plant, &s.box_, &values);
    let set = if inside { "in_range" } else { "out_of_range" };
    let ctx = || format!("{set} plant {k} (values {values:?})");
    let mut sc = cfg.build(&s.dir).with_context(ctx)?;
    check_drawn(s, &sc, &values).with_context(ctx)?;
    let run = sc.run_controller(0)?;
    let key = format!("controller '{}'", s.pdr.name());
    let inputs = sc.derived.as_ref().map(|r| DerivedInputs {
        chain: &sc.chain,
        record: r,
    });
    let (lambda, _, bound) = s
        .pdr
        .robust_parts(&sc.nominal, &key, inputs)?
        .ok_or_else(|| Error::Config(format!("{key}: not a pdr controller")))?;
    let (xi, d) = xi_and_d(&sc, &run, &lambda, &bound)?;
    let (per, any) = violation_fractions(&xi, &d, sc.plant.dof());
    let measured = final_norm(&run, sc.options.duration, sc.ss_window);
    Ok(PlantRow {
        index: k,
        values: s
            .box_
            .iter()
            .zip(&values)
            .map(|(d, v)| (d.key.clone(), json!(v)))
            .collect(),
        diverged: run.diverged.is_some(),
        violation_fraction: any,
        violation_fraction_per_joint: per,
        measured_final_norm: measured,
        within_prediction: measured <= s.predicted,
    })
}

fn summarise(rows: &[PlantRow]) -> SetSummary {
    let v: Vec<f64> = rows.iter().map(|r| r.violation_fraction).collect();
    let in_force: Vec<&PlantRow> = rows
        .iter()
        .filter(|r| r.violation_fraction == 0.0 && !r.diverged)
        .collect();
    let within = in_force.iter().filter(|r| r.within_prediction).count();
    let norms: Vec<f64> = rows.iter().map(|r| r.measured_final_norm).collect();
    SetSummary {
        plants: rows.len(),
        median_violation_fraction: crate::util::stats::median(&v),
        max_violation_fraction: v.iter().copied().fold(0.0, f64::max),
        plants_with_violation: v.iter().filter(|x| **x > 0.0).count() as f64
            / rows.len().max(1) as f64,
        diverged: rows.iter().filter(|r| r.diverged).count(),
        plants_prediction_in_force: in_force.len(),
        within_prediction_where_in_force: (!in_force.is_empty())
            .then(|| within as f64 / in_force.len() as f64),
        median_measured_final_norm: crate::util::stats::median(&norms),
    }
}

fn pct(x: f64) -> String {
    format!("{:.1} %", 100.0 * x)
}

/// The short table of `uncertainty.md`.
pub fn table(s: &UncertaintySummary) -> String {
    let mut t = format!(
        "# Derived bound on declared uncertainty: {} ({}, ranges from [{}])\n\n\
         Eq. 19 (`|Xi_i| <= d_i`) along {}'s run with `bound = \"derived\"`; out-of-range plants \
         are drawn from the declared box widened {}x about its centre, the box excluded. \
         Predicted ultimate bound on `‖phi‖`: {:.4}.\n\n\
         | set | plants | median violated steps | max violated steps | plants with a violation | diverged | final ‖phi‖ within prediction (where Eq. 19 held) | median final ‖phi‖ |\n\
         |---|---|---|---|---|---|---|---|\n",
        s.scenario,
        s.controller,
        s.source,
        s.controller,
        s.out_of_range_factor,
        s.predicted_ultimate_bound
    );
    for (name, r) in [("in range", &s.in_range), ("out of range", &s.out_of_range)] {
        let within = r
            .within_prediction_where_in_force
            .map_or("n/a".to_string(), |w| {
                format!("{} of {}", pct(w), r.plants_prediction_in_force)
            });
        t += &format!(
            "| {name} | {} | {} | {} | {} | {} | {within} | {:.4} |\n",
            r.plants,
            pct(r.median_violation_fraction),
            pct(r.max_violation_fraction),
            pct(r.plants_with_violation),
            r.diverged,
            r.median_measured_final_norm
        );
    }
    t
}

/// Runs the study on `plants` plants per set (1 to [`MAX_PLANTS`]) on the current rayon pool
/// and writes `{prefix}uncertainty.json` and `{prefix}uncertainty.md`. Every plant builds its
/// own scenario from its own seed, so the files are identical at any thread count.
pub fn uncertainty_study(
    staging: &Staging,
    prefix: &str,
    scenario: &Path,
    plants: usize,
) -> Result<UncertaintySummary> {
    uncertainty_study_with(staging, prefix, scenario, plants, &LoadOptions::default())
}

/// [`uncertainty_study`], the scenario's model files loaded with `load`.
pub(crate) fn uncertainty_study_with(
    staging: &Staging,
    prefix: &str,
    scenario: &Path,
    plants: usize,
    load: &LoadOptions,
) -> Result<UncertaintySummary> {
    check_plants(plants)?;
    let (s, sc) = setup(scenario, load)?;
    let controller = s.pdr.name().to_string();
    outln!(
        "  {}: {controller} with the derived bound on {plants} in-range and {plants} out-of-range plants",
        sc.config.name
    );
    let mut sets = Vec::new();
    for inside in [true, false] {
        let rows = (0..plants)
            .into_par_iter()
            .map(|k| run_plant(&s, inside, k))
            .collect::<Result<Vec<_>>>()?;
        sets.push(rows);
    }
    let u = sc.config.uncertainty.clone().unwrap_or_default();
    let summary = UncertaintySummary {
        scenario: sc.config.name.clone(),
        controller,
        source: u.source.clone().unwrap_or_default(),
        out_of_range_factor: OUT_OF_RANGE_FACTOR,
        predicted_ultimate_bound: s.predicted,
        in_range: summarise(&sets[0]),
        out_of_range: summarise(&sets[1]),
    };
    let doc = json!({
        "scenario": summary.scenario,
        "controller": summary.controller,
        "uncertainty": u,
        "derived": sc.derived,
        "out_of_range_factor": OUT_OF_RANGE_FACTOR,
        "predicted_ultimate_bound": s.predicted,
        "sets": {
            "in_range": { "n": plants, "summary": summary.in_range, "plants": sets[0] },
            "out_of_range": { "n": plants, "summary": summary.out_of_range, "plants": sets[1] },
        },
        "summary": summary,
    });
    staging.write(
        &format!("{prefix}uncertainty.json"),
        serde_json::to_string_pretty(&doc)? + "\n",
    )?;
    staging.write(&format!("{prefix}uncertainty.md"), table(&summary))?;
    Ok(summary)
}

/// Checks a plant count: 1 to [`MAX_PLANTS`].
pub(crate) fn check_plants(plants: usize) -> Result<()> {
    if plants == 0 || plants > MAX_PLANTS {
        return Err(Error::Config(format!(
            "{opt_plants} {plants}: give 1 to {MAX_PLANTS} plants per set",
            opt_plants = Opt::Plants
        )));
    }
    Ok(())
}

/// `cobot-track study uncertainty SCENARIO --out DIR [--plants N] [--threads T]`: writes
/// `DIR/uncertainty/uncertainty.json` and `.md`.
pub fn study_uncertainty(
    scenario: &Path,
    out: &Path,
    plants: usize,
    threads: Option<usize>,
    force: bool,
    load: &LoadOptions,
) -> Result<Outcome> {
    check_plants(plants)?;
    if let Some(t) = threads {
        crate::util::fsguard::cap_threads(t)?;
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| Error::msg(format!("starting the worker threads: {e}")))?;
    let (cfg, dir) = super::run::load_config(scenario, load).context("loading the scenario")?;
    let inputs = super::scenario_inputs(scenario, &cfg, &dir);
    let staging = Staging::create(out, force, "study uncertainty", &refs(&inputs))?;
    let summary =
        pool.install(|| uncertainty_study_with(&staging, "uncertainty/", scenario, plants, load))?;
    let dir = staging.commit()?;
    out!("{}", table(&summary));
    outln!("wrote {}", dir.join("uncertainty").display());
    Ok(Outcome::Done)
}
