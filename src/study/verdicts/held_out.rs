//! Held-out plants: the sets, one plant's runs and verdicts, the held-out fractions and the
//! CSV.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::config::controller::{ControllerConfig, FeedbackGains};
use crate::config::load::LoadOptions;
use crate::config::scenario::ScenarioConfig;
use crate::config::sweep::SweepConfig;
use crate::scenario::ControllerRun;
use crate::sim::config::PlantConfig;
use crate::study::claims;
use crate::study::claims::{Evidence, HeldOut};
use crate::util::error::{Context, Error, Result};

use super::learn::{learning_cost, nominal_gains, run, with_gains, PaperConfigs};

/// A set of held-out plants: plant `i` is the set's `[plant]` with sample `i` of its
/// `[sweep]` applied, in each of the three paper scenarios (their references, durations and
/// controllers), with the plant seed [`held_out_seed`]. The in-distribution set's file
/// declares the paper scenarios' own plant, so only the sampled values differ.
#[derive(Debug, Clone)]
pub struct HeldOutSet {
    /// The set's name: the stem of its CSV file.
    pub name: String,
    /// The scenario file the set comes from, as given.
    pub file: PathBuf,
    pub plant: PlantConfig,
    pub sweep: SweepConfig,
}

impl HeldOutSet {
    /// Loads a set from a scenario file with a `[sweep]` table; its model files are loaded
    /// with `load` (package folders, notices).
    pub fn load(name: &str, path: &Path, load: &LoadOptions) -> Result<Self> {
        let (mut cfg, dir) =
            ScenarioConfig::load(path).with_context(|| format!("loading {}", path.display()))?;
        cfg.load = load.clone();
        let sweep = cfg
            .sweep
            .clone()
            .ok_or_else(|| Error::Config(format!("{}: no [sweep] section", path.display())))?;
        sweep.check(&cfg.plant)?;
        // Every range at both ends before the first held-out plant, as `sweep` does.
        sweep
            .check_ends(&cfg, &dir)
            .with_context(|| format!("held-out set {}: checking [sweep]", path.display()))?;
        let mut plant = cfg.plant;
        // The set's model file resolves beside the set file, whichever scenario it goes in.
        let model = dir.join(&plant.model);
        plant.model = std::path::absolute(&model).map_err(|e| Error::io(&model, e))?;
        Ok(HeldOutSet {
            name: name.into(),
            file: path.to_path_buf(),
            plant,
            sweep,
        })
    }

    /// Whether the set's plants draw anything from their seed (sensor noise or a noise
    /// disturbance): only then can a held-out seed repeat a learning plant.
    pub fn has_random_stream(&self) -> bool {
        let p = &self.plant.perturbation;
        p.sensor_noise.is_some()
            || p.disturbance
                .iter()
                .any(|d| matches!(d, crate::sim::config::DisturbanceConfig::Noise { .. }))
    }

    /// `cfg` on held-out plant `i`, with the values drawn for it. The set gives the plant's
    /// physics (model, perturbations); `cfg` keeps its own timing and sampling (timestep,
    /// integrator, control period, `[plant.sampling]`).
    pub fn on_plant(
        &self,
        cfg: &ScenarioConfig,
        i: usize,
        values: &[f64],
    ) -> Result<ScenarioConfig> {
        let mut c = cfg.clone();
        let own = &cfg.plant;
        c.plant = PlantConfig {
            timestep: own.timestep,
            integrator: own.integrator,
            control_period: own.control_period,
            sampling: own.sampling.clone(),
            ..self.plant.clone()
        };
        crate::sweep::apply_sample(&self.sweep, &mut c.plant, i, values)
            .with_context(|| format!("held-out plant {} of {}", i + 1, self.name))?;
        c.plant.seed = held_out_seed(&self.sweep, i);
        Ok(c)
    }
}

/// The plant seed of held-out plant `i`: the sweep's sample seed cut to 63 bits, so that
/// every held-out plant can be written as a scenario (TOML integers are signed 64-bit).
pub(crate) fn held_out_seed(sweep: &SweepConfig, i: usize) -> u64 {
    crate::util::seeds::sample_seed(sweep.seed, i) & (i64::MAX as u64)
}

/// One held-out plant's evidence: what was drawn, what was measured, what was judged.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantRecord {
    pub index: usize,
    pub seed: u64,
    /// The drawn values, in the order of the sweep's parameters.
    pub values: Vec<f64>,
    /// Named metrics, in a fixed order.
    pub metrics: Vec<(String, f64)>,
    /// Per claim: the verdict (`holds`), then the verdict under each reading.
    pub verdicts: Vec<Vec<bool>>,
    /// Per baseline of [`Extras::baselines`], the same verdicts with the baseline in PDRF's
    /// place. Claim 1 (about the learning) does not apply to a baseline: its entry is
    /// left out of every output.
    pub baseline_verdicts: Vec<Vec<Vec<bool>>>,
}

/// What a held-out plant runs besides the claims' controllers on the step and sine.
#[derive(Debug, Clone, Default)]
pub struct Extras {
    /// Controllers added to the step and sine runs and judged in PDRF's place.
    pub baselines: Vec<ControllerConfig>,
    /// References the learning never saw: (name, scenario, its folder), run with
    /// [`REFERENCE_CONTROLLERS`] (those of the scenario and of `baselines`).
    pub references: Vec<(String, ScenarioConfig, PathBuf)>,
}

/// The (claim, entry) pairs of a held-out plant's verdicts that are not judged there (entry 0
/// is the verdict, entry k reading k): claim 1's "converged" needs a learning run on the
/// plant. They have no CSV column and no held-out fraction.
pub(crate) const NOT_JUDGED: [(usize, usize); 1] = [(0, 2)];

/// The controllers the held-out step and sine runs keep: the claims' and the baselines'.
pub(crate) const JUDGED: [&str; 6] = [
    "PD",
    "PDR",
    "PDRF",
    "PDR_corner",
    "PDR_matched",
    "CT_matched",
];

/// The controllers a held-out reference runs.
pub(crate) const REFERENCE_CONTROLLERS: [&str; 4] = ["PDR", "PDRF", "PDR_corner", "CT_matched"];

/// `cfg` with the learned `gains` in PDRF, only the controllers in `keep`, and the
/// `extra` controllers among `keep` (or all of them when `keep` is empty) appended.
pub(crate) fn with_extras(
    cfg: &ScenarioConfig,
    gains: &FeedbackGains,
    keep: &[&str],
    extra: &[ControllerConfig],
) -> ScenarioConfig {
    let mut c = with_gains(cfg, gains, keep);
    c.controllers.extend(
        extra
            .iter()
            .filter(|k| keep.is_empty() || keep.contains(&k.name()))
            .cloned(),
    );
    c
}

/// The metrics a held-out row records of one scenario's runs.
fn run_metrics(what: &str, runs: &[ControllerRun], out: &mut Vec<(String, f64)>) {
    for r in runs {
        let diverged = r.diverged.as_ref().map_or(f64::NAN, |d| d.time);
        out.push((format!("{what}_{}_diverged_at_s", r.name), diverged));
        out.push((
            format!("{what}_{}_effort", r.name),
            claims::effort_split(r, 0.0)[0],
        ));
        for (j, m) in r.metrics.iter().enumerate() {
            let k = format!("{what}_{}_j{}", r.name, j + 1);
            out.push((format!("{k}_rmse_deg"), m.rmse_deg));
            out.push((format!("{k}_ss_max_abs_deg"), m.ss_max_abs_deg));
            out.push((format!("{k}_ss_mean_abs_deg"), m.ss_mean_abs_deg));
            if what == "step" {
                let s = m.settling_time_s.unwrap_or(f64::INFINITY);
                out.push((format!("{k}_settling_time_s"), s));
            }
        }
    }
}

/// The claims' verdicts under every reading on step and sine runs, without a learning
/// (claim 1's entries are then its test on no iterations: callers replace or drop them).
pub(crate) fn judge_runs(step: &[ControllerRun], sine: &[ControllerRun]) -> Vec<Vec<bool>> {
    claims::reading_verdicts(&Evidence {
        learning: &[],
        step,
        sine,
        sine_limited: None,
    })
}

/// One held-out plant: its metrics and the verdicts of claims 1 to 5 under every reading,
/// for PDRF and for each baseline of `extras`.
fn judge_plant(
    cfgs: &PaperConfigs,
    set: &HeldOutSet,
    i: usize,
    gains: &FeedbackGains,
    nominal: &FeedbackGains,
    extras: &Extras,
) -> Result<PlantRecord> {
    let values = set.sweep.draw(i);
    let on_plant = |c: &ScenarioConfig, keep: &[&str]| {
        set.on_plant(&with_extras(c, gains, keep, &extras.baselines), i, &values)
    };
    let mut step = run(
        &on_plant(&cfgs.step.0, &JUDGED)?,
        &cfgs.step.1,
        "held-out step",
    )?;
    let mut sine = run(
        &on_plant(&cfgs.sine.0, &JUDGED)?,
        &cfgs.sine.1,
        "held-out sine",
    )?;
    let judge = judge_runs;
    let mut v = judge(&step, &sine);
    let baseline_verdicts: Vec<Vec<Vec<bool>>> = extras
        .baselines
        .iter()
        .map(|b| crate::study::baselines::as_pdrf(&mut step, &mut sine, b.name(), judge))
        .collect();
    let lc = set.on_plant(&cfgs.learn.0, i, &values)?;
    let q_nominal = learning_cost(&lc, &cfgs.learn.1, nominal)?;
    let q_learned = learning_cost(&lc, &cfgs.learn.1, gains)?;
    let low = matches!((q_nominal, q_learned), (Some(a), Some(b)) if b <= 0.2 * a);
    // Claim 1 on a held-out plant: its own test, for the verdict and the "falls fast"
    // reading; "converged" is not judged there ([`NOT_JUDGED`]: false here, no CSV column).
    v[0].iter_mut().for_each(|x| *x = low);
    for &(c, k) in &NOT_JUDGED {
        v[c][k] = false;
    }
    let mut metrics = vec![
        (
            "learning_cost_nominal_gains".to_string(),
            q_nominal.unwrap_or(f64::NAN),
        ),
        (
            "learning_cost_learned_gains".to_string(),
            q_learned.unwrap_or(f64::NAN),
        ),
    ];
    run_metrics("step", &step, &mut metrics);
    run_metrics("sine", &sine, &mut metrics);
    for (name, c, dir) in &extras.references {
        let runs = run(&on_plant(c, &REFERENCE_CONTROLLERS)?, dir, name)?;
        run_metrics(name, &runs, &mut metrics);
    }
    Ok(PlantRecord {
        index: i,
        seed: held_out_seed(&set.sweep, i),
        values,
        metrics,
        verdicts: v,
        baseline_verdicts,
    })
}

/// The first `n` plants of a held-out set, judged with `gains`, in order.
pub fn held_out(
    cfgs: &PaperConfigs,
    set: &HeldOutSet,
    gains: &FeedbackGains,
    n: usize,
    extras: &Extras,
) -> Result<Vec<PlantRecord>> {
    let nominal = nominal_gains(&cfgs.learn.0)?;
    let done = std::sync::atomic::AtomicUsize::new(0);
    let every = (n / 10).max(1);
    (0..n)
        .into_par_iter()
        .map(|i| {
            let r = judge_plant(cfgs, set, i, gains, &nominal, extras);
            let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            if k.is_multiple_of(every) || k == n {
                outln!("   [{k}/{n}] held-out plants of {} judged", set.name);
            }
            r
        })
        .collect()
}

/// Per claim, the fraction of plants on which it holds: first the verdict, then each
/// reading (`None` for no plants).
pub fn fractions(records: &[PlantRecord]) -> Vec<Vec<Option<HeldOut>>> {
    fractions_of(records, |r| &r.verdicts)
}

/// [`fractions`] of baseline `b` (claim 1 included; it does not apply to a baseline).
pub(crate) fn baseline_fractions(records: &[PlantRecord], b: usize) -> Vec<Vec<Option<HeldOut>>> {
    fractions_of(records, |r| &r.baseline_verdicts[b])
}

fn fractions_of(
    records: &[PlantRecord],
    of: impl Fn(&PlantRecord) -> &Vec<Vec<bool>>,
) -> Vec<Vec<Option<HeldOut>>> {
    let n = records.len();
    let Some(first) = records.first() else {
        return Vec::new();
    };
    of(first)
        .iter()
        .enumerate()
        .map(|(c, row)| {
            (0..row.len())
                .map(|k| HeldOut::from_counts(records.iter().filter(|r| of(r)[c][k]).count(), n))
                .collect()
        })
        .collect()
}

/// A held-out set as CSV: index, seed, one column per drawn parameter (named by its
/// target), every metric, every verdict judged there (`claim1`, `claim1_reading1`, ...;
/// not those of [`NOT_JUDGED`]), and each
/// baseline's verdicts on claims 2 to 5 (`PDR_corner_claim2`, ...), in `baselines`' order.
pub fn held_out_csv(set: &HeldOutSet, records: &[PlantRecord], baselines: &[&str]) -> String {
    let mut out = String::from("index,seed");
    for p in &set.sweep.parameters {
        out.push(',');
        out.push_str(&p.target);
    }
    let header = |out: &mut String, prefix: &str, rows: &[Vec<bool>], from: usize| {
        for (c, row) in rows.iter().enumerate().skip(from) {
            out.push_str(&format!(",{prefix}claim{}", c + 1));
            for k in (1..row.len()).filter(|k| !NOT_JUDGED.contains(&(c, *k))) {
                out.push_str(&format!(",{prefix}claim{}_reading{k}", c + 1));
            }
        }
    };
    if let Some(r) = records.first() {
        for (k, _) in &r.metrics {
            out.push(',');
            out.push_str(k);
        }
        header(&mut out, "", &r.verdicts, 0);
        for (b, rows) in baselines.iter().zip(&r.baseline_verdicts) {
            header(&mut out, &format!("{b}_"), rows, 1);
        }
    }
    out.push('\n');
    let bits = |out: &mut String, rows: &[Vec<bool>], from: usize| {
        for (c, row) in rows.iter().enumerate().skip(from) {
            for (k, b) in row.iter().enumerate() {
                if !NOT_JUDGED.contains(&(c, k)) {
                    out.push_str(if *b { ",1" } else { ",0" });
                }
            }
        }
    };
    for r in records {
        out.push_str(&format!("{},{}", r.index, r.seed));
        for v in r.values.iter().chain(r.metrics.iter().map(|(_, v)| v)) {
            out.push_str(&format!(",{v:e}"));
        }
        bits(&mut out, &r.verdicts, 0);
        for rows in r.baseline_verdicts.iter().take(baselines.len()) {
            bits(&mut out, rows, 1);
        }
        out.push('\n');
    }
    out
}
