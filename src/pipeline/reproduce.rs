//! `reproduce`: the paper reproduction. Learn PDRF's gains, run the step and sine
//! comparisons of PD, PDR, PDRF and computed torque, check the paper's claims, and write
//! the paper's figures, a report and a render.

use super::LoadOptions;
use std::path::{Path, PathBuf};

use super::learn::{learn_into, print_learning, LearnOptions};
use super::run::{run_into, RunOutput};
use super::{refs, write_figures, Outcome};
use crate::config::controller::ControllerConfig;
use crate::config::scenario::ScenarioConfig;
use crate::learning::{checkpoint_path, Learner};
use crate::present::figures::{self, Figure};
use crate::present::report::{self, Block, Report};
use crate::scenario::Scenario;
use crate::sim::render::{render_run, RenderOptions};
use crate::sim::Plant;
use crate::study::claims::{self, Claim, Evidence};
use crate::study::verdicts::{self, VariantOutcome};
use crate::util::error::{Context, Result};
use crate::util::output::Staging;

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
    /// Run the studies beyond the paper's experiment as well (`cobot-track study`): the
    /// held-out sets, references and baselines, the sensitivity variants, the sampled-data
    /// margins and the bound from declared uncertainty.
    pub studies: bool,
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
    let mut sc = cfg
        .build(dir)
        .with_context(|| format!("loading scenario {}", path.display()))?;
    // What the output records (scenario.resolved.toml, the report): where the gains are once
    // the output is in place, beside the comparison's folder, not the staging folder the run
    // read them from.
    for c in sc.config.controllers.iter_mut() {
        if let ControllerConfig::Pdrf { gains: g, .. } = c {
            *g = PathBuf::from("../learn/gains.toml");
        }
    }
    Ok(sc)
}

/// The comparisons of the reproduction: (name, path, configuration, folder).
type Comparisons = Vec<(&'static str, PathBuf, ScenarioConfig, PathBuf)>;

/// Loads the three paper scenarios; returns the learning scenario, the comparisons and every
/// input (the scenarios folder, the scenarios and the files they read).
fn load_paper(
    scenarios: &Path,
    load: &LoadOptions,
) -> Result<(Scenario, Comparisons, Vec<PathBuf>)> {
    let learn_path = scenarios.join("paper_learn.toml");
    let learn_sc = super::run::load_scenario(&learn_path, load)?;
    let mut inputs = vec![scenarios.to_path_buf()];
    inputs.extend(super::run::inputs_of(&learn_path, &learn_sc));
    let mut comparisons = Vec::new();
    for (name, file) in [("step", "paper_step.toml"), ("sine", "paper_sine.toml")] {
        let path = scenarios.join(file);
        let (cfg, dir) = super::run::load_config(&path, load).context("loading the scenario")?;
        inputs.extend(super::scenario_inputs(&path, &cfg, &dir));
        comparisons.push((name, path, cfg, dir));
    }
    Ok((learn_sc, comparisons, inputs))
}

/// `cobot-track reproduce` (and, with `studies`, `cobot-track study`) into the folder `out`.
pub fn reproduce(out: &Path, opts: &ReproduceOptions, load: &LoadOptions) -> Result<Outcome> {
    let started = std::time::Instant::now();
    let (learn_sc, comparisons, mut inputs) = load_paper(&opts.scenarios, load)?;
    if opts.studies {
        inputs.extend(super::studies::Beyond::inputs(&opts.scenarios));
    }
    let checkpoint = checkpoint_path(out);
    crate::util::fsguard::check_output_vs_inputs(&checkpoint, &refs(&inputs))?;
    let what = if opts.studies { "study" } else { "reproduce" };
    let staging = Staging::create(out, opts.force, what, &refs(&inputs))?;
    let beyond = match opts.studies {
        true => Some(super::studies::Beyond::plan(&opts.scenarios, load)?),
        false => None,
    };
    let phase = learn_phase(learn_sc, beyond.as_ref(), &staging, &checkpoint, opts)?;
    let Some((learner, early)) = phase else {
        return Ok(Outcome::Interrupted);
    };
    let gains = std::path::absolute(staging.path().join("learn/gains.toml"))
        .map_err(|e| crate::util::error::Error::io(staging.path(), e))?;
    let mut all = Vec::new();
    for (name, path, cfg, dir) in comparisons {
        outln!("== {name} comparison ({})", path.display());
        let sc = with_learned_gains(cfg, &dir, &path, &gains)?;
        all.push(run_into(sc, &staging, &format!("{name}/"))?);
    }
    let limited = limited_sine(&opts.scenarios, &gains, &staging, load)?;
    let (step, sine) = (&all[0], &all[1]);
    let mut claims = claims::evaluate(&Evidence {
        learning: learner.rows(),
        step: &step.runs,
        sine: &sine.runs,
        sine_limited: Some((&limited.runs, &verdicts::TORQUE_LIMITS)),
    });
    if let Some(b) = &beyond {
        let outcomes = b.judge(&learner, early, &mut claims, &staging)?;
        staging.write(
            "sensitivity.json",
            serde_json::to_string_pretty(&super::studies::sensitivity_document(&outcomes))? + "\n",
        )?;
    }
    staging.write("claims.json", serde_json::to_string_pretty(&claims)? + "\n")?;
    staging.write(
        "claims.md",
        crate::present::tables::claims_markdown(&claims),
    )?;
    let figs = write_figures(&staging, "", paper_figures(&learner, step, sine))?;
    if opts.video {
        render_pdrf(sine, &staging)?;
    }
    bound_analysis(step, sine, &staging)?;
    let studies = match opts.studies {
        true => super::studies::sampled_and_uncertainty(&opts.scenarios, &staging, load)?,
        false => Vec::new(),
    };
    let rep = reproduction_report(&claims, &figs, &learner, step, sine, &studies);
    staging.write("report.md", rep.to_markdown())?;
    staging.write("report.html", rep.to_html())?;
    let dir = staging.commit()?;
    let _ = std::fs::remove_file(&checkpoint);
    print_claims(&claims);
    outln!(
        "wrote {} in {:.2} s",
        dir.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(Outcome::from_runs(all.iter().flat_map(|r| &r.runs)))
}

/// The learning, with (in a study) the sensitivity variants that learn from scratch on the
/// other core; `None` when interrupted.
fn learn_phase(
    learn_sc: Scenario,
    beyond: Option<&super::studies::Beyond>,
    staging: &Staging,
    checkpoint: &Path,
    opts: &ReproduceOptions,
) -> Result<Option<(Learner, Vec<VariantOutcome>)>> {
    outln!(
        "== learning PDRF's gains ({})",
        opts.scenarios.join("paper_learn.toml").display()
    );
    let early = beyond.map(|b| b.early()).unwrap_or_default();
    if !early.is_empty() {
        outln!(
            "   alongside: the {} sensitivity variants that do not start from its result",
            early.len()
        );
    }
    let learn_opts = LearnOptions {
        resume: opts.resume,
        iterations: None,
    };
    // The learning is sequential: the variants that need nothing of it use the other core.
    let (learned, early) = rayon::join(
        || learn_into(learn_sc, staging, "learn/", checkpoint, &learn_opts),
        || match beyond {
            Some(b) => verdicts::sensitivity(b.cfgs(), &early, None, &super::interrupted),
            None => Ok(Vec::new()),
        },
    );
    let Some(learner) = learned? else {
        return Ok(None);
    };
    let early = early?;
    print_learning(&learner);
    Ok(Some((learner, early)))
}

/// The robust bound of the step and sine runs (paper Eqs. 19, 42-47), into bound/.
fn bound_analysis(step: &RunOutput, sine: &RunOutput, staging: &Staging) -> Result<()> {
    outln!("== the robust bound (paper Eqs. 19, 42-47)");
    let kappas = super::bound::DEFAULT_KAPPAS;
    let entries = [sine, step]
        .iter()
        .map(|r| super::bound::analyse(&r.scenario, &r.runs, &kappas))
        .collect::<Result<Vec<_>>>()?;
    entries
        .iter()
        .for_each(|e| super::bound::print_summary(&e.0));
    super::bound::write_bound(staging, "bound/", entries)
}

/// The sine comparison with the learned gains on the same plant with torque limits (claim 4
/// reports it), written to sine_limited/.
fn limited_sine(
    scenarios: &Path,
    gains: &Path,
    staging: &Staging,
    load: &LoadOptions,
) -> Result<RunOutput> {
    let path = scenarios.join("paper_sine.toml");
    let (mut cfg, dir) = super::run::load_config(&path, load).context("loading the scenario")?;
    let names: Vec<String> = verdicts::PAPER_JOINTS
        .iter()
        .map(|s| s.to_string())
        .collect();
    verdicts::set_torque_limits(&mut cfg.plant, &names, &verdicts::TORQUE_LIMITS);
    cfg.name = format!("{}_torque_limited", cfg.name);
    outln!(
        "== sine comparison with torque limits {:?} N m",
        verdicts::TORQUE_LIMITS
    );
    let sc = with_learned_gains(cfg, &dir, &path, gains)?;
    run_into(sc, staging, "sine_limited/")
}

/// The claims on stdout: verdict, held-out fraction, and the variants that change it.
fn print_claims(claims: &[Claim]) {
    outln!(
        "== claims (nominal plant | held-out in distribution | out of distribution | variants that change the verdict)"
    );
    for c in claims {
        let verdict = if c.holds { "holds" } else { "DOES NOT HOLD" };
        let changed: Vec<&str> = c
            .sensitivity
            .iter()
            .filter(|v| v.holds != c.holds)
            .map(|v| v.variant.as_str())
            .collect();
        outln!(
            "  {} {verdict:<13} | {} | {} | {}",
            c.id,
            crate::present::tables::held_out_cell(c.held_out.as_ref()),
            crate::present::tables::held_out_cell(c.held_out_ood.as_ref()),
            if c.sensitivity.is_empty() {
                "not studied".to_string()
            } else if changed.is_empty() {
                "none".to_string()
            } else {
                changed.join("; ")
            }
        );
        outln!("      {}", c.summary);
    }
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

/// What a figure of the reproduction shows (its caption), from its file name.
fn caption(name: &str) -> String {
    let num = name
        .strip_prefix("fig")
        .and_then(|r| r.get(..2))
        .and_then(|n| n.parse::<u32>().ok());
    let joint = name.rsplit_once("joint").map_or("", |(_, j)| j);
    let what = if name.starts_with("fig01") {
        "the learning cost Q of each extremum-seeking iteration (log axis)".to_string()
    } else if name.contains("_step_") {
        format!("10-degree step response of joint {joint} on the perturbed plant, one curve per controller")
    } else if name.contains("sine_panels") {
        format!("sine tracking of joint {joint}: position, tracking error and control torque of each controller")
    } else if name.contains("_sine_") {
        format!("sine tracking of joint {joint}, with |e| over the steady-state window enlarged (log axis)")
    } else if name == "gains_vs_iteration" {
        "the feedback gains Kp and Kd of each learning iteration".into()
    } else if name == "lyapunov_sine" {
        "the Lyapunov function V(t) of paper Eq. 30 along the sine runs".into()
    } else {
        name.replace('_', " ")
    };
    match num {
        Some(n) => format!("Fig. {n}: {what}"),
        None => {
            let mut c = what.chars();
            c.next()
                .map(|f| f.to_uppercase().collect::<String>() + c.as_str())
                .unwrap_or_default()
        }
    }
}

fn reproduction_report(
    claims: &[Claim],
    figs: &[(String, Vec<u8>)],
    learner: &Learner,
    step: &RunOutput,
    sine: &RunOutput,
    studies: &[Block],
) -> Report {
    let mut rep = Report::new("cobot-track: reproduction of Liu and Chen (2023) on a MuJoCo plant");
    rep.extend(report::claims_blocks(claims));
    rep.push(Block::Heading(1, "Studies".into()));
    if studies.is_empty() {
        rep.push(Block::Para(
            "The held-out plants and references, the baselines, the sensitivity variants, the \
             sampled-data margins and the bound from declared uncertainty are studied by \
             `cobot-track study --out DIR` (docs/results.md); its report links each study's \
             files."
                .into(),
        ));
    }
    rep.extend(studies.iter().cloned());
    rep.push(Block::Heading(1, "Figures".into()));
    rep.extend(figs.iter().map(|(name, png)| Block::Image {
        caption: caption(name),
        path: format!("figures/{name}.png"),
        png: png.clone(),
    }));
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
    outln!("== rendering the PDRF sine run");
    let render_dir = staging.create_dir(Path::new("render"))?;
    let opts = RenderOptions {
        width: 480,
        height: 360,
        fps: 10.0,
    };
    let s = render_run(&sine.scenario.plant, &pdrf.log, &opts, &render_dir)
        .context("rendering the PDRF sine run")?;
    outln!("rendered {} frames into render/", s.frames);
    Ok(())
}
