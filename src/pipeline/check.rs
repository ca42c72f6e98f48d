//! `check`: the regression gate. Runs scenarios and compares their metrics with golden
//! files, within tolerances.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use super::Outcome;
use crate::bail;
use crate::check::{compare, junit, table, Comparison, Tolerances};
use crate::error::{Context, Error, Result};
use crate::output::write_atomic;
use crate::tables::metrics_document;

/// Options of a check.
#[derive(Debug, Clone, Default)]
pub struct CheckOptions {
    /// Write the current metrics as the new golden files instead of comparing.
    pub update: bool,
    /// Also write the comparison as JUnit XML here.
    pub junit: Option<PathBuf>,
}

/// A scenario name must be usable as a golden file name.
fn check_name(path: &Path, name: &str, names: &mut BTreeSet<String>) -> Result<()> {
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
        || name.starts_with('.')
    {
        bail!("{}: scenario name '{name}' cannot name a golden file (use letters, digits, '_', '-', '.')", path.display());
    }
    if !names.insert(name.to_string()) {
        bail!("two scenarios are named '{name}'; their golden files would collide");
    }
    Ok(())
}

fn read_golden(path: &Path) -> Result<serde_json::Value> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::io(path, e))
        .with_context(|| {
            format!(
                "reading golden file {} (create it with --update)",
                path.display()
            )
        })?;
    serde_json::from_str(&text)
        .map_err(Error::from)
        .with_context(|| format!("{} is not valid JSON", path.display()))
}

/// `cobot-track check`: runs each scenario and compares it with `baseline/<name>.json`.
pub fn check(scenarios: &[PathBuf], baseline: &Path, opts: &CheckOptions) -> Result<Outcome> {
    let tol = Tolerances::load(baseline)?;
    let mut rows: Vec<Comparison> = Vec::new();
    let mut docs = Vec::new();
    let mut names = BTreeSet::new();
    for path in scenarios {
        let mut sc = super::run::load_scenario(path)?;
        check_name(path, &sc.config.name, &mut names)?;
        let runs = sc.run_all().context("running the scenario")?;
        let doc = metrics_document(&sc, &runs);
        let golden = baseline.join(format!("{}.json", sc.config.name));
        if opts.update {
            docs.push((golden, serde_json::to_string_pretty(&doc)? + "\n"));
            continue;
        }
        rows.extend(compare(&sc.config.name, &read_golden(&golden)?, &doc, &tol));
    }
    if opts.update {
        std::fs::create_dir_all(baseline).map_err(|e| Error::io(baseline, e))?;
        for (p, text) in &docs {
            write_atomic(p, text.as_bytes())?;
            println!("updated {}", p.display());
        }
        return Ok(Outcome::Done);
    }
    print!("{}", table(&rows));
    if let Some(j) = &opts.junit {
        write_atomic(j, junit(&rows).as_bytes())?;
    }
    let failed: Vec<String> = rows
        .iter()
        .filter(|r| !r.passed)
        .map(|r| format!("{}/{}/{}", r.scenario, r.controller, r.metric))
        .collect();
    if failed.is_empty() {
        println!("check passed");
        Ok(Outcome::Done)
    } else {
        Ok(Outcome::CheckFailed(failed))
    }
}
