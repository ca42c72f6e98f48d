//! `learn`: extremum seeking of a PDR controller's gains, resumable from a checkpoint.

use super::LoadOptions;
use std::path::{Path, PathBuf};

use super::{
    install_interrupt_handler, interrupted, progress_bar, refs, write_figures, Graceful, Outcome,
};
use crate::bail;
use crate::learning::{checkpoint_path, read_checkpoint, write_checkpoint, LearnRow, Learner};
use crate::present::figures::{self, Figure};
use crate::scenario::Scenario;
use crate::util::error::{Context, Result};
use crate::util::fsguard::{self, MAX_ITERATIONS};
use crate::util::opt::Opt;
use crate::util::output::Staging;

/// Options of a learning run.
#[derive(Debug, Clone, Default)]
pub struct LearnOptions {
    /// Continue from the checkpoint.
    pub resume: bool,
    /// Override `learning.iterations`.
    pub iterations: Option<u64>,
}

/// Checks `--iterations` against its cap before anything is loaded.
fn check_iterations(opts: &LearnOptions) -> Result<()> {
    if let Some(n) = opts.iterations {
        if n == 0 {
            bail!(
                "{opt_iterations} 0: at least one iteration is needed",
                opt_iterations = Opt::Iterations
            );
        }
        fsguard::cap_count(&Opt::Iterations.to_string(), n, MAX_ITERATIONS)?;
    }
    Ok(())
}

/// Learns on the built scenario `sc`; writes learning.csv, gains.toml, the resolved scenario
/// and figures under `prefix` in the staging folder. Returns `None` when interrupted (after
/// writing a checkpoint).
pub(crate) fn learn_into(
    sc: Scenario,
    staging: &Staging,
    prefix: &str,
    checkpoint: &Path,
    opts: &LearnOptions,
) -> Result<Option<Learner>> {
    learn_into_on(sc, staging, prefix, checkpoint, opts, None)
}

/// [`learn_into`] with the plants scored on `threads` worker threads (`None`: one per
/// core); the results are the same at any thread count.
pub(crate) fn learn_into_on(
    sc: Scenario,
    staging: &Staging,
    prefix: &str,
    checkpoint: &Path,
    opts: &LearnOptions,
    threads: Option<usize>,
) -> Result<Option<Learner>> {
    check_iterations(opts)?;
    let mut learner =
        Learner::with_budget(sc, opts.iterations).context("setting up the learning")?;
    if let Some(t) = threads {
        learner.set_threads(t)?;
    }
    if !learner.tuner().frequencies_listed() {
        outln!("{}", learner.tuner().describe());
    }
    if opts.resume {
        let cp = read_checkpoint(checkpoint).context("resuming")?;
        learner
            .restore(cp)
            .with_context(|| format!("resuming from {}", checkpoint.display()))?;
    }
    let total = opts.iterations.unwrap_or(learner.config().iterations);
    if total < learner.done() {
        bail!(
            "{opt_iterations} {total}: the checkpoint {} is already at iteration {}; give at least that many, or leave out {opt_resume} to start over",
            checkpoint.display(),
            learner.done(),
            opt_iterations = Opt::Iterations,
            opt_resume = Opt::Resume
        );
    }
    if opts.resume {
        errln!("resuming at iteration {}", learner.done());
    }
    if !iterate(&mut learner, total, Some(checkpoint))? {
        return Ok(None);
    }
    if learner.tuner().state().first_cost.is_none() {
        bail!(
            "every one of the {total} learning iterations diverged before any finite cost; no gains were learned"
        );
    }
    let g = learner.gains_file();
    staging.write(&format!("{prefix}learning.csv"), learner.csv())?;
    staging.write(&format!("{prefix}gains.toml"), toml::to_string(&g)?)?;
    staging.write(
        &format!("{prefix}learning.json"),
        serde_json::to_string_pretty(&learner.report())? + "\n",
    )?;
    staging.write(
        &format!("{prefix}scenario.resolved.toml"),
        learner.scenario().resolved_toml()?,
    )?;
    write_figures(staging, prefix, learning_figures(learner.rows()))?;
    Ok(Some(learner))
}

/// Runs iterations up to `total`, or until the stopping rule holds, with periodic
/// checkpoints (when `checkpoint` is given); `false` when interrupted (a checkpoint is then
/// written).
fn iterate(learner: &mut Learner, total: u64, checkpoint: Option<&Path>) -> Result<bool> {
    let every = learner.config().checkpoint_every;
    install_interrupt_handler();
    let _graceful = Graceful::begin();
    let bar = progress_bar(total, "learning {pos}/{len} [{bar:30}] {msg} eta {eta}");
    bar.set_position(learner.done());
    while learner.done() < total && !learner.should_stop() {
        if interrupted() {
            bar.abandon();
            match checkpoint {
                Some(cp) => {
                    write_checkpoint(cp, &learner.checkpoint())?;
                    errln!(
                        "interrupted at iteration {}; checkpoint written to {} (continue with {opt_resume})",
                        learner.done(),
                        cp.display(),
                        opt_resume = Opt::Resume
                    );
                }
                None => errln!("interrupted at iteration {}", learner.done()),
            }
            return Ok(false);
        }
        let row = learner.step()?;
        bar.set_message(format!("Q = {:.4}", row.cost));
        bar.inc(1);
        if let Some(cp) = checkpoint {
            if every > 0 && learner.done().is_multiple_of(every) && learner.done() < total {
                write_checkpoint(cp, &learner.checkpoint())?;
            }
        }
    }
    bar.finish_and_clear();
    Ok(true)
}

/// The figures of a learning run.
pub(crate) fn learning_figures(rows: &[LearnRow]) -> Vec<(String, Figure)> {
    vec![
        ("cost".into(), figures::learning_cost(rows, true)),
        ("cost_linear".into(), figures::learning_cost(rows, false)),
        ("gains".into(), figures::gains(rows)),
    ]
}

/// Sums up a learning run: costs and gains, why it stopped, whether it converged, and
/// where each gain sits in its box.
pub(crate) fn print_learning(l: &Learner) {
    let g = l.gains_file();
    outln!(
        "learned over {} iterations: Q {:.4} -> {:.4} ({:.1} % of the first); final Kp = {:?}, Kd = {:?}; best Q {:.4}",
        g.iterations,
        g.first_cost,
        g.last_cost,
        100.0 * g.last_cost / g.first_cost,
        g.final_gains.kp,
        g.final_gains.kd,
        g.best_cost
    );
    let rule = l.stop_rule();
    outln!(
        "stopped = {}, converged = {} (moving median over {} iterations, rel_tol {}{})",
        l.stopped().name(),
        l.converged(),
        rule.window,
        rule.rel_tol,
        if l.config().stop.is_some() {
            ""
        } else {
            "; judged only, learning.stop is not set"
        }
    );
    let pos: Vec<String> = l
        .positions()
        .iter()
        .map(|p| format!("{} {} ({:.3} of the box)", p.gain, p.at.name(), p.fraction))
        .collect();
    outln!("gains in their bounds (log space): {}", pos.join(", "));
}

/// The checkpoint path and staging folder of a resumable command (`command` names it in
/// the output's manifest); refuses to silently start over when a checkpoint exists, and
/// refuses an output folder or checkpoint that is, holds or lies inside one of `inputs`.
pub(crate) fn resumable_output(
    out: &Path,
    resume: bool,
    force: bool,
    command: &str,
    inputs: &[PathBuf],
) -> Result<(PathBuf, Staging)> {
    let checkpoint = checkpoint_path(out);
    fsguard::check_output_vs_inputs(&checkpoint, &refs(inputs))?;
    if checkpoint.exists() && !resume && !force {
        bail!(
            "a checkpoint {} exists: pass {opt_resume} to continue it or {opt_force} to start over",
            checkpoint.display(),
            opt_resume = Opt::Resume,
            opt_force = Opt::Force
        );
    }
    let staging = Staging::create(out, force, command, &refs(inputs))?;
    Ok((checkpoint, staging))
}

/// `cobot-track learn`: learns into the folder `out` (checkpoint beside it).
pub fn learn(
    scenario: &Path,
    out: &Path,
    force: bool,
    opts: &LearnOptions,
    load: &LoadOptions,
) -> Result<Outcome> {
    learn_on(scenario, out, force, opts, None, load)
}

/// [`learn`] with the plants scored on `threads` worker threads.
pub fn learn_on(
    scenario: &Path,
    out: &Path,
    force: bool,
    opts: &LearnOptions,
    threads: Option<usize>,
    load: &LoadOptions,
) -> Result<Outcome> {
    check_iterations(opts)?;
    let sc = super::run::load_scenario(scenario, load)?;
    let inputs = super::run::inputs_of(scenario, &sc);
    let (checkpoint, staging) = resumable_output(out, opts.resume, force, "learn", &inputs)?;
    match learn_into_on(sc, &staging, "", &checkpoint, opts, threads)? {
        None => Ok(Outcome::Interrupted),
        Some(l) => {
            let dir = staging.commit()?;
            let _ = std::fs::remove_file(&checkpoint);
            print_learning(&l);
            outln!("wrote {}", dir.display());
            Ok(Outcome::Done)
        }
    }
}

/// Most values of `--pareto`.
pub(crate) const MAX_PARETO_POINTS: usize = 32;

/// One point of a Pareto study: the gains learned at one `rho`, scored without dither.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ParetoPoint {
    pub rho: f64,
    pub iterations: u64,
    pub stopped: crate::config::learning::Stopped,
    pub converged: bool,
    /// Mean tracking cost Q and effort E over the learning plants.
    pub tracking: f64,
    pub effort: f64,
    pub gains: crate::control::FeedbackGains,
    /// How many gains end strictly inside their bounds.
    pub inside: usize,
}

fn check_rhos(rhos: &[f64]) -> Result<()> {
    if rhos.is_empty() || rhos.len() > MAX_PARETO_POINTS {
        bail!(
            "{opt_pareto}: {} values; give 1 to {MAX_PARETO_POINTS}, comma-separated",
            rhos.len(),
            opt_pareto = Opt::Pareto
        );
    }
    for (i, r) in rhos.iter().enumerate() {
        if !(r.is_finite() && *r >= 0.0) {
            bail!(
                "{opt_pareto}, value {} = {r}: rho must be a finite number >= 0",
                i + 1,
                opt_pareto = Opt::Pareto
            );
        }
        if rhos[..i].iter().any(|x| x.to_bits() == r.to_bits()) {
            bail!(
                "{opt_pareto}, value {} = {r}: given twice",
                i + 1,
                opt_pareto = Opt::Pareto
            );
        }
    }
    Ok(())
}

/// `pareto.csv`.
fn pareto_csv(points: &[ParetoPoint]) -> String {
    let n = points.first().map_or(0, |p| p.gains.kp.len());
    let mut cols: Vec<String> = [
        "rho",
        "iterations",
        "stopped",
        "converged",
        "tracking",
        "effort",
        "gains_inside",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for j in 1..=n {
        cols.push(format!("kp{j}"));
        cols.push(format!("kd{j}"));
    }
    let mut out = cols.join(",") + "\n";
    for p in points {
        let mut row = vec![
            p.rho.to_string(),
            p.iterations.to_string(),
            format!("{:?}", p.stopped).to_lowercase(),
            p.converged.to_string(),
            p.tracking.to_string(),
            p.effort.to_string(),
            p.inside.to_string(),
        ];
        for j in 0..n {
            row.push(p.gains.kp[j].to_string());
            row.push(p.gains.kd[j].to_string());
        }
        out.push_str(&row.join(","));
        out.push('\n');
    }
    out
}

/// Learns at one `rho` and scores the final gains; `None` when interrupted.
fn pareto_point(
    scenario: &Path,
    rho: f64,
    total: Option<u64>,
    threads: Option<usize>,
    load: &LoadOptions,
) -> Result<Option<(ParetoPoint, Learner)>> {
    let (mut cfg, dir) = super::run::load_config(scenario, load)?;
    if let Some(l) = cfg.learning.as_mut() {
        l.effort_weight = rho;
    }
    let sc = cfg.build(&dir).context("loading the scenario")?;
    let mut learner = Learner::new(sc).context("setting up the learning")?;
    if let Some(t) = threads {
        learner.set_threads(t)?;
    }
    let total = total.unwrap_or(learner.config().iterations);
    if !iterate(&mut learner, total, None)? {
        return Ok(None);
    }
    let g = learner.gains_file();
    let ev = learner.evaluate_parts(&g.final_gains)?;
    let (Some(tracking), Some(effort)) = (ev.tracking, ev.effort) else {
        bail!(
            "{opt_pareto}, rho = {rho}: the learned gains diverge without dither",
            opt_pareto = Opt::Pareto
        );
    };
    let inside = g
        .position
        .iter()
        .filter(|p| p.at == crate::config::learning::BoundSide::Inside)
        .count();
    let point = ParetoPoint {
        rho,
        iterations: g.iterations,
        stopped: learner.stopped(),
        converged: learner.converged(),
        tracking,
        effort,
        gains: g.final_gains,
        inside,
    };
    Ok(Some((point, learner)))
}

/// `cobot-track learn SCENARIO --pareto RHO,... --out DIR`: learns once per price of effort
/// `rho` (each from the start gains, `--iterations` or the scenario's budget, its stopping
/// rule), and writes `rho<i>/` (learning.csv, gains.toml, learning.json), `pareto.csv` and
/// `figures/pareto.png|svg`. Not resumable: an interrupted study writes nothing.
pub fn pareto(
    scenario: &Path,
    out: &Path,
    force: bool,
    opts: &LearnOptions,
    rhos: &[f64],
    threads: Option<usize>,
    load: &LoadOptions,
) -> Result<Outcome> {
    check_iterations(opts)?;
    check_rhos(rhos)?;
    if opts.resume {
        bail!(
            "{opt_resume}: a Pareto study is not resumable; run it again (with {opt_force})",
            opt_resume = Opt::Resume,
            opt_force = Opt::Force
        );
    }
    let sc = super::run::load_scenario(scenario, load)?;
    let inputs = super::run::inputs_of(scenario, &sc);
    drop(sc);
    let staging = Staging::create(out, force, "learn", &refs(&inputs))?;
    let mut points = Vec::new();
    for (i, rho) in rhos.iter().enumerate() {
        outln!("== rho = {rho} ({} of {})", i + 1, rhos.len());
        let Some((p, l)) = pareto_point(scenario, *rho, opts.iterations, threads, load)? else {
            return Ok(Outcome::Interrupted);
        };
        print_learning(&l);
        let prefix = format!("rho{}/", i + 1);
        staging.write(&format!("{prefix}learning.csv"), l.csv())?;
        staging.write(
            &format!("{prefix}gains.toml"),
            toml::to_string(&l.gains_file())?,
        )?;
        staging.write(
            &format!("{prefix}learning.json"),
            serde_json::to_string_pretty(&l.report())? + "\n",
        )?;
        points.push(p);
    }
    staging.write("pareto.csv", pareto_csv(&points))?;
    let fig: Vec<(f64, f64, f64)> = points
        .iter()
        .map(|p| (p.rho, p.effort, p.tracking))
        .collect();
    write_figures(&staging, "", vec![("pareto".into(), figures::pareto(&fig))])?;
    let dir = staging.commit()?;
    for p in &points {
        outln!(
            "rho = {}: tracking Q {:.5}, effort {:.1} N^2 m^2 s, {} of {} gains inside their bounds, stopped = {}",
            p.rho,
            p.tracking,
            p.effort,
            p.inside,
            2 * p.gains.kp.len(),
            p.stopped.name()
        );
    }
    outln!("wrote {}", dir.display());
    Ok(Outcome::Done)
}
