//! `reproduce`: the paper reproduction. Learn PDRF's gains, run the step and sine
//! comparisons of PD, PDR, PDRF and computed torque, check the paper's claims, and write
//! the paper's figures, a report and a render.

use std::path::{Path, PathBuf};

use super::learn::{learn_into, print_learning, LearnOptions};
use super::run::{run_into, RunOutput};
use super::{image_blocks, refs, write_figures, Outcome};
use crate::claims::{self, Claim};
use crate::config::controller::ControllerConfig;
use crate::config::scenario::ScenarioConfig;
use crate::error::{Context, Result};
use crate::figures::{self, Figure};
use crate::learn::{checkpoint_path, Learner};
use crate::output::Staging;
use crate::plant::Plant;
use crate::render::{render_run, RenderOptions};
use crate::report::{self, Block, Report};
use crate::scenario::Scenario;

/// Options of the reproduction.
#[derive(Debug, Clone)]
pub struct ReproduceOptions {
    /// Folder holding paper_learn.toml, paper_step.toml and paper_sine.toml.
    pub scenarios: PathBuf,
    pub force: bool,
    /// Continue an interrupted learning phase from its checkpoint.
    pub resume: bool,
    /// Render the PDRF sine run.
    pub video: bool,
}

/// Points the PDRF controllers of a loaded bundled scenario at freshly learned gains, and
/// builds it.
fn with_learned_gains(
    mut cfg: ScenarioConfig,
    dir: &Path,
    path: &Path,
    gains: &Path,
) -> Result<Scenario> {
    for c in cfg.controllers.iter_mut() {
        if let ControllerConfig::Pdrf { gains: g, .. } = c {
            *g = gains.to_path_buf();
        }
    }
    cfg.build(dir)
        .with_context(|| format!("loading scenario {}", path.display()))
}

/// The comparisons of the reproduction: (name, path, configuration, folder).
type Comparisons = Vec<(&'static str, PathBuf, ScenarioConfig, PathBuf)>;

/// Loads the three paper scenarios; returns the learning scenario, the comparisons and every
/// input (the scenarios folder, the scenarios and the files they read).
fn load_paper(scenarios: &Path) -> Result<(Scenario, Comparisons, Vec<PathBuf>)> {
    let learn_path = scenarios.join("paper_learn.toml");
    let learn_sc = super::run::load_scenario(&learn_path)?;
    let mut inputs = vec![scenarios.to_path_buf()];
    inputs.extend(super::run::inputs_of(&learn_path, &learn_sc));
    let mut comparisons = Vec::new();
    for (name, file) in [("step", "paper_step.toml"), ("sine", "paper_sine.toml")] {
        let path = scenarios.join(file);
        let (cfg, dir) = ScenarioConfig::load(&path).context("loading the scenario")?;
        inputs.extend(super::scenario_inputs(&path, &cfg, &dir));
        comparisons.push((name, path, cfg, dir));
    }
    Ok((learn_sc, comparisons, inputs))
}

/// `cobot-track reproduce` into the folder `out`.
pub fn reproduce(out: &Path, opts: &ReproduceOptions) -> Result<Outcome> {
    let started = std::time::Instant::now();
    let (learn_sc, comparisons, inputs) = load_paper(&opts.scenarios)?;
    let checkpoint = checkpoint_path(out);
    crate::fsguard::check_output_vs_inputs(&checkpoint, &refs(&inputs))?;
    let staging = Staging::create(out, opts.force, "reproduce", &refs(&inputs))?;
    println!(
        "== learning PDRF's gains ({})",
        opts.scenarios.join("paper_learn.toml").display()
    );
    let learn_opts = LearnOptions {
        resume: opts.resume,
        iterations: None,
    };
    let Some(learner) = learn_into(learn_sc, &staging, "learn/", &checkpoint, &learn_opts)? else {
        return Ok(Outcome::Interrupted);
    };
    print_learning(&learner);
    let gains = std::path::absolute(staging.path().join("learn/gains.toml"))
        .map_err(|e| crate::error::Error::io(staging.path(), e))?;
    let mut all = Vec::new();
    for (name, path, cfg, dir) in comparisons {
        println!("== {name} comparison ({})", path.display());
        let sc = with_learned_gains(cfg, &dir, &path, &gains)?;
        all.push(run_into(sc, &staging, &format!("{name}/"))?);
    }
    let (step, sine) = (&all[0], &all[1]);
    let claims = claims::evaluate(learner.rows(), &step.runs, &sine.runs);
    staging.write("claims.json", serde_json::to_string_pretty(&claims)? + "\n")?;
    staging.write("claims.md", claims::markdown(&claims))?;
    let figs = write_figures(&staging, "", paper_figures(&learner, step, sine))?;
    let rep = reproduction_report(&claims, &figs, &learner, step, sine);
    staging.write("report.md", rep.to_markdown())?;
    staging.write("report.html", rep.to_html())?;
    if opts.video {
        render_pdrf(sine, &staging)?;
    }
    println!("== the robust bound (paper Eqs. 19, 42-47)");
    let kappas = super::bound::DEFAULT_KAPPAS;
    let entries = [sine, step]
        .iter()
        .map(|r| super::bound::analyse(&r.scenario, &r.runs, &kappas))
        .collect::<Result<Vec<_>>>()?;
    entries
        .iter()
        .for_each(|e| super::bound::print_summary(&e.0));
    super::bound::write_bound(&staging, "bound/", entries)?;
    let dir = staging.commit()?;
    let _ = std::fs::remove_file(&checkpoint);
    println!("== claims");
    for c in &claims {
        let verdict = if c.holds { "holds" } else { "DOES NOT HOLD" };
        println!("  {} {verdict:<13} {}", c.id, c.paper);
    }
    println!(
        "wrote {} in {:.2} s",
        dir.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(Outcome::from_runs(all.iter().flat_map(|r| &r.runs)))
}

/// The paper's figures under their numbers.
fn paper_figures(learner: &Learner, step: &RunOutput, sine: &RunOutput) -> Vec<(String, Figure)> {
    let mut figs: Vec<(String, Figure)> = vec![(
        "fig01_learning_cost".into(),
        figures::learning_cost(learner.rows(), true),
    )];
    for j in 0..step.scenario.plant.dof() {
        figs.push((
            format!("fig{:02}_step_joint{}", 2 + j, j + 1),
            figures::step_response(&step.runs, j),
        ));
    }
    for j in 0..sine.scenario.plant.dof() {
        figs.push((
            format!("fig{:02}_sine_joint{}", 4 + j, j + 1),
            figures::tracking_with_zoom(&sine.runs, j, sine.scenario.ss_window),
        ));
    }
    for j in 0..sine.scenario.plant.dof() {
        figs.push((
            format!("fig{:02}_sine_panels_joint{}", 9 + j, j + 1),
            figures::tracking_error_input(&sine.runs, j),
        ));
    }
    figs.push(("gains_vs_iteration".into(), figures::gains(learner.rows())));
    if let Some(f) = figures::lyapunov(&sine.runs) {
        figs.push(("lyapunov_sine".into(), f));
    }
    figs
}

fn reproduction_report(
    claims: &[Claim],
    figs: &[(String, Vec<u8>)],
    learner: &Learner,
    step: &RunOutput,
    sine: &RunOutput,
) -> Report {
    let mut rep = Report::new("cobot-track: reproduction of Liu and Chen (2023) on a MuJoCo plant");
    rep.extend(report::claims_blocks(claims));
    rep.push(Block::Heading(1, "Figures".into()));
    rep.extend(image_blocks(figs, "figures/"));
    rep.push(Block::Heading(1, "Learning".into()));
    let g = learner.gains_file();
    rep.push(Block::Para(format!(
        "{} iterations: Q {:.4} -> {:.4}; final Kp = {:?}, Kd = {:?}.",
        g.iterations, g.first_cost, g.last_cost, g.final_gains.kp, g.final_gains.kd
    )));
    for (title, out) in [("Step comparison", step), ("Sine comparison", sine)] {
        rep.push(Block::Heading(1, title.into()));
        rep.extend(report::scenario_blocks(&out.scenario));
        rep.extend(report::inventory_blocks(&out.inventory));
        rep.extend(report::metrics_blocks(&out.runs));
    }
    rep
}

/// Renders the PDRF sine run into render/ of the staging folder.
fn render_pdrf(sine: &RunOutput, staging: &Staging) -> Result<()> {
    let Some(pdrf) = sine.runs.iter().find(|r| r.name == "PDRF") else {
        return Ok(());
    };
    println!("== rendering the PDRF sine run");
    let render_dir = staging.create_dir(Path::new("render"))?;
    let opts = RenderOptions {
        width: 480,
        height: 360,
        fps: 10.0,
    };
    let s = render_run(&sine.scenario.plant, &pdrf.log, &opts, &render_dir)
        .context("rendering the PDRF sine run")?;
    println!("rendered {} frames into render/", s.frames);
    Ok(())
}
