//! How far the claims' verdicts carry: on held-out plants, and under the choices the paper
//! leaves open (docs/metrics.md#held-out-plants-and-sensitivity).
//!
//! - **Held-out plants.** Plant `i` of the held-out set is sample `i` of the `[sweep]` of
//!   `paper_sweep.toml` (its values from the sweep seed, its plant seed
//!   `seeds::sample_seed(sweep.seed, i)`), applied to the step, sine and learning scenarios.
//!   The learned gains are judged there without re-learning; [`check_disjoint`] refuses a
//!   held-out plant seed that a learning run also used. Claim 1 is judged per plant as
//!   "the learned gains' cost is at most 20 % of the nominal gains' cost"; claims 2 to 5 by
//!   their own criteria.
//! - **Sensitivity.** Each [`Variant`] edits the three paper scenarios (never the learner),
//!   re-learns and re-judges the claims on the nominal plant.
//!
//! Plants and variants run in parallel on the current rayon pool; results are collected in
//! order, so they are identical at any thread count.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::closed_loop::Observer;
use crate::closed_loop::StepRecord;
use crate::config::controller::{ControllerConfig, FeedbackGains, PerJoint};
use crate::config::learning::LearnScheme;
use crate::config::scenario::{InitialConfig, ScenarioConfig};
use crate::config::sweep::SweepConfig;
use crate::learning::{Checkpoint, LearnRow, Learner};
use crate::scenario::ControllerRun;
use crate::sim::config::{JointPerturbation, PlantConfig};
use crate::sim::Plant;
use crate::study::claims::{self, Evidence, HeldOut};
use crate::util::error::{Context, Error, Result};

/// Held-out plants the reproduction evaluates.
pub const HELD_OUT_PLANTS: usize = 200;

/// The controllers the claims compare (computed torque is left out of the held-out runs).
const CLAIMED: [&str; 3] = ["PD", "PDR", "PDRF"];

/// The torque limits of the "realistic limits" variant and claim 4's limited runs [N m],
/// joint 1 then joint 2 (docs/metrics.md#held-out-plants-and-sensitivity says why).
pub const TORQUE_LIMITS: [f64; 2] = [50.0, 15.0];

/// The three paper scenarios, each with the folder its paths resolve against.
#[derive(Debug, Clone)]
pub struct PaperConfigs {
    pub learn: (ScenarioConfig, PathBuf),
    pub step: (ScenarioConfig, PathBuf),
    pub sine: (ScenarioConfig, PathBuf),
}

impl PaperConfigs {
    /// Loads paper_learn.toml, paper_step.toml and paper_sine.toml from `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        let one = |f: &str| {
            let p = dir.join(f);
            ScenarioConfig::load(&p).with_context(|| format!("loading {}", p.display()))
        };
        Ok(PaperConfigs {
            learn: one("paper_learn.toml")?,
            step: one("paper_step.toml")?,
            sine: one("paper_sine.toml")?,
        })
    }

    fn all_mut(&mut self) -> [&mut ScenarioConfig; 3] {
        [&mut self.learn.0, &mut self.step.0, &mut self.sine.0]
    }
}

/// `cfg` with every PDRF controller replaced by the same robust law with `gains` written in
/// (no gains file read), and only the controllers in `keep` (all when empty).
pub fn with_gains(cfg: &ScenarioConfig, gains: &FeedbackGains, keep: &[&str]) -> ScenarioConfig {
    let mut c = cfg.clone();
    if !keep.is_empty() {
        c.controllers.retain(|k| keep.contains(&k.name()));
    }
    for k in c.controllers.iter_mut() {
        if let ControllerConfig::Pdrf {
            name,
            s,
            kappa,
            bound,
            ..
        } = k
        {
            *k = ControllerConfig::Pdr {
                name: name.clone(),
                kp: gains.kp.clone(),
                kd: gains.kd.clone(),
                gains: None,
                s: s.clone(),
                kappa: kappa.clone(),
                bound: bound.clone(),
            };
        }
    }
    c
}

/// Runs a scenario's controllers.
fn run(cfg: &ScenarioConfig, dir: &Path, what: &str) -> Result<Vec<ControllerRun>> {
    let mut sc = cfg
        .build(dir)
        .with_context(|| format!("building the {what}"))?;
    sc.run_all()
}

/// Learns on a learning scenario from scratch, asking `stop` between iterations; the rows
/// and the learned (final) gains.
pub fn learn(
    cfg: &ScenarioConfig,
    dir: &Path,
    stop: Stop,
) -> Result<(Vec<LearnRow>, FeedbackGains)> {
    let sc = cfg.build(dir).context("building the learning scenario")?;
    finish_learning(Learner::new(sc).context("setting up the learning")?, stop)
}

/// Every plant seed a learning run of `cfg` uses: its plant seed, and with `vary_seed` the
/// seed of every iteration.
pub fn learning_seeds(cfg: &ScenarioConfig) -> BTreeSet<u64> {
    let mut out = BTreeSet::from([cfg.plant.seed]);
    if let Some(l) = &cfg.learning {
        if l.vary_seed {
            out.extend(
                (0..l.iterations as usize)
                    .map(|i| crate::util::seeds::sample_seed(cfg.plant.seed, i)),
            );
        }
    }
    out
}

/// The plant seeds of the first `n` held-out plants.
pub fn held_out_seeds(sweep: &SweepConfig, n: usize) -> Vec<u64> {
    (0..n).map(|i| held_out_seed(sweep, i)).collect()
}

/// Fails when a held-out plant seed is also a learning seed.
pub fn check_disjoint(held_out: &[u64], learning: &BTreeSet<u64>) -> Result<()> {
    match held_out.iter().position(|s| learning.contains(s)) {
        Some(i) => Err(Error::Config(format!(
            "held-out plant {} has seed {}, which a learning run also uses; choose another [sweep] seed",
            i + 1,
            held_out[i]
        ))),
        None => Ok(()),
    }
}

/// The nominal gains of the learning scenario's learned controller.
fn nominal_gains(learn: &ScenarioConfig) -> Result<FeedbackGains> {
    let name = learn.learning.as_ref().map(|l| l.controller.as_str());
    learn
        .controllers
        .iter()
        .find_map(|c| match c {
            ControllerConfig::Pdr {
                name: n, kp, kd, ..
            } if Some(n.as_str()) == name => Some(FeedbackGains {
                kp: kp.clone(),
                kd: kd.clone(),
            }),
            _ => None,
        })
        .ok_or_else(|| {
            Error::Config("the learning scenario names no PDR controller to learn".into())
        })
}

/// The learning cost Q = integral of e^T C1 e + e_dot^T C2 e_dot (paper Eq. 23) of one run.
struct Cost {
    c1: Vec<f64>,
    c2: Vec<f64>,
    dt: f64,
    q: f64,
}

impl Observer for Cost {
    fn record(&mut self, r: &StepRecord) {
        for j in 0..r.q.len() {
            let (e, ed) = (r.q[j] - r.q_ref[j], r.qd[j] - r.qd_ref[j]);
            self.q += (self.c1[j] * e * e + self.c2[j] * ed * ed) * self.dt;
        }
    }

    fn wants_lyapunov(&self) -> bool {
        false
    }
}

/// The learning cost of one run of the learning scenario's learned controller with `gains`
/// (`None`: the run diverged).
fn learning_cost(cfg: &ScenarioConfig, dir: &Path, gains: &FeedbackGains) -> Result<Option<f64>> {
    let l = cfg
        .learning
        .as_ref()
        .ok_or_else(|| Error::Config("the learning scenario has no [learning]".into()))?;
    let mut c = cfg.clone();
    for k in c.controllers.iter_mut() {
        if let ControllerConfig::Pdr { name, kp, kd, .. } = k {
            if *name == l.controller {
                (*kp, *kd) = (gains.kp.clone(), gains.kd.clone());
            }
        }
    }
    let mut sc = c.build(dir).context("building the learning scenario")?;
    let k = sc
        .controller_index(&l.controller)
        .ok_or_else(|| Error::Config(format!("no controller '{}'", l.controller)))?;
    let mut obs = Cost {
        c1: l.c1.clone(),
        c2: l.c2.clone(),
        dt: sc.plant.control_period(),
        q: 0.0,
    };
    let out = sc.simulate(k, &mut obs)?;
    Ok(out.diverged.is_none().then_some(obs.q))
}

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
    /// Loads a set from a scenario file with a `[sweep]` table.
    pub fn load(name: &str, path: &Path) -> Result<Self> {
        let (cfg, dir) =
            ScenarioConfig::load(path).with_context(|| format!("loading {}", path.display()))?;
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
pub fn held_out_seed(sweep: &SweepConfig, i: usize) -> u64 {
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
pub const NOT_JUDGED: [(usize, usize); 1] = [(0, 2)];

/// The controllers the held-out step and sine runs keep: the claims' and the baselines'.
pub const JUDGED: [&str; 6] = [
    "PD",
    "PDR",
    "PDRF",
    "PDR_corner",
    "PDR_matched",
    "CT_matched",
];

/// The controllers a held-out reference runs.
pub const REFERENCE_CONTROLLERS: [&str; 4] = ["PDR", "PDRF", "PDR_corner", "CT_matched"];

/// `cfg` with the learned `gains` in PDRF, only the controllers in `keep`, and the
/// `extra` controllers among `keep` (or all of them when `keep` is empty) appended.
pub fn with_extras(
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
pub fn judge_runs(step: &[ControllerRun], sine: &[ControllerRun]) -> Vec<Vec<bool>> {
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
pub fn baseline_fractions(records: &[PlantRecord], b: usize) -> Vec<Vec<Option<HeldOut>>> {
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

/// One edit of the open choices.
#[derive(Debug, Clone, PartialEq)]
pub enum Edit {
    /// The learning's upper gain bounds (kp1, kd1, kp2, kd2, ...).
    GainMax(Vec<f64>),
    /// The learning's upper gain bounds times a factor.
    GainMaxScale(f64),
    /// The learning's iterations times a factor.
    Iterations(f64),
    /// The plant seed of all three scenarios.
    Seed(u64),
    /// Each learning iteration starts at rest at q = 0 instead of on the reference.
    FromRest,
    /// Torque limits per joint [N m] on the plant of all three scenarios.
    TorqueLimits(Vec<f64>),
    /// kappa of every robust controller (PDR, PDRF and the learned one).
    Kappa(f64),
    /// Hardware-like sampling on all three scenarios ([`crate::study::margins::hardware_like`]).
    HardwareLike,
}

/// The name of the hardware-like variant, whose verdicts the claims table shows as a column.
pub const HARDWARE_VARIANT: &str =
    "hardware-like sampling: 1 kHz, 1 ms delay, 2^17 counts/rev, velocity filtered at 100 Hz";

/// A variant of the open choices: a label and the edit.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    pub name: String,
    pub edit: Edit,
}

/// The variants of the reproduction's sensitivity study (the baseline, the scenarios as
/// they are, is not among them).
pub fn variants() -> Vec<Variant> {
    let v = |name: &str, edit| Variant {
        name: name.into(),
        edit,
    };
    vec![
        v(
            "gain box: upper bounds at the paper's learned gains (1200, 120, 300, 20)",
            Edit::GainMax(vec![1200.0, 120.0, 300.0, 20.0]),
        ),
        v("gain box: twice the upper bounds", Edit::GainMaxScale(2.0)),
        v("iterations: half", Edit::Iterations(0.5)),
        v("iterations: double", Edit::Iterations(2.0)),
        v("seed 2", Edit::Seed(2)),
        v("seed 3", Edit::Seed(3)),
        v("learning starts at rest", Edit::FromRest),
        v(
            "torque limits 50 / 15 N m (learning and comparisons)",
            Edit::TorqueLimits(TORQUE_LIMITS.to_vec()),
        ),
        v("kappa 5 (10 x the scenarios' 0.5)", Edit::Kappa(5.0)),
        v(HARDWARE_VARIANT, Edit::HardwareLike),
    ]
}

/// Sets a torque limit on every joint of a plant configuration (joints named as in
/// `names`, limits in the same order).
pub fn set_torque_limits(plant: &mut PlantConfig, names: &[String], limits: &[f64]) {
    let joints = &mut plant.perturbation.joints;
    for (name, lim) in names.iter().zip(limits) {
        JointPerturbation::entry(joints, name).torque_limit = Some(*lim);
    }
}

/// The joint names of the paper arm's plant, in order.
pub const PAPER_JOINTS: [&str; 2] = ["joint1", "joint2"];

/// Applies an edit to the three scenarios.
pub fn apply(cfgs: &mut PaperConfigs, edit: &Edit) -> Result<()> {
    let learning = cfgs
        .learn
        .0
        .learning
        .as_mut()
        .ok_or_else(|| Error::Config("paper_learn.toml has no [learning]".into()))?;
    match edit {
        Edit::GainMax(m) => learning.es.max = m.clone(),
        Edit::GainMaxScale(f) => learning.es.max.iter_mut().for_each(|m| *m *= f),
        Edit::Iterations(f) => {
            learning.iterations = ((learning.iterations as f64 * f).round() as u64).max(1)
        }
        Edit::Seed(s) => cfgs.all_mut().into_iter().for_each(|c| c.plant.seed = *s),
        Edit::FromRest => {
            let n = PAPER_JOINTS.len();
            cfgs.learn.0.initial = Some(InitialConfig {
                q: vec![0.0; n],
                qd: vec![0.0; n],
                keyframe: None,
            });
        }
        Edit::TorqueLimits(l) => {
            let names: Vec<String> = PAPER_JOINTS.iter().map(|s| s.to_string()).collect();
            for c in cfgs.all_mut() {
                set_torque_limits(&mut c.plant, &names, l);
            }
        }
        Edit::Kappa(k) => {
            for c in cfgs.all_mut() {
                for ctrl in c.controllers.iter_mut() {
                    if let ControllerConfig::Pdr { kappa, .. }
                    | ControllerConfig::Pdrf { kappa, .. } = ctrl
                    {
                        *kappa = PerJoint::All(*k);
                    }
                }
            }
        }
        Edit::HardwareLike => {
            for c in cfgs.all_mut() {
                *c = crate::study::margins::hardware_like(c);
            }
        }
    }
    Ok(())
}

/// One variant's outcome: the learned gains and the verdicts of claims 1 to 5.
#[derive(Debug, Clone, PartialEq)]
pub struct VariantOutcome {
    pub name: String,
    pub gains: FeedbackGains,
    pub verdicts: Vec<bool>,
}

/// Whether every plant seed of the paper scenarios goes unused when learning: no plant draws
/// random numbers, learning runs on the scenario's own plant, and the tuner is the
/// sinusoidal extremum seeking (SPSA draws its signs from the plant seed by default).
fn seeds_unused(cfgs: &PaperConfigs) -> bool {
    let learning = cfgs.learn.0.learning.as_ref();
    learning.is_some_and(|l| l.plants <= 1 && sinusoidal_es(&cfgs.learn.0))
        && [&cfgs.learn.0, &cfgs.step.0, &cfgs.sine.0]
            .iter()
            .all(|c| !c.plant.has_random_streams())
}

/// Whether the learning scenario's tuner is the sinusoidal extremum seeking (whose steps
/// depend on neither the budget nor any seed).
fn sinusoidal_es(learn: &ScenarioConfig) -> bool {
    let (Some(l), Ok(g)) = (learn.learning.as_ref(), nominal_gains(learn)) else {
        return false;
    };
    matches!(
        l.resolved_scheme(g.kp.len() + g.kd.len()),
        Ok(LearnScheme::Es)
    )
}

/// Whether variant `v` provably learns, for a while, what the baseline learning (the
/// unedited scenarios') learns, so that it can start from the baseline's result
/// ([`continued_learning`]): another plant seed when the seeds go unused ([`seeds_unused`]),
/// or more iterations with the sinusoidal extremum seeking and no stopping rule.
pub fn starts_from_baseline(base: &PaperConfigs, v: &Variant) -> bool {
    let Some(l) = base.learn.0.learning.as_ref() else {
        return false;
    };
    match &v.edit {
        Edit::Seed(_) => seeds_unused(base),
        Edit::Iterations(f) => *f >= 1.0 && sinusoidal_es(&base.learn.0) && l.stop.is_none(),
        _ => false,
    }
}

/// A learning of the variant `v` that starts from the baseline's (the reproduction's own
/// learning on the unedited scenarios, as its checkpoint) instead of from scratch, where
/// the variant provably learns the same iterations as the baseline:
///
/// - another plant seed, when the seeds go unused ([`seeds_unused`]): the same run, so the
///   baseline as it is;
/// - more iterations, with the sinusoidal extremum seeking and no stopping rule (its steps
///   do not depend on the budget): the baseline's iterations, then the rest.
///
/// `None`: learn from scratch.
fn continued_learning(
    cfgs: &PaperConfigs,
    v: &Variant,
    base: &PaperConfigs,
    baseline: Option<&Checkpoint>,
    stop: Stop,
) -> Result<Option<(Vec<LearnRow>, FeedbackGains)>> {
    let (Some(cp), Some(l)) = (baseline, cfgs.learn.0.learning.as_ref()) else {
        return Ok(None);
    };
    if !starts_from_baseline(base, v) || l.iterations < cp.state.iteration {
        return Ok(None);
    }
    let sc = cfgs
        .learn
        .0
        .build(&cfgs.learn.1)
        .context("building the learning scenario")?;
    let mut learner = Learner::new(sc).context("setting up the learning")?;
    // The checkpoint is the baseline's, whose settings differ from the variant's in the
    // seed or the budget only: tie it to the variant's inputs. Its state and rows are still
    // checked against the variant's bounds.
    let own = learner.checkpoint();
    let mut cp = cp.clone();
    (cp.fingerprint, cp.inputs) = (own.fingerprint, own.inputs);
    if learner.restore(cp).is_err() {
        // Not the baseline's scenario after all: learn from scratch.
        return Ok(None);
    }
    Ok(Some(finish_learning(learner, stop)?))
}

/// Asked between learning iterations: `true` stops the learning with an error (the
/// command was interrupted).
pub type Stop<'a> = &'a (dyn Fn() -> bool + Sync);

/// Runs a learner to its budget; the rows and the learned (final) gains.
fn finish_learning(mut learner: Learner, stop: Stop) -> Result<(Vec<LearnRow>, FeedbackGains)> {
    let total = learner.config().iterations;
    while learner.done() < total {
        if stop() {
            return Err(Error::Usage(format!(
                "interrupted at learning iteration {}",
                learner.done()
            )));
        }
        learner.step()?;
    }
    if learner.tuner().state().first_cost.is_none() {
        return Err(Error::Config(format!(
            "every one of the {total} learning iterations diverged; no gains were learned"
        )));
    }
    Ok((learner.rows().to_vec(), learner.gains_file().final_gains))
}

/// Re-learns and re-judges under one variant. With `baseline`, the checkpoint of the
/// learning on the unedited scenarios, a variant that provably repeats some of it starts
/// from there (the same numbers, bit for bit, as learning it from scratch).
pub fn judge_variant(
    base: &PaperConfigs,
    v: &Variant,
    baseline: Option<&Checkpoint>,
    stop: Stop,
) -> Result<VariantOutcome> {
    let mut cfgs = base.clone();
    apply(&mut cfgs, &v.edit)?;
    let ctx = || format!("sensitivity variant '{}'", v.name);
    let continued = continued_learning(&cfgs, v, base, baseline, stop).with_context(ctx)?;
    let (rows, gains) = match continued {
        Some(learned) => learned,
        None => learn(&cfgs.learn.0, &cfgs.learn.1, stop).with_context(ctx)?,
    };
    let step = run(
        &with_gains(&cfgs.step.0, &gains, &CLAIMED),
        &cfgs.step.1,
        "step",
    )
    .with_context(ctx)?;
    let sine = run(
        &with_gains(&cfgs.sine.0, &gains, &CLAIMED),
        &cfgs.sine.1,
        "sine",
    )
    .with_context(ctx)?;
    let verdicts = claims::verdicts(&Evidence {
        learning: &rows,
        step: &step,
        sine: &sine,
        sine_limited: None,
    });
    Ok(VariantOutcome {
        name: v.name.clone(),
        gains,
        verdicts,
    })
}

/// Every variant, in parallel (each learning is sequential), in the order given; `baseline`
/// as in [`judge_variant`].
pub fn sensitivity(
    base: &PaperConfigs,
    vs: &[Variant],
    baseline: Option<&Checkpoint>,
    stop: Stop,
) -> Result<Vec<VariantOutcome>> {
    vs.par_iter()
        .map(|v| judge_variant(base, v, baseline, stop))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> PaperConfigs {
        PaperConfigs::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")).unwrap()
    }

    #[test]
    fn written_in_gains_run_like_the_gains_file() {
        let cfgs = paper();
        let text = std::fs::read_to_string(cfgs.sine.1.join("paper_gains.toml")).unwrap();
        let file: crate::config::learning::GainsFile = toml::from_str(&text).unwrap();
        let from_file = run(&cfgs.sine.0, &cfgs.sine.1, "sine").unwrap();
        let inline = run(
            &with_gains(&cfgs.sine.0, &file.final_gains, &CLAIMED),
            &cfgs.sine.1,
            "sine",
        )
        .unwrap();
        let pick = |runs: &[ControllerRun]| {
            runs.iter()
                .find(|r| r.name == "PDRF")
                .unwrap()
                .metrics
                .clone()
        };
        assert_eq!(pick(&from_file), pick(&inline));
        assert_eq!(inline.len(), 3, "computed torque is left out");
    }

    #[test]
    fn held_out_seeds_are_disjoint_from_the_learning_seeds() {
        let cfgs = paper();
        let sweep_path = cfgs.sine.1.join("paper_sweep.toml");
        let (sw, _) = ScenarioConfig::load(&sweep_path).unwrap();
        let sweep = sw.sweep.unwrap();
        let held = held_out_seeds(&sweep, HELD_OUT_PLANTS);
        assert_eq!(held.iter().collect::<BTreeSet<_>>().len(), HELD_OUT_PLANTS);
        let mut learning = learning_seeds(&cfgs.learn.0);
        for v in variants() {
            let mut c = cfgs.clone();
            apply(&mut c, &v.edit).unwrap();
            learning.extend(learning_seeds(&c.learn.0));
        }
        assert!(learning.contains(&1) && learning.contains(&2) && learning.contains(&3));
        check_disjoint(&held, &learning).unwrap();
        // A learning run on held-out plant 5's seed is refused, naming the plant.
        learning.insert(held[4]);
        let e = check_disjoint(&held, &learning).unwrap_err().to_string();
        assert!(e.contains("held-out plant 5"), "{e}");
        // With vary_seed, every iteration's seed counts.
        let mut lc = cfgs.learn.0.clone();
        lc.learning.as_mut().unwrap().vary_seed = true;
        assert_eq!(learning_seeds(&lc).len(), 501);
    }

    #[test]
    fn held_out_fractions_are_the_same_on_one_and_two_threads() {
        let cfgs = paper();
        let set = HeldOutSet::load("ood", &cfgs.sine.1.join("paper_heldout_ood.toml")).unwrap();
        let text = std::fs::read_to_string(cfgs.sine.1.join("paper_gains.toml")).unwrap();
        let file: crate::config::learning::GainsFile = toml::from_str(&text).unwrap();
        let on = |t: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .unwrap()
                .install(|| {
                    held_out(&cfgs, &set, &file.final_gains, 4, &Extras::default()).unwrap()
                })
        };
        let (a, b) = (on(1), on(2));
        // Bit for bit (the CSV writes every number in round-trip form; NaN != NaN).
        assert_eq!(held_out_csv(&set, &a, &[]), held_out_csv(&set, &b, &[]));
        assert_eq!(fractions(&a), fractions(&b));
        let f = fractions(&a);
        // Claims 1 to 5 with 2, 1, 2, 3 and 2 readings beside the verdict.
        let widths: Vec<usize> = f.iter().map(Vec::len).collect();
        assert_eq!(widths, [3, 2, 3, 4, 3]);
        assert!(f
            .iter()
            .flatten()
            .all(|h| h.as_ref().is_some_and(|h| h.n == 4)));
        // One CSV row per plant, the seed representable in TOML, a column per parameter.
        let csv = held_out_csv(&set, &a, &[]);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 5);
        let header: Vec<&str> = lines[0].split(',').collect();
        assert_eq!(&header[..3], ["index", "seed", "body.link2.mass_scale"]);
        assert!(header.contains(&"payload.mass") && header.contains(&"claim4_reading3"));
        for (r, line) in a.iter().zip(&lines[1..]) {
            assert!(r.seed <= i64::MAX as u64);
            assert_eq!(line.split(',').count(), header.len());
        }
        assert!(set.has_random_stream());
    }

    #[test]
    fn variants_continued_from_the_baseline_learn_what_they_would_from_scratch() {
        let mut base = paper();
        let l = base.learn.0.learning.as_mut().unwrap();
        l.iterations = 12;
        base.learn.0.duration = 0.5;
        base.learn.0.metrics.steady_state_window = None;
        let sc = base.learn.0.build(&base.learn.1).unwrap();
        let baseline = finish_learning(Learner::new(sc).unwrap(), &|| false).unwrap();
        let sc = base.learn.0.build(&base.learn.1).unwrap();
        let mut learner = Learner::new(sc).unwrap();
        while learner.done() < 12 {
            learner.step().unwrap();
        }
        let cp = learner.checkpoint();
        assert_eq!(learner.rows(), &baseline.0[..]);
        assert!(seeds_unused(&base));
        for edit in [Edit::Seed(7), Edit::Iterations(2.0), Edit::Iterations(0.5)] {
            let v = Variant {
                name: format!("{edit:?}"),
                edit: edit.clone(),
            };
            let mut cfgs = base.clone();
            apply(&mut cfgs, &v.edit).unwrap();
            let continued = continued_learning(&cfgs, &v, &base, Some(&cp), &|| false).unwrap();
            // Fewer iterations than the baseline: learned from scratch.
            assert_eq!(
                continued.is_some(),
                edit != Edit::Iterations(0.5),
                "{edit:?}"
            );
            let Some((rows, gains)) = continued else {
                continue;
            };
            let (rows0, gains0) = learn(&cfgs.learn.0, &cfgs.learn.1, &|| false).unwrap();
            assert_eq!(format!("{rows:?}"), format!("{rows0:?}"), "{edit:?}");
            assert_eq!(format!("{gains:?}"), format!("{gains0:?}"), "{edit:?}");
            let want = if edit == Edit::Seed(7) { 12 } else { 24 };
            assert_eq!(rows.len(), want);
        }
        // A plant that draws random numbers: its seed matters, and nothing is reused.
        let mut noisy = base.clone();
        noisy.sine.0.plant.perturbation.sensor_noise =
            Some(crate::sim::config::SensorNoiseConfig {
                q_std: vec![1e-4; 2],
                qd_std: vec![1e-3; 2],
            });
        assert!(!seeds_unused(&noisy));
    }

    #[test]
    fn edits_change_what_they_name() {
        let base = paper();
        let mut c = base.clone();
        apply(&mut c, &Edit::GainMaxScale(2.0)).unwrap();
        assert_eq!(
            c.learn.0.learning.as_ref().unwrap().es.max,
            vec![4000.0, 400.0, 1000.0, 100.0]
        );
        let mut c = base.clone();
        apply(&mut c, &Edit::Iterations(0.5)).unwrap();
        assert_eq!(c.learn.0.learning.as_ref().unwrap().iterations, 250);
        let mut c = base.clone();
        apply(&mut c, &Edit::TorqueLimits(vec![50.0, 15.0])).unwrap();
        for s in [&c.learn.0, &c.step.0, &c.sine.0] {
            let lims: Vec<_> = s
                .plant
                .perturbation
                .joints
                .iter()
                .map(|j| j.torque_limit)
                .collect();
            assert_eq!(lims, vec![Some(50.0), Some(15.0)]);
        }
        let mut c = base.clone();
        apply(&mut c, &Edit::FromRest).unwrap();
        assert_eq!(c.learn.0.initial.as_ref().unwrap().qd, vec![0.0, 0.0]);
        assert_eq!(
            c.step.0.fingerprint(),
            base.step.0.fingerprint(),
            "the comparisons are untouched"
        );
        let mut c = base.clone();
        apply(&mut c, &Edit::HardwareLike).unwrap();
        for s in [&c.learn.0, &c.step.0, &c.sine.0] {
            assert_eq!(s.plant.control_period, Some(0.001));
            assert_eq!(s.plant.sampling.delay, Some(0.001));
            assert!(s.plant.sampling.encoder_counts.is_some());
        }
        assert!(variants().iter().any(|v| v.name == HARDWARE_VARIANT));
    }
}
