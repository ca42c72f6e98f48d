//! `render`: one controller's run, rendered offscreen.

use super::LoadOptions;
use std::path::{Path, PathBuf};

use super::refs;
use crate::bail;
use crate::closed_loop::RunLog;
use crate::sim::render::{render_run, RenderOptions, RenderSummary};
use crate::sim::Plant;
use crate::util::error::{Context, Result};
use crate::util::fsguard::{self, MAX_FPS, MAX_FRAMES, MAX_IMAGE_SIDE};
use crate::util::opt::Opt;
use crate::util::output::Staging;
use crate::util::validate::show;

/// Checks the frame rate and size of a render against their caps.
pub fn render_options(fps: f64, width: u32, height: u32) -> Result<RenderOptions> {
    fsguard::cap_positive_f64(&Opt::Fps.to_string(), fps, MAX_FPS)?;
    for (flag, v) in [(Opt::Width, width), (Opt::Height, height)] {
        if v == 0 {
            bail!("{flag} 0: a frame needs at least one pixel");
        }
        fsguard::cap_count(&flag.to_string(), u64::from(v), MAX_IMAGE_SIDE)?;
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
    load: &LoadOptions,
) -> Result<(PathBuf, RenderSummary)> {
    let mut sc = super::run::load_scenario(scenario, load)?;
    let Some(k) = sc.controller_index(controller) else {
        let names: Vec<&str> = sc.controllers.iter().map(|(n, _)| n.as_str()).collect();
        bail!(
            "{opt_controller} {}: the scenario has {}",
            fsguard::clip(controller, 60),
            names.join(", "),
            opt_controller = Opt::Controller
        );
    };
    // Frames between control steps would repeat the same logged state.
    let rate = 1.0 / sc.plant.control_period();
    if opts.fps > rate * (1.0 + 1e-9) {
        bail!(
            "{opt_fps} {}: at most {} (the control rate, 1 / plant.control_period)",
            show(opts.fps),
            show(rate),
            opt_fps = Opt::Fps
        );
    }
    let frames = (sc.options.duration * opts.fps).floor() + 1.0;
    if frames > MAX_FRAMES as f64 {
        bail!(
            "{opt_fps} {}: {} s would take {frames} frames; at most {MAX_FRAMES} (lower {opt_fps})",
            show(opts.fps),
            show(sc.options.duration),
            opt_fps = Opt::Fps
        );
    }
    let inputs = super::run::inputs_of(scenario, &sc);
    let staging = Staging::create(out, force, "render", &refs(&inputs))?;
    let mut log = RunLog::with_capacity(sc.plant.dof(), sc.steps());
    let outcome = sc.simulate(k, &mut log).context("running the scenario")?;
    if let Some(d) = &outcome.diverged {
        errln!(
            "note: {controller} diverged at t = {:.4} s ({}); rendering up to there",
            d.time,
            d.reason
        );
    }
    let summary = render_run(&sc.plant, &log, opts, staging.path()).context("rendering")?;
    if let Some(n) = &summary.notice {
        errln!("note: {n}");
    }
    let dir = staging.commit()?;
    Ok((dir, summary))
}
