//! `render`: one controller's run, rendered offscreen.

use std::path::{Path, PathBuf};

use crate::bail;
use crate::error::{Context, Result};
use crate::output::Staging;
use crate::plant::Plant;
use crate::render::{render_run, RenderOptions, RenderSummary};
use crate::run::RunLog;

/// Checks the frame rate and size of a render.
pub fn render_options(fps: f64, width: u32, height: u32) -> Result<RenderOptions> {
    if !(fps.is_finite() && fps > 0.0) {
        bail!("--fps {fps}: must be a positive number");
    }
    Ok(RenderOptions { width, height, fps })
}

/// `cobot-track render`: runs `controller` of the scenario and renders it into `out`.
pub fn render(
    scenario: &Path,
    controller: &str,
    out: &Path,
    force: bool,
    opts: &RenderOptions,
) -> Result<(PathBuf, RenderSummary)> {
    let mut sc = super::run::load_scenario(scenario)?;
    let Some(k) = sc.controller_index(controller) else {
        let names: Vec<&str> = sc.controllers.iter().map(|(n, _)| n.as_str()).collect();
        bail!(
            "--controller {controller}: the scenario has {}",
            names.join(", ")
        );
    };
    let staging = Staging::new(out, force)?;
    let mut log = RunLog::with_capacity(sc.plant.dof(), sc.steps());
    let outcome = sc.simulate(k, &mut log).context("running the scenario")?;
    if let Some(d) = &outcome.diverged {
        eprintln!(
            "note: {controller} diverged at t = {:.4} s ({}); rendering up to there",
            d.time, d.reason
        );
    }
    let summary = render_run(&sc.plant, &log, opts, staging.path()).context("rendering")?;
    let dir = staging.commit()?;
    Ok((dir, summary))
}
