//! `check`: the regression gate. Runs scenarios and compares their metrics with golden
//! files, within tolerances.

use super::LoadOptions;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use super::{refs, Outcome};
use crate::bail;
use crate::present::tables::metrics_document;
use crate::scenario::Scenario;
use crate::study::golden::{
    check_golden, compare, junit, table, Comparison, Tolerances, JUNIT_HEAD,
};
use crate::util::error::{Context, Error, Result};
use crate::util::fsguard::{self, MAX_SMALL_STATE_BYTES};
use crate::util::opt::Opt;

/// Options of a check.
#[derive(Debug, Clone, Default)]
pub struct CheckOptions {
    /// Write the current metrics as the new golden files instead of comparing.
    pub update: bool,
    /// Also write the comparison as JUnit XML here.
    pub junit: Option<PathBuf>,
    /// Replace an existing JUnit file or golden-file path that the tool did not write.
    pub force: bool,
}

/// A scenario name must be usable as a golden file name.
fn check_name(path: &Path, name: &str, names: &mut BTreeSet<String>) -> Result<()> {
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
        || name.starts_with('.')
    {
        bail!(
            "{}: scenario name '{}' cannot name a golden file (use letters, digits, '_', '-', '.')",
            path.display(),
            fsguard::clip(name, 60)
        );
    }
    if !names.insert(name.to_string()) {
        bail!("two scenarios are named '{name}'; their golden files would collide");
    }
    Ok(())
}

/// Reads a golden file (a regular file of at most [`MAX_SMALL_STATE_BYTES`]) and checks it
/// ([`check_golden`]).
pub fn read_golden(path: &Path, scenario: &str) -> Result<serde_json::Value> {
    let text = fsguard::read_input_text(path, "golden file", MAX_SMALL_STATE_BYTES)
        .map_err(Error::from)
        .with_context(|| {
            format!(
                "reading golden file {} (create it with {opt_update})",
                path.display(),
                opt_update = Opt::Update
            )
        })?;
    let doc: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| Error::msg(fsguard::clip(&e.to_string(), 200)))
        .with_context(|| format!("{} is not valid JSON", path.display()))?;
    check_golden(path, &doc, scenario)?;
    Ok(doc)
}

/// Whether the existing file `path` may be replaced without `--force`: it is the tool's
/// own output of the kind being written (`ours` says so from its first bytes).
fn check_replace(path: &Path, force: bool, what: &str, ours: impl Fn(&str) -> bool) -> Result<()> {
    if force || std::fs::symlink_metadata(path).is_err() {
        return Ok(());
    }
    let text = fsguard::read_input_text(path, what, MAX_SMALL_STATE_BYTES).unwrap_or_default();
    if !ours(&text) {
        bail!(
            "{} exists and is not a {what} the tool wrote (pass {opt_force} to replace it)",
            path.display(),
            opt_force = Opt::Force
        );
    }
    Ok(())
}

/// The scenarios of a check, loaded and named; the inputs they read.
fn load_all(scenarios: &[PathBuf], load: &LoadOptions) -> Result<(Vec<Scenario>, Vec<PathBuf>)> {
    let mut names = BTreeSet::new();
    let mut out = Vec::new();
    let mut inputs = Vec::new();
    for path in scenarios {
        let sc = super::run::load_scenario(path, load)?;
        check_name(path, &sc.config.name, &mut names)?;
        inputs.extend(super::run::inputs_of(path, &sc));
        out.push(sc);
    }
    Ok((out, inputs))
}

/// Refuses, before anything runs, outputs that would hit an input or replace a file the
/// tool did not write.
fn check_outputs(
    scs: &[Scenario],
    baseline: &Path,
    opts: &CheckOptions,
    inputs: &[PathBuf],
) -> Result<()> {
    if let Some(j) = &opts.junit {
        fsguard::check_output_vs_inputs(j, &refs(inputs))?;
        check_replace(j, opts.force, "JUnit report", |t| t.starts_with(JUNIT_HEAD))?;
        // Checked before any scenario runs or any golden file is written, so a report that
        // cannot be written leaves nothing half done.
        let folder = j.parent().filter(|p| !p.as_os_str().is_empty());
        if folder.is_some_and(|f| !f.is_dir()) {
            return Err(Error::Config(format!(
                "JUnit report {}: the folder {} does not exist",
                j.display(),
                folder.unwrap_or(j).display()
            )));
        }
    }
    if opts.update {
        for sc in scs {
            let name = &sc.config.name;
            let p = baseline.join(format!("{name}.json"));
            fsguard::check_output_vs_inputs(&p, &refs(inputs))?;
            check_replace(&p, opts.force, "golden file", |t| {
                serde_json::from_str::<serde_json::Value>(t)
                    .is_ok_and(|d| check_golden(&p, &d, name).is_ok())
            })?;
        }
    }
    Ok(())
}

/// `cobot-track check`: runs each scenario and compares it with `baseline/<name>.json`.
pub fn check(
    scenarios: &[PathBuf],
    baseline: &Path,
    opts: &CheckOptions,
    load: &LoadOptions,
) -> Result<Outcome> {
    let tol = Tolerances::load(baseline)?;
    let (scs, mut inputs) = load_all(scenarios, load)?;
    inputs.push(baseline.to_path_buf());
    inputs.push(baseline.join("tolerances.toml"));
    let goldens: Vec<PathBuf> = scs
        .iter()
        .map(|sc| baseline.join(format!("{}.json", sc.config.name)))
        .collect();
    if !opts.update {
        inputs.extend(goldens.iter().cloned());
    }
    check_outputs(&scs, baseline, opts, &inputs)?;
    let mut rows: Vec<Comparison> = Vec::new();
    let mut docs = Vec::new();
    for (mut sc, golden) in scs.into_iter().zip(goldens) {
        let runs = sc.run_all().context("running the scenario")?;
        let doc = metrics_document(&sc, &runs);
        if opts.update {
            // The JUnit report of an update lists every value written, each passing but a
            // diverged run's, which fails there as in any check.
            rows.extend(compare(&sc.config.name, &doc, &doc, &tol));
            docs.push((golden, serde_json::to_string_pretty(&doc)? + "\n"));
            continue;
        }
        let g = read_golden(&golden, &sc.config.name)?;
        rows.extend(compare(&sc.config.name, &g, &doc, &tol));
    }
    if opts.update {
        std::fs::create_dir_all(baseline).map_err(|e| Error::io(baseline, e))?;
        for (p, text) in &docs {
            fsguard::write_file_atomic(p, text.as_bytes(), true, &refs(&inputs))?;
            outln!("updated {}", p.display());
        }
        if let Some(j) = &opts.junit {
            fsguard::write_file_atomic(j, junit(&rows).as_bytes(), true, &refs(&inputs))?;
            outln!("wrote {} ({} values baselined)", j.display(), rows.len());
        }
        // The golden file records a divergence, but a diverged run is never a pass: the
        // update says so and ends non-zero, as `run` does.
        let diverged: Vec<String> = rows
            .iter()
            .filter(|r| r.metric == "diverged" && !r.passed)
            .map(|r| {
                outln!(
                    "{} {}: DIVERGED at t = {:.4} s (recorded in the golden file; a check against it fails)",
                    r.scenario,
                    r.controller,
                    r.now.unwrap_or(f64::NAN)
                );
                format!("{}/{}", r.scenario, r.controller)
            })
            .collect();
        return Ok(if diverged.is_empty() {
            Outcome::Done
        } else {
            Outcome::Diverged(diverged)
        });
    }
    out!("{}", table(&rows));
    if let Some(j) = &opts.junit {
        fsguard::write_file_atomic(j, junit(&rows).as_bytes(), true, &refs(&inputs))?;
    }
    // Diverged runs first: the error line lists only the first few failures.
    let mut failing: Vec<&Comparison> = rows.iter().filter(|r| !r.passed).collect();
    failing.sort_by_key(|r| r.metric != "diverged");
    let failed: Vec<String> = failing
        .iter()
        .map(|r| format!("{}/{}/{}", r.scenario, r.controller, r.metric))
        .collect();
    if failed.is_empty() {
        outln!("check passed");
        Ok(Outcome::Done)
    } else {
        Ok(Outcome::CheckFailed(failed))
    }
}
