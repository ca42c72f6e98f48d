//! The `cobot-track` command line.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use nalgebra::{DMatrix, DVector};
use serde_json::json;

use cobot_track::dynamics::{check_state, Dynamics, SerialChain};
use std::sync::atomic::{AtomicBool, Ordering};

use cobot_track::control::ControllerConfig;
use cobot_track::figures;
use cobot_track::learn::{checkpoint_path, read_checkpoint, write_checkpoint, Learner};
use cobot_track::output::Staging;
use cobot_track::plant::inventory::inventory;
use cobot_track::plant::{joint_addresses, load_model, Plant};
use cobot_track::render::{render_run, RenderOptions};
use cobot_track::report::{self, Block, Report};
use cobot_track::scenario::{
    comparison_table, metrics_document, ControllerRun, Scenario, ScenarioConfig,
};
use indicatif::{ProgressBar, ProgressStyle};

#[derive(Parser)]
#[command(
    name = "cobot-track",
    version,
    about = "Test robot-arm trajectory-tracking controllers against MuJoCo"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the nominal dynamics (H, C, G, bias) at a state as JSON, optionally beside MuJoCo's.
    Model(ModelArgs),
    /// Run every controller of a scenario on its plant; write metrics, logs and the resolved scenario.
    Run(RunArgs),
    /// Learn a PDR controller's gains by extremum seeking (the paper's PDRF).
    Learn(LearnArgs),
    /// The paper reproduction: learn PDRF's gains, run the step and sine comparisons of PD,
    /// PDR, PDRF and computed torque, and check the paper's claims.
    Reproduce(ReproduceArgs),
    /// Measure speed: bare mj_step against the closed loop, learning throughput, reproduction wall time.
    Bench(BenchArgs),
    /// Render a controller's run offscreen (OSMesa): PNG frames, an animated GIF, and an MP4 when ffmpeg is on PATH.
    Render(RenderArgs),
    /// Monte-Carlo robustness sweep: every controller on sampled plants, in parallel.
    Sweep(SweepArgs),
    /// Combine the shards of a sweep into one result.
    SweepMerge(SweepMergeArgs),
    /// Compare scenario runs' metrics with golden files; exit 1 when any moved beyond tolerance.
    Check(CheckArgs),
    /// Print (and optionally write as JSON) every difference between a scenario's nominal model and its plant.
    Inventory(InventoryArgs),
}

#[derive(clap::Args)]
struct RunArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Replace a non-empty output folder.
    #[arg(long)]
    force: bool,
}

#[derive(clap::Args)]
struct LearnArgs {
    /// Scenario file with a [learning] table.
    scenario: PathBuf,
    /// Output folder (learning.csv, gains.toml); the checkpoint is kept beside it as
    /// DIR.checkpoint.json.
    #[arg(long)]
    out: PathBuf,
    /// Continue from DIR.checkpoint.json.
    #[arg(long)]
    resume: bool,
    /// Replace a non-empty output folder (and ignore an old checkpoint).
    #[arg(long)]
    force: bool,
    /// Override learning.iterations.
    #[arg(long)]
    iterations: Option<u64>,
}

#[derive(clap::Args)]
struct ReproduceArgs {
    /// Output folder.
    #[arg(long, default_value = "out/paper")]
    out: PathBuf,
    /// Folder holding paper_learn.toml, paper_step.toml and paper_sine.toml.
    #[arg(long, default_value = "scenarios")]
    scenarios: PathBuf,
    /// Replace a non-empty output folder.
    #[arg(long)]
    force: bool,
    /// Continue an interrupted learning phase from DIR.checkpoint.json.
    #[arg(long)]
    resume: bool,
    /// Skip the rendering of the PDRF sine run.
    #[arg(long)]
    no_video: bool,
}

#[derive(clap::Args)]
struct BenchArgs {
    /// Folder holding the paper scenarios.
    #[arg(long, default_value = "scenarios")]
    scenarios: PathBuf,
    /// Repetitions of each timing (the best is reported).
    #[arg(long, default_value_t = 3)]
    repeat: usize,
    /// Skip the whole-reproduction timing.
    #[arg(long)]
    no_reproduce: bool,
    /// Print the figures as one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct RenderArgs {
    /// Scenario file.
    scenario: PathBuf,
    /// Name of the controller whose run is rendered.
    #[arg(long)]
    controller: String,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Frames per second of simulated time.
    #[arg(long, default_value_t = 25.0)]
    fps: f64,
    #[arg(long, default_value_t = 640)]
    width: u32,
    #[arg(long, default_value_t = 480)]
    height: u32,
    /// Replace a non-empty output folder.
    #[arg(long)]
    force: bool,
}

#[derive(clap::Args)]
struct SweepArgs {
    /// Scenario file with a [sweep] table.
    scenario: PathBuf,
    /// Number of sampled plants (over all shards).
    #[arg(long)]
    samples: usize,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Worker threads (default: one per core).
    #[arg(long)]
    threads: Option<usize>,
    /// Run only shard I of K (samples with index % K == I), e.g. from a Slurm array task.
    #[arg(long)]
    shard: Option<String>,
    /// Replace a non-empty output folder (and ignore an old checkpoint).
    #[arg(long)]
    force: bool,
    /// Continue from DIR.checkpoint.json.
    #[arg(long)]
    resume: bool,
}

#[derive(clap::Args)]
struct SweepMergeArgs {
    /// Output folders of the shards.
    #[arg(required = true)]
    shards: Vec<PathBuf>,
    /// Output folder of the merged result.
    #[arg(long)]
    out: PathBuf,
    /// Replace a non-empty output folder.
    #[arg(long)]
    force: bool,
}

#[derive(clap::Args)]
struct CheckArgs {
    /// Scenario files to run and compare.
    #[arg(required = true)]
    scenarios: Vec<PathBuf>,
    /// Folder of golden files (<scenario name>.json, optional tolerances.toml).
    #[arg(long)]
    baseline: PathBuf,
    /// Write the current metrics as the new golden files instead of comparing.
    #[arg(long)]
    update: bool,
    /// Also write the comparison as JUnit XML.
    #[arg(long)]
    junit: Option<PathBuf>,
}

#[derive(clap::Args)]
struct InventoryArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Also write the inventory as JSON to this file.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(clap::Args)]
struct ModelArgs {
    /// URDF of the nominal model.
    #[arg(long)]
    urdf: PathBuf,
    /// Joint angles, comma separated [rad or m].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    q: Vec<f64>,
    /// Joint velocities, comma separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    qd: Vec<f64>,
    /// Also evaluate MuJoCo's M and qfrc_bias on the same model.
    #[arg(long)]
    mujoco: bool,
    /// Model file for the MuJoCo side (default: the URDF itself). Implies --mujoco.
    #[arg(long)]
    mjcf: Option<PathBuf>,
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|r| m.row(r).iter().copied().collect())
        .collect()
}

fn cmd_model(a: &ModelArgs) -> Result<()> {
    let chain = SerialChain::from_urdf(&a.urdf).context("loading the nominal model")?;
    check_state(&chain, &a.q, &a.qd).context("checking --q and --qd")?;
    let q = DVector::from_vec(a.q.clone());
    let qd = DVector::from_vec(a.qd.clone());
    let h = chain.mass_matrix(&q);
    let c = chain.coriolis_matrix(&q, &qd);
    let g = chain.gravity(&q);
    let bias = chain.bias(&q, &qd);
    let mut out = json!({
        "joints": chain.joint_names(),
        "q": a.q, "qd": a.qd,
        "H": rows(&h), "C": rows(&c),
        "G": g.as_slice(), "bias": bias.as_slice(),
    });
    if a.mujoco || a.mjcf.is_some() {
        let file: &Path = a.mjcf.as_deref().unwrap_or(&a.urdf);
        let model = load_model(file).context("loading the MuJoCo model")?;
        let (qpos, dof) = joint_addresses(&model);
        if dof.len() != chain.dof() {
            bail!(
                "{} has {} joints but the nominal model {} has {}",
                file.display(),
                dof.len(),
                a.urdf.display(),
                chain.dof()
            );
        }
        let (m, b) = cobot_track::plant::mass_and_bias(&model, &qpos, &dof, &a.q, &a.qd)?;
        let n = chain.dof();
        let mm = DMatrix::from_row_slice(n, n, &m);
        let diff = (&mm - &h)
            .iter()
            .chain((DVector::from_vec(b.clone()) - &bias).iter())
            .fold(0.0f64, |acc, v| acc.max(v.abs()));
        out["mujoco"] = json!({ "file": file.display().to_string(), "M": rows(&mm), "bias": b });
        out["max_abs_diff"] = json!(diff);
    }
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}

fn load_scenario(path: &Path) -> Result<Scenario> {
    Scenario::from_file(path).context("loading the scenario")
}

/// What one scenario run left behind, for reports and renders.
struct RunOutput {
    sc: Scenario,
    runs: Vec<ControllerRun>,
    inv: cobot_track::plant::inventory::Inventory,
}

/// Writes figures as PNG and SVG under `prefix`figures/ and returns their PNG bytes.
fn write_figures(
    staging: &Staging,
    prefix: &str,
    figs: Vec<(String, figures::Figure)>,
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

fn image_blocks(figs: &[(String, Vec<u8>)], dir: &str) -> Vec<Block> {
    figs.iter()
        .map(|(name, png)| Block::Image {
            caption: name.replace('_', " "),
            path: format!("{dir}{name}.png"),
            png: png.clone(),
        })
        .collect()
}

/// Runs a built scenario and writes its outputs under `prefix` in the staging folder: metrics,
/// logs, the resolved scenario, the inventory, figures and a report.
fn run_into(mut sc: Scenario, staging: &Staging, prefix: &str) -> Result<RunOutput> {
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
    Ok(RunOutput { sc, runs, inv })
}

fn diverged_names(runs: &[ControllerRun]) -> Vec<&str> {
    runs.iter()
        .filter(|r| r.diverged.is_some())
        .map(|r| r.name.as_str())
        .collect()
}

fn cmd_run(a: &RunArgs) -> Result<ExitCode> {
    let sc = load_scenario(&a.scenario)?;
    let staging = Staging::new(&a.out, a.force)?;
    let runs = run_into(sc, &staging, "")?.runs;
    let dir = staging.commit()?;
    println!("wrote {}", dir.display());
    let diverged = diverged_names(&runs);
    if !diverged.is_empty() {
        eprintln!("error: diverged: {}", diverged.join(", "));
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}

/// Loads a bundled scenario and points its PDRF controllers at freshly learned gains.
fn with_learned_gains(path: &Path, gains: &Path) -> Result<Scenario> {
    let (mut cfg, dir) = ScenarioConfig::load(path).context("loading the scenario")?;
    for c in cfg.controllers.iter_mut() {
        if let ControllerConfig::Pdrf { gains: g, .. } = c {
            *g = gains.to_path_buf();
        }
    }
    cfg.build(&dir)
        .with_context(|| format!("loading scenario {}", path.display()))
}

fn cmd_reproduce(a: &ReproduceArgs) -> Result<ExitCode> {
    let started = std::time::Instant::now();
    let checkpoint = checkpoint_path(&a.out);
    let staging = Staging::new(&a.out, a.force)?;
    let learn_sc = a.scenarios.join("paper_learn.toml");
    println!("== learning PDRF's gains ({})", learn_sc.display());
    let Some(learner) = learn_into(&learn_sc, &staging, "learn/", &checkpoint, a.resume, None)?
    else {
        return Ok(ExitCode::from(130));
    };
    print_learning(&learner);
    let gains = std::path::absolute(staging.path().join("learn/gains.toml"))?;
    let mut all = Vec::new();
    for (name, file) in [("step", "paper_step.toml"), ("sine", "paper_sine.toml")] {
        let path = a.scenarios.join(file);
        println!("== {name} comparison ({})", path.display());
        let sc = with_learned_gains(&path, &gains)?;
        all.push(run_into(sc, &staging, &format!("{name}/"))?);
    }
    let (step, sine) = (&all[0], &all[1]);
    let claims = cobot_track::claims::evaluate(learner.rows(), &step.runs, &sine.runs);
    staging.write("claims.json", serde_json::to_string_pretty(&claims)? + "\n")?;
    staging.write("claims.md", cobot_track::claims::markdown(&claims))?;
    // The paper's figures under their numbers.
    let mut paper_figs: Vec<(String, figures::Figure)> = vec![(
        "fig01_learning_cost".into(),
        figures::learning_cost(learner.rows(), true),
    )];
    for j in 0..step.sc.plant.dof() {
        paper_figs.push((
            format!("fig{:02}_step_joint{}", 2 + j, j + 1),
            figures::step_response(&step.runs, j),
        ));
    }
    for j in 0..sine.sc.plant.dof() {
        paper_figs.push((
            format!("fig{:02}_sine_joint{}", 4 + j, j + 1),
            figures::tracking_with_zoom(&sine.runs, j, sine.sc.ss_window),
        ));
    }
    for j in 0..sine.sc.plant.dof() {
        paper_figs.push((
            format!("fig{:02}_sine_panels_joint{}", 9 + j, j + 1),
            figures::tracking_error_input(&sine.runs, j),
        ));
    }
    paper_figs.push(("gains_vs_iteration".into(), figures::gains(learner.rows())));
    if let Some(f) = figures::lyapunov(&sine.runs) {
        paper_figs.push(("lyapunov_sine".into(), f));
    }
    let figs = write_figures(&staging, "", paper_figs)?;
    let mut rep = Report::new("cobot-track: reproduction of Liu and Chen (2023) on a MuJoCo plant");
    rep.extend(report::claims_blocks(&claims));
    rep.push(Block::Heading(1, "Figures".into()));
    rep.extend(image_blocks(&figs, "figures/"));
    rep.push(Block::Heading(1, "Learning".into()));
    let g = learner.gains_file();
    rep.push(Block::Para(format!(
        "{} iterations: Q {:.4} -> {:.4}; final Kp = {:?}, Kd = {:?}.",
        g.iterations, g.first_cost, g.last_cost, g.final_gains.kp, g.final_gains.kd
    )));
    for (title, out) in [("Step comparison", step), ("Sine comparison", sine)] {
        rep.push(Block::Heading(1, title.into()));
        rep.extend(report::scenario_blocks(&out.sc));
        rep.extend(report::inventory_blocks(&out.inv));
        rep.extend(report::metrics_blocks(&out.runs));
    }
    staging.write("report.md", rep.to_markdown())?;
    staging.write("report.html", rep.to_html())?;
    if !a.no_video {
        if let Some(pdrf) = sine.runs.iter().find(|r| r.name == "PDRF") {
            println!("== rendering the PDRF sine run");
            let render_dir = staging.path().join("render");
            let s = render_run(
                &sine.sc.plant,
                &pdrf.log,
                &render_opts(10.0, 480, 360)?,
                &render_dir,
            )
            .context("rendering the PDRF sine run")?;
            println!("rendered {} frames into render/", s.frames);
        }
    }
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
    let diverged: Vec<&str> = all.iter().flat_map(|r| diverged_names(&r.runs)).collect();
    if !diverged.is_empty() {
        eprintln!("error: diverged: {}", diverged.join(", "));
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
fn progress_bar(len: u64, template: &'static str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template(template)
            .expect("static template")
            .progress_chars("=> "),
    );
    bar
}

/// Set by SIGINT / SIGTERM; long loops check it between iterations.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

fn install_interrupt_handler() {
    // A second call (several commands in one process) is harmless: the first handler stays.
    let _ = ctrlc::set_handler(|| INTERRUPTED.store(true, Ordering::SeqCst));
}

/// Learns on `scenario`; writes learning.csv and gains.toml into `staging_dir` (relative name
/// `prefix`). Returns `None` when interrupted (after writing a checkpoint).
fn learn_into(
    scenario: &Path,
    staging: &Staging,
    prefix: &str,
    checkpoint: &Path,
    resume: bool,
    iterations: Option<u64>,
) -> Result<Option<Learner>> {
    let sc = load_scenario(scenario)?;
    let mut learner = Learner::new(sc).context("setting up the learning")?;
    if resume {
        let cp = read_checkpoint(checkpoint).context("resuming")?;
        learner
            .restore(cp)
            .with_context(|| format!("resuming from {}", checkpoint.display()))?;
        eprintln!("resuming at iteration {}", learner.done());
    }
    let total = iterations.unwrap_or(learner.config().iterations);
    if total == 0 {
        bail!("--iterations 0: at least one iteration is needed");
    }
    let every = learner.config().checkpoint_every;
    install_interrupt_handler();
    let bar = progress_bar(total, "learning {pos}/{len} [{bar:30}] {msg} eta {eta}");
    bar.set_position(learner.done());
    while learner.done() < total {
        if INTERRUPTED.load(Ordering::SeqCst) {
            bar.abandon();
            write_checkpoint(checkpoint, &learner.checkpoint())?;
            eprintln!(
                "interrupted at iteration {}; checkpoint written to {} (continue with --resume)",
                learner.done(),
                checkpoint.display()
            );
            return Ok(None);
        }
        let row = learner.step()?;
        bar.set_message(format!("Q = {:.4}", row.cost));
        bar.inc(1);
        if every > 0 && learner.done() % every == 0 && learner.done() < total {
            write_checkpoint(checkpoint, &learner.checkpoint())?;
        }
    }
    bar.finish_and_clear();
    let g = learner.gains_file();
    staging.write(&format!("{prefix}learning.csv"), learner.csv())?;
    staging.write(&format!("{prefix}gains.toml"), toml::to_string(&g)?)?;
    staging.write(
        &format!("{prefix}scenario.resolved.toml"),
        learner.scenario().resolved_toml()?,
    )?;
    write_figures(staging, prefix, learning_figures(learner.rows()))?;
    Ok(Some(learner))
}

fn learning_figures(rows: &[cobot_track::learn::LearnRow]) -> Vec<(String, figures::Figure)> {
    vec![
        ("cost".into(), figures::learning_cost(rows, true)),
        ("cost_linear".into(), figures::learning_cost(rows, false)),
        ("gains".into(), figures::gains(rows)),
    ]
}

fn print_learning(l: &Learner) {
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
fn resumable_output(out: &Path, resume: bool, force: bool) -> Result<(PathBuf, Staging)> {
    let checkpoint = checkpoint_path(out);
    if checkpoint.exists() && !resume && !force {
        bail!(
            "a checkpoint {} exists: pass --resume to continue it or --force to start over",
            checkpoint.display()
        );
    }
    Ok((checkpoint, Staging::new(out, force)?))
}

fn cmd_learn(a: &LearnArgs) -> Result<ExitCode> {
    let (checkpoint, staging) = resumable_output(&a.out, a.resume, a.force)?;
    match learn_into(
        &a.scenario,
        &staging,
        "",
        &checkpoint,
        a.resume,
        a.iterations,
    )? {
        None => Ok(ExitCode::from(130)),
        Some(l) => {
            let dir = staging.commit()?;
            let _ = std::fs::remove_file(&checkpoint);
            print_learning(&l);
            println!("wrote {}", dir.display());
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn render_opts(fps: f64, width: u32, height: u32) -> Result<RenderOptions> {
    if !(fps.is_finite() && fps > 0.0) {
        bail!("--fps {fps}: must be a positive number");
    }
    Ok(RenderOptions { width, height, fps })
}

fn cmd_render(a: &RenderArgs) -> Result<()> {
    let opts = render_opts(a.fps, a.width, a.height)?;
    let mut sc = load_scenario(&a.scenario)?;
    let names: Vec<String> = sc.controllers.iter().map(|(n, _)| n.clone()).collect();
    let Some(k) = names.iter().position(|n| n == &a.controller) else {
        bail!(
            "--controller {}: the scenario has {}",
            a.controller,
            names.join(", ")
        );
    };
    let staging = Staging::new(&a.out, a.force)?;
    let (_, ctrl) = &mut sc.controllers[k];
    let steps = cobot_track::run::step_count(sc.options.duration, sc.plant.control_period());
    let mut log = cobot_track::run::RunLog::with_capacity(sc.plant.dof(), steps);
    let out = cobot_track::run::simulate(
        &mut sc.plant,
        ctrl.as_mut(),
        sc.reference.as_ref(),
        &sc.options,
        &mut log,
    )
    .context("running the scenario")?;
    if let Some(d) = &out.diverged {
        eprintln!(
            "note: {} diverged at t = {:.4} s ({}); rendering up to there",
            a.controller, d.time, d.reason
        );
    }
    let summary = render_run(&sc.plant, &log, &opts, staging.path()).context("rendering")?;
    let dir = staging.commit()?;
    println!(
        "rendered {} frames of {} ({}x{} at {} fps) into {}{}",
        summary.frames,
        a.controller,
        opts.width,
        opts.height,
        opts.fps,
        dir.display(),
        if summary.mp4.is_some() {
            " (PNG, GIF, MP4)"
        } else {
            " (PNG, GIF; no ffmpeg on PATH for an MP4)"
        }
    );
    Ok(())
}

/// What a sweep shard records beside its samples, for merging and resuming.
#[derive(serde::Serialize, serde::Deserialize)]
struct SweepMeta {
    scenario: String,
    fingerprint: String,
    samples: usize,
    shard: cobot_track::sweep::Shard,
    parameters: usize,
    joints: usize,
}

/// The finished samples travel as samples.csv text, which keeps NaN and infinities exactly
/// (JSON cannot).
#[derive(serde::Serialize, serde::Deserialize)]
struct SweepCheckpoint {
    meta: SweepMeta,
    samples_csv: String,
}

fn write_sweep(
    staging: &Staging,
    meta: &SweepMeta,
    sw: &cobot_track::sweep::SweepConfig,
    rows: &[cobot_track::sweep::SampleRow],
) -> Result<()> {
    use cobot_track::sweep;
    staging.write("samples.csv", sweep::to_csv(sw, meta.joints, rows))?;
    staging.write(
        "summary.json",
        serde_json::to_string_pretty(&sweep::summary(rows))? + "\n",
    )?;
    staging.write("shard.json", serde_json::to_string_pretty(meta)? + "\n")?;
    staging.write("sweep.toml", toml::to_string(sw)?)?;
    write_figures(
        staging,
        "",
        vec![("sweep_ss_error".into(), sweep::figure(rows))],
    )?;
    Ok(())
}

fn print_sweep_summary(rows: &[cobot_track::sweep::SampleRow]) {
    let s = cobot_track::sweep::summary(rows);
    println!(
        "{:<12} {:>8} {:>10} {:>12} {:>12} {:>12}",
        "controller", "samples", "diverged", "median ss1", "p95 ss1", "max ss1"
    );
    if let Some(obj) = s["controllers"].as_object() {
        for (name, m) in obj {
            let f = |k: &str| {
                m["ss_max_abs_deg_1"][k]
                    .as_f64()
                    .map(|v| format!("{v:.4}"))
                    .unwrap_or_else(|| "-".into())
            };
            println!(
                "{:<12} {:>8} {:>9.1}% {:>12} {:>12} {:>12}",
                name,
                m["samples"],
                100.0 * m["fraction_diverged"].as_f64().unwrap_or(0.0),
                f("median"),
                f("p95"),
                f("max")
            );
        }
    }
}

fn cmd_sweep(a: &SweepArgs) -> Result<ExitCode> {
    use cobot_track::sweep::{run_samples, Shard};
    let (cfg, dir) = ScenarioConfig::load(&a.scenario).context("loading the scenario")?;
    let sw = cfg
        .sweep
        .clone()
        .context("the scenario has no [sweep] table")?;
    sw.check(&cfg.plant).context("checking [sweep]")?;
    if a.samples == 0 {
        bail!("--samples 0: at least one sample is needed");
    }
    // Build once up front: a scenario that does not build fails here, not in a worker.
    let probe = cfg.build(&dir).context("loading the scenario")?;
    let shard = match &a.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard { index: 0, count: 1 },
    };
    let per_shard = a.samples.saturating_sub(shard.index).div_ceil(shard.count);
    if per_shard > cobot_track::sweep::MAX_SAMPLES_PER_RUN {
        bail!(
            "--samples {}: this run would do {per_shard} samples; at most {} per run (split the sweep with --shard I/K)",
            a.samples,
            cobot_track::sweep::MAX_SAMPLES_PER_RUN
        );
    }
    let meta = SweepMeta {
        scenario: cfg.name.clone(),
        fingerprint: cfg.fingerprint(),
        samples: a.samples,
        shard,
        parameters: sw.parameters.len(),
        joints: probe.plant.dof(),
    };
    let steps_per_sample =
        cobot_track::run::step_count(probe.options.duration, probe.plant.control_period())
            * probe.plant.substeps()
            * probe.controllers.len();
    drop(probe);
    let (checkpoint, staging) = resumable_output(&a.out, a.resume, a.force)?;
    let mut rows: Vec<cobot_track::sweep::SampleRow> = Vec::new();
    if a.resume {
        let text = std::fs::read_to_string(&checkpoint)
            .with_context(|| format!("reading {}", checkpoint.display()))?;
        let cp: SweepCheckpoint = serde_json::from_str(&text)
            .with_context(|| format!("{} is not a sweep checkpoint", checkpoint.display()))?;
        if cp.meta.fingerprint != meta.fingerprint
            || cp.meta.samples != meta.samples
            || cp.meta.shard != meta.shard
        {
            bail!(
                "the checkpoint {} belongs to another sweep (scenario, samples or shard differ)",
                checkpoint.display()
            );
        }
        rows = cobot_track::sweep::from_csv(&cp.samples_csv, cp.meta.parameters, cp.meta.joints)
            .with_context(|| format!("reading {}", checkpoint.display()))?;
        eprintln!(
            "resuming with {} samples done",
            rows.iter()
                .map(|r| r.sample)
                .collect::<std::collections::BTreeSet<_>>()
                .len()
        );
    }
    let done: std::collections::BTreeSet<usize> = rows.iter().map(|r| r.sample).collect();
    let todo: Vec<usize> = shard
        .samples(a.samples)
        .into_iter()
        .filter(|i| !done.contains(i))
        .collect();
    install_interrupt_handler();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()
        .context("starting the worker threads")?;
    let bar = progress_bar(todo.len() as u64, "sweep {pos}/{len} [{bar:30}] eta {eta}");
    let t0 = std::time::Instant::now();
    let results =
        pool.install(|| run_samples(&cfg, &dir, &sw, &todo, &INTERRUPTED, &|| bar.inc(1)))?;
    bar.finish_and_clear();
    let elapsed = t0.elapsed().as_secs_f64();
    let ran = results.iter().filter(|r| r.is_some()).count();
    for r in results.into_iter().flatten() {
        rows.extend(r);
    }
    rows.sort_by_key(|r| r.sample);
    if INTERRUPTED.load(Ordering::SeqCst) {
        write_atomic(
            &checkpoint,
            &serde_json::to_string(&SweepCheckpoint {
                samples_csv: cobot_track::sweep::to_csv(&sw, meta.joints, &rows),
                meta,
            })?,
        )?;
        eprintln!(
            "interrupted; checkpoint written to {} (continue with --resume)",
            checkpoint.display()
        );
        return Ok(ExitCode::from(130));
    }
    write_sweep(&staging, &meta, &sw, &rows)?;
    let rate = (ran * steps_per_sample) as f64 / elapsed.max(1e-9);
    let timing = serde_json::json!({"samples_run": ran, "seconds": elapsed, "threads": pool.current_num_threads(),
        "simulated_steps": ran * steps_per_sample, "msteps_per_s": rate / 1e6});
    staging.write("timing.json", serde_json::to_string_pretty(&timing)? + "\n")?;
    let out = staging.commit()?;
    let _ = std::fs::remove_file(&checkpoint);
    print_sweep_summary(&rows);
    println!(
        "{ran} samples in {elapsed:.2} s on {} threads: {:.3} M simulated steps/s; wrote {}",
        pool.current_num_threads(),
        (ran * steps_per_sample) as f64 / elapsed.max(1e-9) / 1e6,
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn cmd_sweep_merge(a: &SweepMergeArgs) -> Result<()> {
    use cobot_track::sweep::{from_csv, SweepConfig};
    let mut first: Option<(SweepMeta, SweepConfig)> = None;
    let mut rows = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    for d in &a.shards {
        let meta_path = d.join("shard.json");
        let text = std::fs::read_to_string(&meta_path)
            .with_context(|| format!("reading {}", meta_path.display()))?;
        let meta: SweepMeta = serde_json::from_str(&text)
            .with_context(|| format!("{} is not a sweep shard record", meta_path.display()))?;
        let sw_path = d.join("sweep.toml");
        let sw_text = std::fs::read_to_string(&sw_path)
            .with_context(|| format!("reading {}", sw_path.display()))?;
        let sw: SweepConfig = toml::from_str(&sw_text)
            .with_context(|| format!("{} is not a sweep table", sw_path.display()))?;
        if let Some((m0, _)) = &first {
            if m0.fingerprint != meta.fingerprint
                || m0.samples != meta.samples
                || m0.shard.count != meta.shard.count
            {
                bail!(
                    "{} belongs to another sweep than {}",
                    d.display(),
                    a.shards[0].display()
                );
            }
        }
        if !seen.insert(meta.shard.index) {
            bail!(
                "shard {}/{} given twice",
                meta.shard.index,
                meta.shard.count
            );
        }
        let csv_path = d.join("samples.csv");
        let csv = std::fs::read_to_string(&csv_path)
            .with_context(|| format!("reading {}", csv_path.display()))?;
        rows.extend(
            from_csv(&csv, meta.parameters, meta.joints)
                .with_context(|| format!("reading {}", csv_path.display()))?,
        );
        if first.is_none() {
            first = Some((meta, sw));
        }
    }
    let (meta, sw) = first.context("no shard given")?;
    if seen.len() != meta.shard.count {
        let missing: Vec<String> = (0..meta.shard.count)
            .filter(|i| !seen.contains(i))
            .map(|i| format!("{i}/{}", meta.shard.count))
            .collect();
        bail!("shards missing: {}", missing.join(", "));
    }
    rows.sort_by_key(|r| r.sample);
    let staging = Staging::new(&a.out, a.force)?;
    let merged = SweepMeta {
        shard: cobot_track::sweep::Shard { index: 0, count: 1 },
        ..meta
    };
    write_sweep(&staging, &merged, &sw, &rows)?;
    let out = staging.commit()?;
    print_sweep_summary(&rows);
    println!("merged {} shards into {}", seen.len(), out.display());
    Ok(())
}

/// Writes `text` to `path` through a temporary file in the same folder.
fn write_atomic(path: &Path, text: &str) -> Result<()> {
    Ok(cobot_track::output::write_atomic(path, text.as_bytes())?)
}

fn cmd_check(a: &CheckArgs) -> Result<ExitCode> {
    use cobot_track::check::{compare, junit, table, Tolerances};
    let tol = Tolerances::load(&a.baseline)?;
    let mut rows = Vec::new();
    let mut docs = Vec::new();
    let mut names = std::collections::BTreeSet::new();
    for path in &a.scenarios {
        let mut sc = load_scenario(path)?;
        let name = sc.config.name.clone();
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
            || name.starts_with('.')
        {
            bail!("{}: scenario name '{name}' cannot name a golden file (use letters, digits, '_', '-', '.')", path.display());
        }
        if !names.insert(name.clone()) {
            bail!("two scenarios are named '{name}'; their golden files would collide");
        }
        let runs = sc.run_all().context("running the scenario")?;
        let doc = metrics_document(&sc, &runs);
        let golden = a.baseline.join(format!("{}.json", sc.config.name));
        if a.update {
            docs.push((golden, serde_json::to_string_pretty(&doc)? + "\n"));
            continue;
        }
        let text = std::fs::read_to_string(&golden).with_context(|| {
            format!(
                "reading golden file {} (create it with --update)",
                golden.display()
            )
        })?;
        let g: serde_json::Value = serde_json::from_str(&text)
            .with_context(|| format!("{} is not valid JSON", golden.display()))?;
        rows.extend(compare(&sc.config.name, &g, &doc, &tol));
    }
    if a.update {
        std::fs::create_dir_all(&a.baseline)
            .with_context(|| format!("creating {}", a.baseline.display()))?;
        for (p, text) in &docs {
            write_atomic(p, text)?;
            println!("updated {}", p.display());
        }
        return Ok(ExitCode::SUCCESS);
    }
    print!("{}", table(&rows));
    if let Some(j) = &a.junit {
        write_atomic(j, &junit(&rows))?;
    }
    let failed: Vec<String> = rows
        .iter()
        .filter(|r| !r.passed)
        .map(|r| format!("{}/{}/{}", r.scenario, r.controller, r.metric))
        .collect();
    if failed.is_empty() {
        println!("check passed");
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!(
            "error: {} values outside tolerance: {}",
            failed.len(),
            failed.join(", ")
        );
        Ok(ExitCode::FAILURE)
    }
}

/// Best of `repeat` timings of `f`, in seconds.
fn best_of(repeat: usize, mut f: impl FnMut() -> Result<f64>) -> Result<f64> {
    let mut best = f64::INFINITY;
    for _ in 0..repeat.max(1) {
        best = best.min(f()?);
    }
    Ok(best)
}

fn cmd_bench(a: &BenchArgs) -> Result<()> {
    use cobot_track::run::{simulate, RunLog};
    let sine = a.scenarios.join("paper_sine.toml");
    let mut sc = load_scenario(&sine)?;
    let steps = cobot_track::run::step_count(sc.options.duration, sc.plant.control_period())
        * sc.plant.substeps();
    let mut out = serde_json::json!({
        "plant": sc.plant.path().display().to_string(),
        "integrator": sc.config.plant.integrator.map_or("?", |i| i.name()),
        "timestep_s": sc.plant.timestep(),
        "steps_per_run": steps,
    });
    let say = |line: String| {
        if !a.json {
            println!("{line}");
        }
    };
    say(format!(
        "plant {} ({}, timestep {} s), {} physics steps per run",
        sc.plant.path().display(),
        sc.config.plant.integrator.map_or("?", |i| i.name()),
        sc.plant.timestep(),
        steps
    ));
    let bare = best_of(a.repeat, || {
        Ok(sc.plant.time_bare_steps(steps)?.as_secs_f64())
    })? / steps as f64;
    say(format!(
        "bare mj_step:                     {:>8.3} us/step",
        bare * 1e6
    ));
    out["bare_us_per_step"] = serde_json::json!(bare * 1e6);
    let pdr = sc
        .controllers
        .iter()
        .position(|(n, _)| n == "PDR")
        .context("paper_sine.toml has no controller named PDR")?;
    let closed = best_of(a.repeat, || {
        let (_, ctrl) = &mut sc.controllers[pdr];
        let mut log = RunLog::with_capacity(sc.plant.dof(), steps / sc.plant.substeps());
        let t0 = std::time::Instant::now();
        simulate(
            &mut sc.plant,
            ctrl.as_mut(),
            sc.reference.as_ref(),
            &sc.options,
            &mut log,
        )?;
        Ok(t0.elapsed().as_secs_f64())
    })? / steps as f64;
    say(format!(
        "closed loop, PDR + full log:      {:>8.3} us/step",
        closed * 1e6
    ));
    say(format!(
        "closed loop / bare:               {:>8.3}",
        closed / bare
    ));
    out["closed_loop_us_per_step"] = serde_json::json!(closed * 1e6);
    out["closed_over_bare"] = serde_json::json!(closed / bare);

    let mut learner = Learner::new(load_scenario(&a.scenarios.join("paper_learn.toml"))?)?;
    let iters = 25;
    let per_iter = cobot_track::run::step_count(
        learner.scenario().options.duration,
        learner.scenario().plant.control_period(),
    ) * learner.scenario().plant.substeps();
    let t0 = std::time::Instant::now();
    for _ in 0..iters {
        learner.step()?;
    }
    let rate = (iters * per_iter) as f64 / t0.elapsed().as_secs_f64();
    say(format!(
        "ES learning:                      {:>8.3} M simulated steps/s",
        rate / 1e6
    ));
    out["learning_msteps_per_s"] = serde_json::json!(rate / 1e6);
    if !a.no_reproduce {
        let exe = std::env::current_exe()?;
        let tmp = std::env::temp_dir().join(format!("cobot-track-bench-{}", std::process::id()));
        let wall = best_of(a.repeat.min(2), || {
            let t0 = std::time::Instant::now();
            let st = std::process::Command::new(&exe)
                .args(["reproduce", "--no-video", "--force", "--out"])
                .arg(&tmp)
                .arg("--scenarios")
                .arg(&a.scenarios)
                .stdout(std::process::Stdio::null())
                .status()?;
            if !st.success() {
                bail!("the reproduction failed");
            }
            Ok(t0.elapsed().as_secs_f64())
        });
        let _ = std::fs::remove_dir_all(&tmp);
        let wall = wall?;
        say(format!("whole reproduction (wall):        {:>8.3} s", wall));
        out["reproduce_wall_s"] = serde_json::json!(wall);
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    }
    Ok(())
}

fn cmd_inventory(a: &InventoryArgs) -> Result<()> {
    let sc = load_scenario(&a.scenario)?;
    let inv = inventory(&sc.chain, &sc.plant);
    print!("{inv}");
    if let Some(out) = &a.out {
        write_atomic(out, &(serde_json::to_string_pretty(&inv)? + "\n"))?;
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) if !e.use_stderr() => e.exit(), // --help, --version
        Err(e) => {
            // One line, like every other error of the tool.
            let text = e.to_string();
            let para: Vec<&str> = text
                .lines()
                .take_while(|l| !l.trim().is_empty())
                .map(str::trim)
                .collect();
            let first = para.join(" ");
            eprintln!(
                "error: {} (see cobot-track --help)",
                first.trim_start_matches("error: ")
            );
            return ExitCode::from(2);
        }
    };
    let res = match &cli.command {
        Command::Model(a) => cmd_model(a).map(|()| ExitCode::SUCCESS),
        Command::Run(a) => cmd_run(a),
        Command::Learn(a) => cmd_learn(a),
        Command::Reproduce(a) => cmd_reproduce(a),
        Command::Bench(a) => cmd_bench(a).map(|()| ExitCode::SUCCESS),
        Command::Check(a) => cmd_check(a),
        Command::Render(a) => cmd_render(a).map(|()| ExitCode::SUCCESS),
        Command::Sweep(a) => cmd_sweep(a),
        Command::SweepMerge(a) => cmd_sweep_merge(a).map(|()| ExitCode::SUCCESS),
        Command::Inventory(a) => cmd_inventory(a).map(|()| ExitCode::SUCCESS),
    };
    match res {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
