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

use serde::{Deserialize, Serialize};

use super::{refs, run, write_figures, Outcome};
use crate::bail;
use crate::config::learning::{LearnScheme, LearningConfig};
use crate::config::scenario::ScenarioConfig;
use crate::learning::Learner;
use crate::util::error::{Context, Error, Result};
use crate::util::opt::Opt;
use crate::util::output::Staging;

/// One benchmark problem: an arm and the scenario it learns on.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Problem {
    /// The arm's name in `tuners.json`.
    pub arm: &'static str,
    /// The scenario file, in the scenarios folder.
    pub scenario: &'static str,
    /// The file whose `[sweep]` the held-out plants come from (default: the scenario).
    pub held_out_sweep: Option<&'static str>,
}

/// The three problems of the benchmark.
pub(crate) const PROBLEMS: [Problem; 3] = [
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

mod report;
mod runs;
mod stats;

use report::write_results;
pub use report::{figure, read_rows, render_from, table};
use runs::{load_arm, run_one, variant};
use stats::{held_out, summarise};

fn check_options(opts: &StudyOptions) -> Result<()> {
    crate::util::fsguard::cap_count(&Opt::Seeds.to_string(), opts.seeds, 1000)?;
    crate::util::fsguard::cap_count(
        &Opt::Budget.to_string(),
        opts.budget,
        crate::util::fsguard::MAX_ITERATIONS,
    )?;
    crate::util::fsguard::cap_count(&Opt::HeldOut.to_string(), opts.held_out, 10_000)?;
    if let Some(t) = opts.threads {
        crate::util::fsguard::cap_threads(t)?;
        if t == 0 {
            bail!(
                "{opt_threads} 0: at least one worker thread",
                opt_threads = Opt::Threads
            );
        }
    }
    if opts.seeds == 0 || opts.budget == 0 || opts.held_out == 0 {
        bail!(
            "{opt_seeds}, {opt_budget} and {opt_held_out} must be at least 1",
            opt_seeds = Opt::Seeds,
            opt_budget = Opt::Budget,
            opt_held_out = Opt::HeldOut
        );
    }
    if opts.schemes.is_empty() {
        bail!(
            "{opt_schemes}: name at least one of es, spsa, cmaes, bo",
            opt_schemes = Opt::Schemes
        );
    }
    if let Some(s) = (1..opts.schemes.len()).find(|&i| opts.schemes[..i].contains(&opts.schemes[i]))
    {
        bail!(
            "{opt_schemes}: {} is named twice",
            opts.schemes[s].name(),
            opt_schemes = Opt::Schemes
        );
    }
    if let Some(i) = (1..opts.arms.len()).find(|&i| opts.arms[..i].contains(&opts.arms[i])) {
        bail!(
            "{opt_arms}: {} is named twice",
            crate::util::fsguard::clip(&opts.arms[i], 40),
            opt_arms = Opt::Arms
        );
    }
    for a in &opts.arms {
        if !PROBLEMS.iter().any(|p| p.arm == a) {
            bail!(
                "{opt_arms}: unknown arm '{}': must be one of {}",
                crate::util::fsguard::clip(a, 40),
                PROBLEMS.map(|p| p.arm).join(", "),
                opt_arms = Opt::Arms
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
                    "{} with scheme {} and {opt_budget} {}",
                    a.problem.arm,
                    s.name(),
                    opts.budget,
                    opt_budget = Opt::Budget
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
