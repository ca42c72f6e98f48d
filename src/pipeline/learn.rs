//! `learn`: extremum seeking of a PDR controller's gains, resumable from a checkpoint.

use std::path::{Path, PathBuf};

use super::{
    install_interrupt_handler, interrupted, progress_bar, refs, write_figures, Graceful, Outcome,
};
use crate::bail;
use crate::error::{Context, Result};
use crate::figures::{self, Figure};
use crate::fsguard::{self, MAX_ITERATIONS};
use crate::learn::{checkpoint_path, read_checkpoint, write_checkpoint, LearnRow, Learner};
use crate::output::Staging;
use crate::scenario::Scenario;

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
            bail!("--iterations 0: at least one iteration is needed");
        }
        fsguard::cap_count("--iterations", n, MAX_ITERATIONS)?;
    }
    Ok(())
}

/// Learns on the built scenario `sc`; writes learning.csv, gains.toml, the resolved scenario
/// and figures under `prefix` in the staging folder. Returns `None` when interrupted (after
/// writing a checkpoint).
pub fn learn_into(
    sc: Scenario,
    staging: &Staging,
    prefix: &str,
    checkpoint: &Path,
    opts: &LearnOptions,
) -> Result<Option<Learner>> {
    check_iterations(opts)?;
    let mut learner = Learner::new(sc).context("setting up the learning")?;
    if !learner.tuner().frequencies_listed() {
        println!("{}", learner.tuner().describe());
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
            "--iterations {total}: the checkpoint {} is already at iteration {}; give at least that many, or --force to start over",
            checkpoint.display(),
            learner.done()
        );
    }
    if opts.resume {
        eprintln!("resuming at iteration {}", learner.done());
    }
    if !iterate(&mut learner, total, checkpoint)? {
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

/// Runs iterations up to `total`, with periodic checkpoints; `false` when interrupted (a
/// checkpoint is then written).
fn iterate(learner: &mut Learner, total: u64, checkpoint: &Path) -> Result<bool> {
    let every = learner.config().checkpoint_every;
    install_interrupt_handler();
    let _graceful = Graceful::begin();
    let bar = progress_bar(total, "learning {pos}/{len} [{bar:30}] {msg} eta {eta}");
    bar.set_position(learner.done());
    while learner.done() < total {
        if interrupted() {
            bar.abandon();
            write_checkpoint(checkpoint, &learner.checkpoint())?;
            eprintln!(
                "interrupted at iteration {}; checkpoint written to {} (continue with --resume)",
                learner.done(),
                checkpoint.display()
            );
            return Ok(false);
        }
        let row = learner.step()?;
        bar.set_message(format!("Q = {:.4}", row.cost));
        bar.inc(1);
        if every > 0 && learner.done().is_multiple_of(every) && learner.done() < total {
            write_checkpoint(checkpoint, &learner.checkpoint())?;
        }
    }
    bar.finish_and_clear();
    Ok(true)
}

/// The figures of a learning run.
pub fn learning_figures(rows: &[LearnRow]) -> Vec<(String, Figure)> {
    vec![
        ("cost".into(), figures::learning_cost(rows, true)),
        ("cost_linear".into(), figures::learning_cost(rows, false)),
        ("gains".into(), figures::gains(rows)),
    ]
}

/// One line summing up a learning run.
pub fn print_learning(l: &Learner) {
    let g = l.gains_file();
    println!(
        "learned over {} iterations: Q {:.4} -> {:.4} ({:.1} % of the first); final Kp = {:?}, Kd = {:?}; best Q {:.4}",
        g.iterations,
        g.first_cost,
        g.last_cost,
        100.0 * g.last_cost / g.first_cost,
        g.final_gains.kp,
        g.final_gains.kd,
        g.best_cost
    );
}

/// The checkpoint path and staging folder of a resumable command (`command` names it in
/// the output's manifest); refuses to silently start over when a checkpoint exists, and
/// refuses an output folder or checkpoint that is, holds or lies inside one of `inputs`.
pub fn resumable_output(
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
            "a checkpoint {} exists: pass --resume to continue it or --force to start over",
            checkpoint.display()
        );
    }
    let staging = Staging::create(out, force, command, &refs(inputs))?;
    Ok((checkpoint, staging))
}

/// `cobot-track learn`: learns into the folder `out` (checkpoint beside it).
pub fn learn(scenario: &Path, out: &Path, force: bool, opts: &LearnOptions) -> Result<Outcome> {
    check_iterations(opts)?;
    let sc = super::run::load_scenario(scenario)?;
    let inputs = super::run::inputs_of(scenario, &sc);
    let (checkpoint, staging) = resumable_output(out, opts.resume, force, "learn", &inputs)?;
    match learn_into(sc, &staging, "", &checkpoint, opts)? {
        None => Ok(Outcome::Interrupted),
        Some(l) => {
            let dir = staging.commit()?;
            let _ = std::fs::remove_file(&checkpoint);
            print_learning(&l);
            println!("wrote {}", dir.display());
            Ok(Outcome::Done)
        }
    }
}
