//! `learn`: extremum seeking of a PDR controller's gains, resumable from a checkpoint.

use std::path::{Path, PathBuf};

use super::{install_interrupt_handler, interrupted, progress_bar, write_figures, Outcome};
use crate::bail;
use crate::error::{Context, Result};
use crate::figures::{self, Figure};
use crate::learn::{checkpoint_path, read_checkpoint, write_checkpoint, LearnRow, Learner};
use crate::output::Staging;

/// Options of a learning run.
#[derive(Debug, Clone, Default)]
pub struct LearnOptions {
    /// Continue from the checkpoint.
    pub resume: bool,
    /// Override `learning.iterations`.
    pub iterations: Option<u64>,
}

/// Learns on `scenario`; writes learning.csv, gains.toml, the resolved scenario and figures
/// under `prefix` in the staging folder. Returns `None` when interrupted (after writing a
/// checkpoint).
pub fn learn_into(
    scenario: &Path,
    staging: &Staging,
    prefix: &str,
    checkpoint: &Path,
    opts: &LearnOptions,
) -> Result<Option<Learner>> {
    let sc = super::run::load_scenario(scenario)?;
    let mut learner = Learner::new(sc).context("setting up the learning")?;
    if !learner.tuner().frequencies_listed() {
        println!("{}", learner.tuner().describe());
    }
    if opts.resume {
        let cp = read_checkpoint(checkpoint).context("resuming")?;
        learner
            .restore(cp)
            .with_context(|| format!("resuming from {}", checkpoint.display()))?;
        eprintln!("resuming at iteration {}", learner.done());
    }
    let total = opts.iterations.unwrap_or(learner.config().iterations);
    if total == 0 {
        bail!("--iterations 0: at least one iteration is needed");
    }
    if !iterate(&mut learner, total, checkpoint)? {
        return Ok(None);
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

/// The checkpoint path and staging folder of a resumable command; refuses to silently start
/// over when a checkpoint exists.
pub fn resumable_output(out: &Path, resume: bool, force: bool) -> Result<(PathBuf, Staging)> {
    let checkpoint = checkpoint_path(out);
    if checkpoint.exists() && !resume && !force {
        bail!(
            "a checkpoint {} exists: pass --resume to continue it or --force to start over",
            checkpoint.display()
        );
    }
    Ok((checkpoint, Staging::new(out, force)?))
}

/// `cobot-track learn`: learns into the folder `out` (checkpoint beside it).
pub fn learn(scenario: &Path, out: &Path, force: bool, opts: &LearnOptions) -> Result<Outcome> {
    let (checkpoint, staging) = resumable_output(out, opts.resume, force)?;
    match learn_into(scenario, &staging, "", &checkpoint, opts)? {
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
