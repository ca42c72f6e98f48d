//! `study tuners`: which tuner, and how many episodes? Every scheme (extremum seeking, SPSA,
//! CMA-ES, Bayesian optimisation) learns PDR's gains on the paper's 2-link arm (4 gains),
//! the UR5e-class arm (12) and the 7-DOF arm (14), with several seeds and one budget of
//! episodes, on the same cost and plant (docs/tuners.md).
//!
//! Per arm and scheme (`tuners.json`, a list of rows): the medians over the seeds of the
//! episodes until the best cost so far falls to 20 % and to 5 % of the start gains' cost
//! (null when the median seed never gets there), of the final best cost and of the wall time
//! per episode; the curve of the best cost so far against episodes (median and quartiles over
//! the seeds); and the held-out cost of the best gains of the median seed on plants drawn from
//! the arm's `[sweep]`. Extremum seeking is deterministic: it runs once.
//!
//! `study tuners --from FILE...` renders the table and the figure from earlier results (rows
//! of later files replace rows of the same arm and scheme), e.g. the committed
//! `bench/results/tuners.json` merged with the PyPI peers' rows.

use super::LoadOptions;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::{refs, write_figures, Outcome};
use crate::bail;
use crate::config::learning::{
    AutoWord, BoConfig, CmaesConfig, DitherFrequencies, EsConfig, LearnScheme, LearningConfig,
    Scheme, SpsaConfig,
};
use crate::config::scenario::ScenarioConfig;
use crate::control::FeedbackGains;
use crate::learning::Learner;
use crate::present::figures::{colour, Figure, Panel, Series};
use crate::util::error::{Context, Error, Result};
use crate::util::output::Staging;
use plotters::style::RGBColor;

/// One benchmark problem: an arm and the scenario it learns on.
#[derive(Debug, Clone, Copy)]
pub struct Problem {
    /// The arm's name in `tuners.json`.
    pub arm: &'static str,
    /// The scenario file, in the scenarios folder.
    pub scenario: &'static str,
    /// The file whose `[sweep]` the held-out plants come from (default: the scenario).
    pub held_out_sweep: Option<&'static str>,
}

/// The three problems of the benchmark.
pub const PROBLEMS: [Problem; 3] = [
    Problem {
        arm: "paper-2link",
        scenario: "paper_learn.toml",
        held_out_sweep: Some("paper_sweep.toml"),
    },
    Problem {
        arm: "ur5e-class",
        scenario: "cobot_learn.toml",
        held_out_sweep: None,
    },
    Problem {
        arm: "arm7",
        scenario: "arm7_learn.toml",
        held_out_sweep: None,
    },
];

/// Options of `study tuners`.
#[derive(Debug, Clone)]
pub struct StudyOptions {
    /// Folder holding the problems' scenarios.
    pub scenarios: PathBuf,
    pub seeds: u64,
    pub budget: u64,
    pub schemes: Vec<LearnScheme>,
    /// Arms to run (default: all).
    pub arms: Vec<String>,
    pub held_out: u64,
    pub threads: Option<usize>,
    pub force: bool,
}

impl StudyOptions {
    /// The full benchmark (10 seeds, 300 episodes, 50 held-out plants) or `--quick` (1 seed,
    /// 20 episodes, 5 held-out plants), every scheme and arm.
    pub fn new(quick: bool) -> Self {
        StudyOptions {
            scenarios: PathBuf::from("scenarios"),
            seeds: if quick { 1 } else { 10 },
            budget: if quick { 20 } else { 300 },
            schemes: LearnScheme::ALL.to_vec(),
            arms: Vec::new(),
            held_out: if quick { 5 } else { 50 },
            threads: None,
            force: false,
        }
    }
}

/// The curve of the best cost so far over the start cost, per episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Curve {
    pub median: Vec<f64>,
    pub q1: Vec<f64>,
    pub q3: Vec<f64>,
}

/// One row of `tuners.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub arm: String,
    pub scheme: String,
    pub seeds: u64,
    pub episodes_to_20pct: Option<f64>,
    pub episodes_to_5pct: Option<f64>,
    /// Median over the seeds of the lowest cost within the budget.
    pub final_cost: f64,
    #[serde(default)]
    pub final_cost_rel: Option<f64>,
    #[serde(default)]
    pub start_cost: Option<f64>,
    #[serde(default)]
    pub gains: Option<usize>,
    #[serde(default)]
    pub budget: Option<u64>,
    #[serde(default)]
    pub ms_per_episode: Option<f64>,
    /// The best gains of the median seed on the held-out plants: the mean cost, and the
    /// start gains' mean cost on the same plants.
    #[serde(default)]
    pub held_out_plants: Option<u64>,
    #[serde(default)]
    pub held_out_cost: Option<f64>,
    #[serde(default)]
    pub held_out_start_cost: Option<f64>,
    #[serde(default)]
    pub held_out_diverged: Option<u64>,
    #[serde(default)]
    pub curve: Option<Curve>,
}

impl Row {
    /// What a row read back must hold: names of at most 64 characters, at least one seed,
    /// episode counts >= 1 (and within the budget when it is given), costs, times and
    /// curves finite and >= 0, the three curves of one length.
    fn check(&self) -> std::result::Result<(), String> {
        let name_ok = |s: &str| !s.is_empty() && s.chars().count() <= 64;
        if !name_ok(&self.arm) || !name_ok(&self.scheme) {
            return Err("arm and scheme must be names of 1 to 64 characters".into());
        }
        if self.seeds == 0 {
            return Err("seeds = 0: at least one".into());
        }
        let budget = self.budget.map_or(f64::INFINITY, |b| b as f64);
        for (k, v) in [
            ("episodes_to_20pct", self.episodes_to_20pct),
            ("episodes_to_5pct", self.episodes_to_5pct),
        ] {
            if let Some(v) = v.filter(|v| !(v.is_finite() && *v >= 1.0 && *v <= budget)) {
                return Err(format!(
                    "{k} = {v}: must be an episode count from 1 to the budget, or null"
                ));
            }
        }
        let values = [
            ("final_cost", Some(self.final_cost)),
            ("final_cost_rel", self.final_cost_rel),
            ("start_cost", self.start_cost),
            ("ms_per_episode", self.ms_per_episode),
            ("held_out_cost", self.held_out_cost),
            ("held_out_start_cost", self.held_out_start_cost),
        ];
        for (k, v) in values {
            if let Some(v) = v.filter(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(format!("{k} = {v}: must be a finite number >= 0"));
            }
        }
        if let Some(c) = &self.curve {
            let same = c.q1.len() == c.median.len() && c.q3.len() == c.median.len();
            let all = c.median.iter().chain(&c.q1).chain(&c.q3);
            if !same || !all.copied().all(|v| v.is_finite() && v >= 0.0) {
                return Err(
                    "curve: median, q1 and q3 must be lists of one length of finite numbers >= 0"
                        .into(),
                );
            }
        }
        Ok(())
    }
}

/// One learning run of the benchmark.
struct RunResult {
    arm: usize,
    scheme: LearnScheme,
    /// Best cost so far, per episode.
    best: Vec<f64>,
    best_gains: Vec<f64>,
    seconds: f64,
}

/// An arm, loaded: its scenario, the start gains, their box and cost.
struct Arm {
    problem: Problem,
    cfg: ScenarioConfig,
    dir: PathBuf,
    base: LearningConfig,
    nominal: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    start_cost: f64,
    sweep_cfg: ScenarioConfig,
}

fn load_arm(p: Problem, scenarios: &Path, load: &LoadOptions) -> Result<Arm> {
    let path = scenarios.join(p.scenario);
    let (cfg, dir) = super::run::load_config(&path, load)
        .with_context(|| format!("loading {}", path.display()))?;
    let sc = cfg
        .build(&dir)
        .with_context(|| format!("building {}", path.display()))?;
    let mut learner = Learner::new(sc).with_context(|| format!("{}", path.display()))?;
    let nominal = learner
        .scenario()
        .controllers
        .iter()
        .find(|(n, _)| *n == learner.config().controller)
        .map(|(_, c)| c.gains().to_flat())
        .ok_or_else(|| Error::msg("the learning controller is missing"))?;
    let (lo, hi) = learner.gain_box();
    let (lo, hi) = (lo.to_vec(), hi.to_vec());
    let start_cost = learner
        .evaluate(&FeedbackGains::from_flat(&nominal))?
        .ok_or_else(|| Error::msg(format!("{}: the start gains diverge", path.display())))?;
    let base = learner.config().clone();
    let mut sweep_cfg = cfg.clone();
    if let Some(f) = p.held_out_sweep {
        let sp = scenarios.join(f);
        let (other, _) = super::run::load_config(&sp, load)
            .with_context(|| format!("loading {}", sp.display()))?;
        sweep_cfg.sweep = other.sweep;
    }
    if sweep_cfg.sweep.is_none() {
        bail!(
            "{}: held-out plants are drawn from a [sweep], and it has none",
            path.display()
        );
    }
    Ok(Arm {
        problem: p,
        cfg,
        dir,
        base,
        nominal,
        lo,
        hi,
        start_cost,
        sweep_cfg,
    })
}

/// The scenario's own settings when it uses `scheme`, else the preset: extremum seeking
/// with automatic frequencies, 0.1 log-unit dithers, gamma 0.05, washout 0.05 and ln Q;
/// SPSA, CMA-ES and Bayesian optimisation with their defaults. Every scheme gets the
/// scenario's box, the budget and the seed.
fn variant(arm: &Arm, scheme: LearnScheme, seed: u64, budget: u64) -> Result<LearningConfig> {
    let base = &arm.base;
    let own = base.resolved_scheme(arm.nominal.len())?;
    let mut l = base.clone();
    l.iterations = budget;
    l.stop = None;
    l.scheme = Some(scheme);
    l.cmaes = None;
    l.bo = None;
    let n = arm.nominal.len();
    let boxed = |mut es: EsConfig| {
        es.min = arm.lo.clone();
        es.max = arm.hi.clone();
        es.divergence_penalty = base.es.divergence_penalty;
        es
    };
    let keep = own == scheme;
    match scheme {
        LearnScheme::Es if keep => {}
        LearnScheme::Es => {
            l.min = None;
            l.max = None;
            l.es = boxed(EsConfig {
                amplitudes: vec![0.1; n],
                frequencies: Some(DitherFrequencies::Auto(AutoWord::Auto)),
                adaptation_gain: vec![0.05],
                washout: Some(0.05),
                ..EsConfig::default()
            });
        }
        LearnScheme::Spsa => {
            if !keep {
                l.min = None;
                l.max = None;
                l.es = boxed(EsConfig {
                    scheme: Scheme::Spsa,
                    ..EsConfig::default()
                });
            }
            l.es.spsa.get_or_insert_with(SpsaConfig::default).seed = Some(seed);
        }
        LearnScheme::Cmaes | LearnScheme::Bo => {
            let penalty = base.es.divergence_penalty;
            l.es = EsConfig::default();
            l.min = Some(arm.lo.clone().into());
            l.max = Some(arm.hi.clone().into());
            if scheme == LearnScheme::Cmaes {
                l.cmaes = Some(CmaesConfig {
                    seed: Some(seed),
                    divergence_penalty: penalty,
                    ..CmaesConfig::default()
                });
            } else {
                l.bo = Some(BoConfig {
                    seed: Some(seed),
                    divergence_penalty: penalty,
                    ..BoConfig::default()
                });
            }
        }
    }
    Ok(l)
}

fn run_one(arm: &Arm, ai: usize, scheme: LearnScheme, seed: u64, budget: u64) -> Result<RunResult> {
    let mut cfg = arm.cfg.clone();
    cfg.learning = Some(variant(arm, scheme, seed, budget)?);
    let sc = cfg.build(&arm.dir)?;
    let mut learner = Learner::new(sc)
        .with_context(|| format!("{} with scheme {}", arm.problem.arm, scheme.name()))?;
    learner.set_threads(1)?;
    let t0 = Instant::now();
    for _ in 0..budget {
        learner.step()?;
    }
    let seconds = t0.elapsed().as_secs_f64();
    let mut best = Vec::with_capacity(budget as usize);
    let mut b = f64::INFINITY;
    for r in learner.rows() {
        if !r.diverged && r.cost.is_finite() {
            b = b.min(r.cost);
        }
        best.push(b);
    }
    let best_gains = learner
        .tuner()
        .state()
        .best_gains
        .clone()
        .unwrap_or_else(|| arm.nominal.clone());
    Ok(RunResult {
        arm: ai,
        scheme,
        best,
        best_gains,
        seconds,
    })
}

/// The median of the values, `None` counting as larger than any (so the median is `None`
/// when the middle of the sorted list is).
fn median_opt(v: &[Option<f64>]) -> Option<f64> {
    let mut s: Vec<f64> = v.iter().map(|x| x.unwrap_or(f64::INFINITY)).collect();
    s.sort_by(f64::total_cmp);
    let m = s.len() / 2;
    let x = if s.len() % 2 == 1 {
        s[m]
    } else {
        0.5 * (s[m - 1] + s[m])
    };
    x.is_finite().then_some(x)
}

/// The quantile `q` of sorted values (linear interpolation).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos - pos.floor());
    if i + 1 < sorted.len() {
        sorted[i] * (1.0 - f) + sorted[i + 1] * f
    } else {
        sorted[i]
    }
}

/// The first episode (counted from 1) whose best cost so far is at most `frac` of `start`.
fn episodes_to(best: &[f64], start: f64, frac: f64) -> Option<f64> {
    best.iter()
        .position(|b| *b <= frac * start)
        .map(|i| (i + 1) as f64)
}

/// Rounds to 6 significant digits (the curves in `tuners.json`).
fn sig6(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let p = 10f64.powi(5 - x.abs().log10().floor() as i32);
    (x * p).round() / p
}

fn curve(runs: &[&RunResult], start: f64) -> Curve {
    let len = runs.iter().map(|r| r.best.len()).min().unwrap_or(0);
    let mut c = Curve {
        median: Vec::with_capacity(len),
        q1: Vec::with_capacity(len),
        q3: Vec::with_capacity(len),
    };
    for t in 0..len {
        let mut v: Vec<f64> = runs.iter().map(|r| r.best[t] / start).collect();
        v.sort_by(f64::total_cmp);
        c.median.push(sig6(quantile(&v, 0.5)));
        c.q1.push(sig6(quantile(&v, 0.25)));
        c.q3.push(sig6(quantile(&v, 0.75)));
    }
    c
}

/// The row of one arm and scheme, with the held-out cost of the median seed's best gains.
fn summarise(arm: &Arm, runs: &[&RunResult], opts: &StudyOptions) -> Result<Row> {
    let s = arm.start_cost;
    let finals: Vec<f64> = runs
        .iter()
        .map(|r| *r.best.last().unwrap_or(&f64::NAN))
        .collect();
    let mut order: Vec<usize> = (0..runs.len()).collect();
    order.sort_by(|a, b| finals[*a].total_cmp(&finals[*b]).then(a.cmp(b)));
    let mid = order[(runs.len() - 1) / 2];
    let final_cost =
        median_opt(&finals.iter().map(|v| Some(*v)).collect::<Vec<_>>()).unwrap_or(f64::NAN);
    let held = held_out(arm, &runs[mid].best_gains, opts)?;
    let mut ms: Vec<f64> = runs
        .iter()
        .map(|r| 1e3 * r.seconds / r.best.len().max(1) as f64)
        .collect();
    ms.sort_by(f64::total_cmp);
    let to = |frac| {
        median_opt(
            &runs
                .iter()
                .map(|r| episodes_to(&r.best, s, frac))
                .collect::<Vec<_>>(),
        )
    };
    Ok(Row {
        arm: arm.problem.arm.to_string(),
        scheme: runs[0].scheme.name().to_string(),
        seeds: runs.len() as u64,
        episodes_to_20pct: to(0.2),
        episodes_to_5pct: to(0.05),
        final_cost,
        final_cost_rel: Some(sig6(final_cost / s)),
        start_cost: Some(s),
        gains: Some(arm.nominal.len()),
        budget: Some(opts.budget),
        ms_per_episode: Some(sig6(quantile(&ms, 0.5))),
        held_out_plants: Some(opts.held_out),
        held_out_cost: Some(held.0),
        held_out_start_cost: None,
        held_out_diverged: Some(held.1),
        curve: Some(curve(runs, s)),
    })
}

/// The mean cost of `gains` over the held-out plants, and how many diverged.
fn held_out(arm: &Arm, gains: &[f64], opts: &StudyOptions) -> Result<(f64, u64)> {
    let plants = crate::study::holdout::evaluate_held_out(
        &arm.sweep_cfg,
        &arm.dir,
        &FeedbackGains::from_flat(gains),
        opts.held_out,
        opts.threads,
    )?;
    let diverged = plants.iter().filter(|p| p.diverged).count() as u64;
    let mean = plants.iter().map(|p| p.cost).sum::<f64>() / plants.len().max(1) as f64;
    Ok((mean, diverged))
}

fn check_options(opts: &StudyOptions) -> Result<()> {
    crate::util::fsguard::cap_count("--seeds", opts.seeds, 1000)?;
    crate::util::fsguard::cap_count(
        "--budget",
        opts.budget,
        crate::util::fsguard::MAX_ITERATIONS,
    )?;
    crate::util::fsguard::cap_count("--held-out", opts.held_out, 10_000)?;
    if let Some(t) = opts.threads {
        crate::util::fsguard::cap_count("--threads", t as u64, crate::util::fsguard::MAX_THREADS)?;
        if t == 0 {
            bail!("--threads 0: at least one worker thread");
        }
    }
    if opts.seeds == 0 || opts.budget == 0 || opts.held_out == 0 {
        bail!("--seeds, --budget and --held-out must be at least 1");
    }
    if opts.schemes.is_empty() {
        bail!("--schemes: name at least one of es, spsa, cmaes, bo");
    }
    if let Some(s) = (1..opts.schemes.len()).find(|&i| opts.schemes[..i].contains(&opts.schemes[i]))
    {
        bail!("--schemes: {} is named twice", opts.schemes[s].name());
    }
    if let Some(i) = (1..opts.arms.len()).find(|&i| opts.arms[..i].contains(&opts.arms[i])) {
        bail!(
            "--arms: {} is named twice",
            crate::util::fsguard::clip(&opts.arms[i], 40)
        );
    }
    for a in &opts.arms {
        if !PROBLEMS.iter().any(|p| p.arm == a) {
            bail!(
                "--arms: unknown arm '{}': must be one of {}",
                crate::util::fsguard::clip(a, 40),
                PROBLEMS.map(|p| p.arm).join(", ")
            );
        }
    }
    Ok(())
}

/// Runs every (arm, scheme, seed) on a pool of worker threads, in a fixed order of results.
fn run_all(arms: &[Arm], opts: &StudyOptions) -> Result<Vec<RunResult>> {
    use rayon::prelude::*;
    let mut jobs = Vec::new();
    for ai in 0..arms.len() {
        for &s in &opts.schemes {
            let seeds = if s == LearnScheme::Es { 1 } else { opts.seeds };
            jobs.extend((1..=seeds).map(|seed| (ai, s, seed)));
        }
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.unwrap_or(0))
        .build()
        .map_err(|e| Error::msg(format!("starting the worker threads: {e}")))?;
    let total = jobs.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    pool.install(|| {
        jobs.par_iter()
            .map(|&(ai, s, seed)| {
                let r = run_one(&arms[ai], ai, s, seed, opts.budget)?;
                let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                outln!(
                    "[{k}/{total}] {} {} seed {seed}: best {:.2} % of the start cost in {} episodes ({:.1} s)",
                    arms[ai].problem.arm,
                    s.name(),
                    100.0 * r.best.last().copied().unwrap_or(f64::NAN) / arms[ai].start_cost,
                    r.best.len(),
                    r.seconds
                );
                Ok(r)
            })
            .collect()
    })
}

/// `cobot-track study tuners`: runs the benchmark into `out` (tuners.json, tuners.md,
/// runs.csv, figures/tuners.png).
pub fn study_tuners(out: &Path, opts: &StudyOptions, load: &LoadOptions) -> Result<Outcome> {
    check_options(opts)?;
    let problems: Vec<Problem> = PROBLEMS
        .into_iter()
        .filter(|p| opts.arms.is_empty() || opts.arms.iter().any(|a| a == p.arm))
        .collect();
    let inputs: Vec<PathBuf> = vec![opts.scenarios.clone()];
    let staging = Staging::create(out, opts.force, "study tuners", &refs(&inputs))?;
    let arms: Vec<Arm> = problems
        .iter()
        .map(|p| load_arm(*p, &opts.scenarios, load))
        .collect::<Result<_>>()?;
    for a in &arms {
        outln!(
            "{}: {} gains, start cost {:.6} ({})",
            a.problem.arm,
            a.nominal.len(),
            a.start_cost,
            a.problem.scenario
        );
    }
    // Every scheme set up on every arm before the first episode, so that a budget too
    // small for one of them ends the study before any work.
    for a in &arms {
        for &s in &opts.schemes {
            let mut cfg = a.cfg.clone();
            cfg.learning = Some(variant(a, s, 1, opts.budget)?);
            Learner::new(cfg.build(&a.dir)?).with_context(|| {
                format!(
                    "{} with scheme {} and --budget {}",
                    a.problem.arm,
                    s.name(),
                    opts.budget
                )
            })?;
        }
    }
    let results = run_all(&arms, opts)?;
    let mut rows = Vec::new();
    let mut csv = String::from("arm,scheme,seed,episode,best_cost\n");
    for (ai, arm) in arms.iter().enumerate() {
        let start_held = held_out(arm, &arm.nominal, opts)?.0;
        for &s in &opts.schemes {
            let runs: Vec<&RunResult> = results
                .iter()
                .filter(|r| r.arm == ai && r.scheme == s)
                .collect();
            for (k, r) in runs.iter().enumerate() {
                for (t, b) in r.best.iter().enumerate() {
                    csv.push_str(&format!(
                        "{},{},{},{},{b}\n",
                        arm.problem.arm,
                        s.name(),
                        k + 1,
                        t + 1
                    ));
                }
            }
            let mut row = summarise(arm, &runs, opts)?;
            row.held_out_start_cost = Some(start_held);
            rows.push(row);
        }
    }
    staging.write("runs.csv", csv)?;
    write_results(&staging, &rows)?;
    let dir = staging.commit()?;
    out!("{}", table(&rows));
    outln!("wrote {}", dir.display());
    Ok(Outcome::Done)
}

fn write_results(staging: &Staging, rows: &[Row]) -> Result<()> {
    staging.write("tuners.json", serde_json::to_string_pretty(rows)? + "\n")?;
    staging.write("tuners.md", table(rows))?;
    write_figures(staging, "", vec![("tuners".to_string(), figure(rows))])?;
    Ok(())
}

/// Reads a `tuners.json` (a list of rows).
pub fn read_rows(path: &Path) -> Result<Vec<Row>> {
    let text = crate::util::fsguard::read_input_text(
        path,
        "tuners.json",
        crate::util::fsguard::MAX_STATE_BYTES,
    )?;
    let rows: Vec<Row> = serde_json::from_str(&text).map_err(|e| {
        Error::Config(format!(
            "{}: not a list of tuner rows: {}",
            path.display(),
            crate::util::fsguard::clip(&e.to_string(), 200)
        ))
    })?;
    for (i, r) in rows.iter().enumerate() {
        r.check().map_err(|e| {
            Error::Config(format!(
                "{}: row {} ({} {}): {e}",
                path.display(),
                i + 1,
                crate::util::fsguard::clip(&r.arm, 64),
                crate::util::fsguard::clip(&r.scheme, 64)
            ))
        })?;
    }
    Ok(rows)
}

/// `study tuners --from FILE...`: merges the rows (a later file's row replaces an earlier
/// one of the same arm and scheme) and writes tuners.json, tuners.md and the figure.
pub fn render_from(files: &[PathBuf], out: &Path, force: bool) -> Result<Outcome> {
    let mut rows: Vec<Row> = Vec::new();
    for f in files {
        for r in read_rows(f)? {
            match rows
                .iter_mut()
                .find(|o| o.arm == r.arm && o.scheme == r.scheme)
            {
                Some(o) => *o = r,
                None => rows.push(r),
            }
        }
    }
    if rows.is_empty() {
        bail!("--from: the files hold no rows");
    }
    let staging = Staging::create(out, force, "study tuners", &refs(files))?;
    write_results(&staging, &rows)?;
    let dir = staging.commit()?;
    out!("{}", table(&rows));
    outln!("wrote {}", dir.display());
    Ok(Outcome::Done)
}

/// Episodes: whole, or with the half of a median between two seeds.
fn cell(v: Option<f64>) -> String {
    match v {
        None => "never".to_string(),
        Some(x) if x.fract() == 0.0 => format!("{x:.0}"),
        Some(x) => format!("{x:.1}"),
    }
}

/// The schemes of an arm ranked by median episodes to 5 % (then to 20 %, then the final
/// cost).
fn ranked<'a>(rows: &'a [Row], arm: &str) -> Vec<&'a Row> {
    let mut v: Vec<&Row> = rows.iter().filter(|r| r.arm == arm).collect();
    let key = |r: &Row| {
        (
            r.episodes_to_5pct.unwrap_or(f64::INFINITY),
            r.episodes_to_20pct.unwrap_or(f64::INFINITY),
            r.final_cost_rel.unwrap_or(f64::INFINITY),
        )
    };
    v.sort_by(|a, b| {
        let (x, y) = (key(a), key(b));
        x.0.total_cmp(&y.0)
            .then(x.1.total_cmp(&y.1))
            .then(x.2.total_cmp(&y.2))
    });
    v
}

/// The markdown table, one block per arm, and the best scheme of each.
pub fn table(rows: &[Row]) -> String {
    let mut arms: Vec<&str> = Vec::new();
    for r in rows {
        if !arms.contains(&r.arm.as_str()) {
            arms.push(&r.arm);
        }
    }
    let mut s = String::from(
        "| arm | gains | scheme | seeds x budget | episodes to 20 % | episodes to 5 % | final cost (of start) | ms / episode | held-out cost (start gains) |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    let opt = |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map_or("-".to_string(), f);
    for a in &arms {
        for r in ranked(rows, a) {
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                r.arm,
                opt(r.gains.map(|g| g as f64), &|g| format!("{g:.0}")),
                r.scheme,
                // The budget beside the seeds: rows merged from other runs (a slow peer with
                // a smaller budget) are read with it.
                r.budget
                    .map_or(r.seeds.to_string(), |b| format!("{} x {b}", r.seeds)),
                cell(r.episodes_to_20pct),
                cell(r.episodes_to_5pct),
                opt(r.final_cost_rel, &|x| format!("{:.2} %", 100.0 * x)),
                opt(r.ms_per_episode, &|x| format!("{x:.1}")),
                match (r.held_out_cost, r.held_out_start_cost) {
                    (Some(h), Some(s0)) => format!("{h:.4} ({s0:.4})"),
                    (Some(h), None) => format!("{h:.4}"),
                    _ => "-".into(),
                }
            ));
        }
    }
    s.push('\n');
    for a in &arms {
        match ranked(rows, a).first() {
            Some(best) if best.episodes_to_5pct.is_some() => s.push_str(&format!(
                "- {a}: fastest to 5 % of the start cost: {} ({} episodes, median)\n",
                best.scheme,
                cell(best.episodes_to_5pct)
            )),
            Some(best) => s.push_str(&format!(
                "- {a}: no scheme reaches 5 % of the start cost within the budget (median); the lowest final cost: {}\n",
                rows.iter()
                    .filter(|r| r.arm == *a)
                    .min_by(|x, y| {
                        x.final_cost_rel
                            .unwrap_or(f64::INFINITY)
                            .total_cmp(&y.final_cost_rel.unwrap_or(f64::INFINITY))
                    })
                    .map_or(best.scheme.as_str(), |r| r.scheme.as_str())
            )),
            None => {}
        }
    }
    s
}

/// A fixed colour per scheme: the tool's in strong colours, each PyPI peer in a lighter
/// shade of its family's.
fn scheme_colour(name: &str) -> RGBColor {
    match name {
        "es" => RGBColor(44, 160, 44),
        "spsa" => RGBColor(31, 119, 180),
        "cmaes" => RGBColor(214, 39, 40),
        "bo" => RGBColor(148, 103, 189),
        "py-cmaes" => RGBColor(255, 152, 150),
        "py-optuna-cmaes" => RGBColor(255, 127, 14),
        "py-optuna-tpe" => RGBColor(127, 127, 127),
        "py-skopt-gp" => RGBColor(197, 176, 213),
        other => colour(other),
    }
}

/// The best cost so far over the start cost against episodes: one panel per arm, each scheme's
/// median (solid) and quartiles (dashed).
pub fn figure(rows: &[Row]) -> Figure {
    let mut arms: Vec<&str> = Vec::new();
    for r in rows {
        if !arms.contains(&r.arm.as_str()) {
            arms.push(&r.arm);
        }
    }
    let pts = |v: &[f64]| -> Vec<(f64, f64)> {
        v.iter()
            .enumerate()
            .filter(|(_, y)| y.is_finite() && **y > 0.0)
            .map(|(i, y)| ((i + 1) as f64, *y))
            .collect()
    };
    let panels = arms
        .iter()
        .map(|a| {
            let mut series = Vec::new();
            for r in rows.iter().filter(|r| r.arm == *a) {
                let Some(c) = &r.curve else { continue };
                let col = scheme_colour(&r.scheme);
                series.push(Series {
                    label: r.scheme.clone(),
                    colour: col,
                    dashed: false,
                    points: pts(&c.median),
                });
                for q in [&c.q1, &c.q3] {
                    series.push(Series {
                        label: String::new(),
                        colour: col,
                        dashed: true,
                        points: pts(q),
                    });
                }
            }
            Panel {
                title: format!("{a}: best cost so far / start cost (median, quartiles dashed)"),
                x_label: "episode".into(),
                y_label: "cost / start cost".into(),
                log_y: true,
                x_range: None,
                series,
            }
        })
        .collect();
    Figure {
        title: "Which tuner".into(),
        panels,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_counts_a_missed_target_as_larger_than_any() {
        assert_eq!(median_opt(&[Some(3.0), Some(1.0), Some(2.0)]), Some(2.0));
        assert_eq!(
            median_opt(&[Some(3.0), None, Some(1.0), Some(2.0)]),
            Some(2.5)
        );
        assert_eq!(median_opt(&[Some(3.0), None, None, Some(2.0)]), None);
        assert_eq!(median_opt(&[None]), None);
    }

    #[test]
    fn episodes_count_from_one_to_the_first_best_cost_at_the_target() {
        let best = [10.0, 5.0, 2.0, 1.9, 0.4];
        assert_eq!(episodes_to(&best, 10.0, 0.2), Some(3.0));
        assert_eq!(episodes_to(&best, 10.0, 0.05), Some(5.0));
        assert_eq!(episodes_to(&best, 10.0, 0.01), None);
        assert_eq!(quantile(&[1.0, 2.0, 3.0, 4.0], 0.25), 1.75);
    }

    #[test]
    fn the_table_shows_each_rows_budget_beside_its_seeds() {
        let row = |scheme: &str, seeds, budget, to5: Option<f64>| Row {
            arm: "a".into(),
            scheme: scheme.into(),
            seeds,
            episodes_to_20pct: Some(2.0),
            episodes_to_5pct: to5,
            final_cost: 1.0,
            final_cost_rel: Some(0.01),
            start_cost: Some(100.0),
            gains: Some(4),
            budget,
            ms_per_episode: None,
            held_out_plants: None,
            held_out_cost: None,
            held_out_start_cost: None,
            held_out_diverged: None,
            curve: None,
        };
        let t = table(&[
            row("bo", 10, Some(300), Some(5.0)),
            row("py-skopt-gp", 3, Some(40), None),
            row("old", 2, None, Some(9.0)),
        ]);
        assert!(t.contains("| a | 4 | bo | 10 x 300 | 2 | 5 |"), "{t}");
        assert!(
            t.contains("| a | 4 | py-skopt-gp | 3 x 40 | 2 | never |"),
            "{t}"
        );
        assert!(t.contains("| a | 4 | old | 2 | 2 | 9 |"), "{t}");
        assert!(t.contains("- a: fastest to 5 % of the start cost: bo (5 episodes, median)"));
    }
}
