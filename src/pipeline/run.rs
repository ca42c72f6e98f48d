//! `run` and `inventory`: one scenario, every controller, into an output folder.

use std::path::{Path, PathBuf};

use super::{image_blocks, write_figures, Outcome};
use crate::error::{Context, Result};
use crate::figures;
use crate::output::{write_atomic, Staging};
use crate::plant::inventory::{inventory, Inventory};
use crate::report::{self, Block, Report};
use crate::scenario::{ControllerRun, Scenario};
use crate::tables::{comparison_table, metrics_document};

/// What one scenario run left behind, for reports and renders.
pub struct RunOutput {
    pub scenario: Scenario,
    pub runs: Vec<ControllerRun>,
    pub inventory: Inventory,
}

/// Loads and builds a scenario file, with the file named in errors.
pub fn load_scenario(path: &Path) -> Result<Scenario> {
    Scenario::from_file(path).context("loading the scenario")
}

/// Runs a built scenario and writes its outputs under `prefix` in the staging folder:
/// metrics, logs, the resolved scenario, the inventory, figures and a report.
pub fn run_into(mut sc: Scenario, staging: &Staging, prefix: &str) -> Result<RunOutput> {
    let inv = inventory(&sc.chain, &sc.plant);
    print!("{inv}");
    let runs = sc.run_all().context("running the scenario")?;
    let metrics = serde_json::to_string_pretty(&metrics_document(&sc, &runs))? + "\n";
    staging.write(&format!("{prefix}metrics.json"), metrics)?;
    for r in &runs {
        staging.write(&format!("{prefix}{}.csv", r.name), r.log.to_csv())?;
    }
    staging.write(
        &format!("{prefix}scenario.resolved.toml"),
        sc.resolved_toml()?,
    )?;
    staging.write(
        &format!("{prefix}inventory.json"),
        serde_json::to_string_pretty(&inv)? + "\n",
    )?;
    let is_step = sc.reference.step_info().is_some();
    let figs = write_figures(
        staging,
        prefix,
        figures::run_figures(&runs, is_step, sc.ss_window),
    )?;
    let mut rep = Report::new(format!("cobot-track run: {}", sc.config.name));
    rep.extend(report::scenario_blocks(&sc));
    rep.extend(report::inventory_blocks(&inv));
    rep.extend(report::metrics_blocks(&runs));
    rep.push(Block::Heading(2, "Figures".into()));
    rep.extend(image_blocks(&figs, "figures/"));
    staging.write(&format!("{prefix}report.md"), rep.to_markdown())?;
    staging.write(&format!("{prefix}report.html"), rep.to_html())?;
    print!("{}", comparison_table(&runs));
    Ok(RunOutput {
        scenario: sc,
        runs,
        inventory: inv,
    })
}

/// `cobot-track run`: runs every controller of the scenario file into the folder `out`.
/// Returns the folder written and whether any controller diverged.
pub fn run(scenario: &Path, out: &Path, force: bool) -> Result<(PathBuf, Outcome)> {
    let sc = load_scenario(scenario)?;
    let staging = Staging::new(out, force)?;
    let runs = run_into(sc, &staging, "")?.runs;
    let dir = staging.commit()?;
    println!("wrote {}", dir.display());
    Ok((dir, Outcome::from_runs(&runs)))
}

/// `cobot-track inventory`: prints every nominal-vs-plant difference, optionally writes it
/// as JSON.
pub fn inventory_of(scenario: &Path, out: Option<&Path>) -> Result<()> {
    let sc = load_scenario(scenario)?;
    let inv = inventory(&sc.chain, &sc.plant);
    print!("{inv}");
    if let Some(out) = out {
        write_atomic(out, (serde_json::to_string_pretty(&inv)? + "\n").as_bytes())?;
    }
    Ok(())
}
