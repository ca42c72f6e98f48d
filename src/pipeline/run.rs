//! `run` and `inventory`: one scenario, every controller, into an output folder.

use std::path::{Path, PathBuf};

use super::LoadOptions;
use super::{image_blocks, refs, write_figures, Outcome};
use crate::present::figures;
use crate::present::report::{self, Block, Report};
use crate::present::tables::{comparison_table, metrics_document};
use crate::scenario::{ControllerRun, Scenario};
use crate::sim::inventory::{inventory, Inventory};
use crate::util::error::{Context, Result};
use crate::util::fsguard;
use crate::util::output::Staging;

/// What one scenario run left behind, for reports and renders.
pub(crate) struct RunOutput {
    pub scenario: Scenario,
    pub runs: Vec<ControllerRun>,
    pub inventory: Inventory,
}

/// Adds to an inventory the notes of reading the scenario (a gain rule's light joints) and
/// of loading its plant and nominal model files (meshes left out), each once.
fn file_notes(inv: &mut Inventory, sc: &Scenario) {
    let nominal = sc.dir.join(&sc.config.nominal.model);
    let files = [sc.plant.path().to_path_buf(), nominal];
    let loaded = files.iter().flat_map(|f| sc.config.load.notices_about(f));
    for n in sc.notes.iter().cloned().chain(loaded) {
        if !inv.notices.contains(&n) {
            inv.notices.push(n);
        }
    }
}

/// Reads a scenario file, its model files to be loaded with `load`.
pub(crate) fn load_config(
    path: &Path,
    load: &LoadOptions,
) -> Result<(crate::scenario::ScenarioConfig, PathBuf)> {
    let (mut cfg, dir) = crate::scenario::ScenarioConfig::load(path)?;
    cfg.load = load.clone();
    Ok((cfg, dir))
}

/// Loads and builds a scenario file, with the file named in errors.
pub(crate) fn load_scenario(path: &Path, load: &LoadOptions) -> Result<Scenario> {
    let sc = Scenario::from_file_with(path, load).context("loading the scenario")?;
    for n in &sc.notes {
        errln!("warning: {n}");
    }
    Ok(sc)
}

/// Runs a built scenario and writes its outputs under `prefix` in the staging folder:
/// metrics, logs, the resolved scenario, the inventory, figures and a report.
pub(crate) fn run_into(mut sc: Scenario, staging: &Staging, prefix: &str) -> Result<RunOutput> {
    if sc.pairing.renamed() || sc.pairing.rows.iter().any(|r| !r.controlled) {
        errp!("joint pairing:\n{}", sc.pairing.table());
    }
    let mut inv = inventory(&sc.chain, &sc.plant);
    out!("{inv}");
    // Printed on stderr already (when the scenario and its model files were read): into the
    // inventory file and the report only.
    file_notes(&mut inv, &sc);
    let runs = sc.run_all().context("running the scenario")?;
    write_runs(&sc, &runs, &inv, staging, prefix)?;
    out!("{}", comparison_table(&runs));
    Ok(RunOutput {
        scenario: sc,
        runs,
        inventory: inv,
    })
}

/// Writes runs of a built scenario under `prefix` in the staging folder, as `run` does:
/// metrics, logs, the resolved scenario, the inventory, figures and a report. The runs may
/// be of controllers the scenario does not declare (a Python controller's).
pub fn write_runs(
    sc: &Scenario,
    runs: &[ControllerRun],
    inv: &Inventory,
    staging: &Staging,
    prefix: &str,
) -> Result<()> {
    let metrics = serde_json::to_string_pretty(&metrics_document(sc, runs))? + "\n";
    staging.write(&format!("{prefix}metrics.json"), metrics)?;
    for r in runs {
        staging.write(&format!("{prefix}{}.csv", r.name), r.log.to_csv())?;
    }
    staging.write(
        &format!("{prefix}scenario.resolved.toml"),
        sc.resolved_toml()?,
    )?;
    staging.write(
        &format!("{prefix}inventory.json"),
        serde_json::to_string_pretty(inv)? + "\n",
    )?;
    let is_step = sc.reference.step_info().is_some();
    let figs = write_figures(
        staging,
        prefix,
        figures::run_figures(runs, is_step, sc.ss_window),
    )?;
    let mut rep = Report::new(format!("cobot-track run: {}", sc.config.name));
    rep.extend(report::scenario_blocks(sc));
    rep.extend(report::inventory_blocks(inv));
    rep.extend(report::metrics_blocks(runs));
    rep.push(Block::Heading(2, "Figures".into()));
    rep.extend(image_blocks(&figs, "figures/"));
    staging.write(&format!("{prefix}report.md"), rep.to_markdown())?;
    staging.write(&format!("{prefix}report.html"), rep.to_html())?;
    Ok(())
}

/// The files a built scenario read, for the checks of the outputs.
pub(crate) fn inputs_of(path: &Path, sc: &Scenario) -> Vec<PathBuf> {
    super::scenario_inputs(path, &sc.config, &sc.dir)
}

/// `cobot-track run`: runs every controller of the scenario file into the folder `out`.
/// Returns the folder written and whether any controller diverged.
pub fn run(
    scenario: &Path,
    out: &Path,
    force: bool,
    load: &LoadOptions,
) -> Result<(PathBuf, Outcome)> {
    let sc = load_scenario(scenario, load)?;
    let inputs = inputs_of(scenario, &sc);
    let staging = Staging::create(out, force, "run", &refs(&inputs))?;
    let runs = run_into(sc, &staging, "")?.runs;
    let dir = staging.commit()?;
    outln!("wrote {}", dir.display());
    Ok((dir, Outcome::from_runs(&runs)))
}

/// `cobot-track inventory`: prints every nominal-vs-plant difference, optionally writes it
/// as JSON to `out` (atomically; an existing file only with `force`, never an input).
pub fn inventory_of(
    scenario: &Path,
    out: Option<&Path>,
    force: bool,
    load: &LoadOptions,
) -> Result<()> {
    let sc = load_scenario(scenario, load)?;
    let inputs = inputs_of(scenario, &sc);
    if let Some(out) = out {
        // Refuse before printing anything.
        fsguard::check_output_vs_inputs(out, &refs(&inputs))?;
        if !force && std::fs::symlink_metadata(out).is_ok() {
            return Err(fsguard::GuardError::Exists {
                path: out.to_path_buf(),
            }
            .into());
        }
    }
    let mut inv = inventory(&sc.chain, &sc.plant);
    out!("{inv}");
    file_notes(&mut inv, &sc);
    if let Some(out) = out {
        let text = serde_json::to_string_pretty(&inv)? + "\n";
        fsguard::write_file_atomic(out, text.as_bytes(), force, &refs(&inputs))?;
    }
    Ok(())
}
