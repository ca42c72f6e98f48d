//! The pipeline: what each command of `cobot-track` does, as library calls. Each function
//! takes paths and options, writes its outputs through a staging folder (nothing
//! half-written is ever left behind), prints progress on stdout, and returns what happened.
//! The command line in `bin/cobot-track/` only parses arguments and maps the outcome to an
//! exit code.
//!
//! | function | writes |
//! |---|---|
//! | [`run::run`] | metrics.json, one CSV per controller, scenario.resolved.toml, inventory.json, figures/, report.md, report.html |
//! | [`learn::learn`] | learning.csv, gains.toml, scenario.resolved.toml, figures/ |
//! | [`reproduce::reproduce`] | learn/, step/, sine/ (as `run`), claims.json, claims.md, figures/, report.md, report.html, render/ |
//! | [`sweep::sweep`], [`sweep::merge`] | samples.csv, summary.json, shard.json, sweep.toml, timing.json, figures/ |
//! | [`bound::bound`] | bound.json, figures/ |
//! | [`check::check`] | golden files (with `update`), JUnit XML |
//! | [`render::render`] | PNG frames, a GIF, an MP4 when ffmpeg is on PATH |
//! | [`bench::bench`] | nothing (prints timings) |
//! | [`instructions::instructions`] | nothing (runs what the instruction benchmark counts) |
//! | [`study::study_tuners`], [`study::render_from`] | tuners.json, tuners.md, runs.csv, figures/tuners.png |
//! | [`margins::study_margins`] | margins/margins.json, margins/margins.md, margins/margins.png |
//! | [`uncertainty::study_uncertainty`], [`uncertainty::uncertainty_study`] | uncertainty/uncertainty.json, uncertainty/uncertainty.md |
//! | [`model::model`] | nothing (prints the dynamics as JSON) |

pub use crate::io::urdf_files::LoadOptions;

pub mod bench;
pub mod bound;
pub mod check;
pub mod heldout;
pub mod instructions;
pub mod learn;
pub mod margins;
pub mod model;
pub mod render;
pub mod reproduce;
pub mod run;
pub mod studies;
pub mod study;
pub mod sweep;
pub mod uncertainty;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use indicatif::{ProgressBar, ProgressStyle};

use crate::config::scenario::ScenarioConfig;
use crate::present::figures::{self, Figure};
use crate::present::report::Block;
use crate::scenario::ControllerRun;
use crate::util::error::Result;
use crate::util::fsguard;
use crate::util::output::Staging;

/// How a command ended, for the exit code.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// Everything ran.
    Done,
    /// Outputs were written, but these controllers diverged.
    Diverged(Vec<String>),
    /// Stopped by SIGINT/SIGTERM after writing a checkpoint.
    Interrupted,
    /// A regression check found values outside tolerance.
    CheckFailed(Vec<String>),
}

impl Outcome {
    /// `Diverged` when any of these runs diverged, `Done` otherwise.
    pub(crate) fn from_runs<'a>(runs: impl IntoIterator<Item = &'a ControllerRun>) -> Self {
        let names: Vec<String> = runs
            .into_iter()
            .filter(|r| r.diverged.is_some())
            .map(|r| r.name.clone())
            .collect();
        if names.is_empty() {
            Outcome::Done
        } else {
            Outcome::Diverged(names)
        }
    }
}

/// Set by SIGINT / SIGTERM; long loops check it between iterations.
pub(crate) static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// How many [`Graceful`] sections are running.
static GRACEFUL: AtomicUsize = AtomicUsize::new(0);

/// Routes SIGINT and SIGTERM: inside a [`Graceful`] section a signal only raises
/// [`INTERRUPTED`] (the loop writes a checkpoint and stops), and repeats are ignored while
/// that stop is under way, so that a second signal (a Slurm step's whole process group, an
/// impatient Ctrl-C) never cuts the checkpoint short; anywhere else the registered staging
/// is removed and the process ends with 130 at once, so that a signal during set-up, a run
/// or a render is answered and leaves nothing behind. A second call is harmless.
pub fn install_interrupt_handler() {
    let _ = ctrlc::set_handler(|| {
        let first = !INTERRUPTED.swap(true, Ordering::SeqCst);
        if GRACEFUL.load(Ordering::SeqCst) > 0 {
            if !first {
                errln!(
                    "already stopping: writing the checkpoint (SIGKILL ends at once, without one)"
                );
            }
            return;
        }
        errln!("interrupted; partial output removed");
        fsguard::exit_after_cleanup(130);
    });
}

/// While one lives, a signal asks the running loop to stop at its next check (it writes a
/// checkpoint) instead of ending the process.
pub(crate) struct Graceful(());

impl Graceful {
    pub(crate) fn begin() -> Self {
        GRACEFUL.fetch_add(1, Ordering::SeqCst);
        Graceful(())
    }
}

impl Drop for Graceful {
    fn drop(&mut self) {
        GRACEFUL.fetch_sub(1, Ordering::SeqCst);
    }
}

pub(crate) fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// Every file a scenario reads: the scenario itself, its nominal URDF, its plant model, the
/// files the two models make MuJoCo open (includes, meshes, ...) and its gains files, for
/// the checks of the outputs against the inputs. A model that cannot be scanned adds
/// nothing here: loading it fails with the reason.
pub fn scenario_inputs(path: &Path, cfg: &ScenarioConfig, dir: &Path) -> Vec<PathBuf> {
    let mut v = vec![path.to_path_buf()];
    let files = cfg.input_files(dir);
    for model in files.iter().take(2) {
        v.extend(crate::io::mjcf_files::model_files(model, &cfg.load).unwrap_or_default());
    }
    v.extend(files);
    v
}

/// The paths of `v` as slices, for the guards.
pub(crate) fn refs(v: &[PathBuf]) -> Vec<&Path> {
    v.iter().map(PathBuf::as_path).collect()
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
pub(crate) fn progress_bar(len: u64, template: &'static str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template(template)
            .expect("static template")
            .progress_chars("=> "),
    );
    bar
}

/// Writes figures as PNG and SVG under `prefix`figures/ and returns their PNG bytes.
pub(crate) fn write_figures(
    staging: &Staging,
    prefix: &str,
    figs: Vec<(String, Figure)>,
) -> Result<Vec<(String, Vec<u8>)>> {
    let mut out = Vec::new();
    for (name, fig) in figs {
        let (png, svg) = figures::render(&fig)?;
        staging.write(&format!("{prefix}figures/{name}.png"), &png)?;
        staging.write(&format!("{prefix}figures/{name}.svg"), svg)?;
        out.push((name, png));
    }
    Ok(out)
}

/// Report blocks embedding figures written by [`write_figures`].
pub(crate) fn image_blocks(figs: &[(String, Vec<u8>)], dir: &str) -> Vec<Block> {
    figs.iter()
        .map(|(name, png)| Block::Image {
            caption: name.replace('_', " "),
            path: format!("{dir}{name}.png"),
            png: png.clone(),
        })
        .collect()
}
