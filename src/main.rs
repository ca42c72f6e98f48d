//! The `cobot-track` command line.

//!
//! Parses arguments, calls the library's [`cobot_track::pipeline`], prints, and maps the
//! outcome to an exit code: 0 success, 1 an error or a diverged run or a failed check, 2 bad
//! arguments, 130 interrupted (a checkpoint was written).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

use cobot_track::config::sweep::Shard;
use cobot_track::pipeline::{self, Outcome};
use cobot_track::util::fsguard;

#[derive(Parser)]
#[command(
    name = "cobot-track",
    version,
    about = "Test robot-arm trajectory-tracking controllers against MuJoCo"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Folder to search for ROS packages named by `package://` mesh URIs in URDF files
    /// (repeatable; searched before ROS_PACKAGE_PATH). Meshes that cannot be found are dropped
    /// with a notice: the dynamics come from the links' inertials.
    #[arg(long, global = true, value_name = "DIR")]
    package_path: Vec<std::path::PathBuf>,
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
    /// Check the robust bound along every PDR run (paper Eq. 19) and compare the predicted
    /// ultimate bound with the measured error over a kappa sweep (paper Eqs. 42-47).
    Bound(BoundArgs),
    /// Studies: with no subcommand, every study of the reproduction into --out (held-out
    /// plants and references, baselines, sensitivity, margins, declared-uncertainty bound);
    /// `tuners` (every gain tuner on three arms), `margins` (sampled-data margins alone),
    /// `heldout-plant` (a held-out row as a scenario), `functions`.
    Study(StudyArgs),
    /// Run one measured piece of work for scripts/bench-instructions.sh, which counts its
    /// instructions with callgrind (a closed loop and its bare replay, model torques, a
    /// learning iteration); prints the step and call counts as JSON.
    #[command(hide = true)]
    Instructions(InstructionsArgs),
}

#[derive(clap::Args)]
struct InstructionsArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Run this controller's closed loop once, then replay its forces through bare mj_step.
    #[arg(long)]
    controller: Option<String>,
    /// Evaluate the nominal model torque this many times.
    #[arg(long, default_value_t = 0)]
    model_torque_calls: usize,
    /// Run the first iteration of this learning scenario.
    #[arg(long)]
    learning: Option<PathBuf>,
}

#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
struct StudyArgs {
    #[command(subcommand)]
    what: Option<StudyCommand>,
    #[command(flatten)]
    all: StudyAllArgs,
}

/// `cobot-track study --out DIR`: every study of the reproduction in one folder.
#[derive(clap::Args)]
struct StudyAllArgs {
    /// Output folder: the reproduction's files plus heldout/, baselines/, references/,
    /// sensitivity.json, margins/ and uncertainty/.
    #[arg(long, default_value = "out/study")]
    out: PathBuf,
    #[command(flatten)]
    paper: PaperArgs,
}

/// What `reproduce` and `study` read and how they write.
#[derive(clap::Args)]
struct PaperArgs {
    /// Folder holding the paper scenarios (paper_learn, _step, _sine) and, for `study`, the
    /// held-out sets and references.
    #[arg(long, default_value = "scenarios")]
    scenarios: PathBuf,
    /// Replace a non-empty output folder.
    #[arg(long)]
    force: bool,
    /// Continue an interrupted learning phase from DIR.checkpoint.json.
    #[arg(long)]
    resume: bool,
}

#[derive(Subcommand)]
enum StudyCommand {
    /// Which tuner? es, spsa, cmaes and bo on three arms: tuners.json, tuners.md and a figure.
    Tuners(TunersArgs),
    /// CMA-ES or Bayesian optimisation on sphere or Rosenbrock (for the PyPI checks); prints JSON.
    Functions(FunctionsArgs),
    /// One row of a reproduction's heldout/*.csv as a stand-alone scenario to rerun.
    HeldoutPlant(HeldoutPlantArgs),
    /// Sampled-data margins: the largest control period and delay at which each paper
    /// controller stays stable and within spec: margins/margins.json, .md and .png.
    Margins(MarginsArgs),
    /// The derived bound on plants inside and outside the scenario's declared uncertainty
    /// (paper Eq. 19 and the ultimate bound): uncertainty/uncertainty.json and .md.
    Uncertainty(UncertaintyArgs),
}

#[derive(clap::Args)]
struct UncertaintyArgs {
    /// Scenario file with a `pdr` controller and an [uncertainty] table (or a [sweep]).
    scenario: PathBuf,
    /// Output folder (the study writes its uncertainty/ folder in it).
    #[arg(long)]
    out: PathBuf,
    /// Plants per set (in range, out of range), 1 to 10000.
    #[arg(long, default_value_t = pipeline::uncertainty::DEFAULT_PLANTS)]
    plants: usize,
    /// Worker threads (default: one per core); the results are the same at any count.
    #[arg(long)]
    threads: Option<usize>,
    /// Replace a non-empty output folder.
    #[arg(long)]
    force: bool,
}

#[derive(clap::Args)]
struct HeldoutPlantArgs {
    /// The held-out set's file: scenarios/paper_sweep.toml (in distribution) or
    /// scenarios/paper_heldout_ood.toml (out of distribution).
    set: PathBuf,
    /// The row's `index` column.
    index: usize,
    /// The scenario to put the plant in (e.g. scenarios/paper_step.toml).
    #[arg(long)]
    on: PathBuf,
    /// The scenario file to write (must not exist).
    #[arg(long)]
    out: PathBuf,
}

#[derive(clap::Args)]
struct MarginsArgs {
    /// Output folder (the study writes its margins/ folder in it).
    #[arg(long, default_value = "out/study")]
    out: PathBuf,
    /// Folder holding paper_step.toml and paper_sine.toml.
    #[arg(long, default_value = "scenarios")]
    scenarios: PathBuf,
    /// Three periods and three delays instead of 13 each.
    #[arg(long)]
    quick: bool,
    /// Worker threads (default: one per core); the results are the same at any count.
    #[arg(long)]
    threads: Option<usize>,
    /// Replace a non-empty output folder.
    #[arg(long)]
    force: bool,
}

#[derive(clap::Args)]
struct TunersArgs {
    /// Output folder.
    #[arg(long, default_value = "out/tuners")]
    out: PathBuf,
    /// Folder holding paper_learn.toml, paper_sweep.toml, cobot_learn.toml and arm7_learn.toml.
    #[arg(long, default_value = "scenarios")]
    scenarios: PathBuf,
    /// 1 seed, a budget of 20 episodes and 5 held-out plants (every scheme and arm).
    #[arg(long)]
    quick: bool,
    /// Seeds per scheme (default 10; extremum seeking is deterministic and runs once).
    #[arg(long)]
    seeds: Option<u64>,
    /// Episodes per run (default 300).
    #[arg(long)]
    budget: Option<u64>,
    /// Held-out plants (default 50).
    #[arg(long)]
    held_out: Option<u64>,
    /// Schemes, comma-separated (default es,spsa,cmaes,bo).
    #[arg(long, value_delimiter = ',')]
    schemes: Vec<String>,
    /// Arms, comma-separated (default paper-2link,ur5e-class,arm7).
    #[arg(long, value_delimiter = ',')]
    arms: Vec<String>,
    /// Worker threads (default: one per core); the results are the same at any count.
    #[arg(long)]
    threads: Option<usize>,
    /// Render the table and figure from these tuners.json files instead of running
    /// (a later file's row replaces an earlier one of the same arm and scheme).
    #[arg(long = "from", num_args = 1..)]
    from: Vec<PathBuf>,
    /// Replace a non-empty output folder.
    #[arg(long)]
    force: bool,
}

#[derive(clap::Args)]
struct FunctionsArgs {
    /// cmaes or bo.
    #[arg(long)]
    scheme: String,
    /// sphere or rosenbrock.
    #[arg(long)]
    function: String,
    #[arg(long)]
    dim: usize,
    #[arg(long, default_value_t = 10)]
    seeds: u64,
    /// Most evaluations per seed.
    #[arg(long)]
    budget: usize,
    /// A seed's run stops once the best value reaches it.
    #[arg(long, default_value_t = 1e-8)]
    target: f64,
    /// Start, every coordinate.
    #[arg(long, default_value_t = 3.0, allow_hyphen_values = true)]
    x0: f64,
    #[arg(long, default_value_t = -5.0, allow_hyphen_values = true)]
    lower: f64,
    #[arg(long, default_value_t = 5.0, allow_hyphen_values = true)]
    upper: f64,
    /// CMA-ES's initial step size.
    #[arg(long, default_value_t = 2.0)]
    sigma0: f64,
    /// CMA-ES's population (default 4 + floor(3 ln n)).
    #[arg(long)]
    population: Option<usize>,
    /// Bayesian optimisation's random initial points.
    #[arg(long, default_value_t = 10)]
    initial: usize,
}

#[derive(clap::Args)]
struct BoundArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Kappa values of the sweep, comma-separated (default 0.5,2,8,32,128).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    kappa: Vec<f64>,
    /// Replace a non-empty output folder.
    #[arg(long)]
    force: bool,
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
    /// Worker threads scoring the learning plants (default: one per core); the results
    /// are the same at any count.
    #[arg(long)]
    threads: Option<usize>,
    /// A Pareto study: learn once per price of effort rho (comma-separated), writing
    /// pareto.csv and figures/pareto.png beside each rho's learning.
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    pareto: Option<Vec<f64>>,
}

#[derive(clap::Args)]
struct ReproduceArgs {
    /// Output folder.
    #[arg(long, default_value = "out/paper")]
    out: PathBuf,
    #[command(flatten)]
    paper: PaperArgs,
    /// Skip the rendering of the PDRF sine run.
    #[arg(long)]
    no_video: bool,
    /// Removed: the main job no longer runs the studies (see `cobot-track study`).
    #[arg(long, hide = true)]
    quick: bool,
}

#[derive(clap::Args)]
struct BenchArgs {
    /// Folder holding the paper scenarios.
    #[arg(long, default_value = "scenarios")]
    scenarios: PathBuf,
    /// Repetitions of each timing (the best is reported).
    #[arg(long, default_value_t = 3)]
    repeat: usize,
    /// Bench this scenario's arm instead of the paper scenarios: bare mj_step, the closed
    /// loop of each controller with the full log, their ratio, the model torque per call.
    #[arg(long)]
    scenario: Option<PathBuf>,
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
    /// For resubmitted jobs: keep OUT when it holds this shard of this very sweep (exit 0),
    /// recompute it, saying so, when the sweep changed since (a stale checkpoint included).
    #[arg(long)]
    keep_current: bool,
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
    /// Replace an existing --junit file, or an existing file at a golden file's path, that
    /// the tool did not write.
    #[arg(long)]
    force: bool,
}

#[derive(clap::Args)]
struct InventoryArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Also write the inventory as JSON to this file.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace an existing --out file.
    #[arg(long)]
    force: bool,
}

#[derive(clap::Args)]
struct ModelArgs {
    /// The nominal model: an MJCF (.xml) or a URDF (.urdf). `--urdf` is the old name.
    #[arg(long, visible_alias = "urdf")]
    nominal: PathBuf,
    /// Joint angles, comma separated [rad or m].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    q: Vec<f64>,
    /// Joint velocities, comma separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    qd: Vec<f64>,
    /// Also evaluate MuJoCo's M and qfrc_bias on the same model.
    #[arg(long)]
    mujoco: bool,
    /// Model file for the MuJoCo side (MJCF or URDF; default: the nominal file itself).
    /// Implies --mujoco. `--mjcf` is the old name.
    #[arg(long, visible_alias = "mjcf")]
    plant: Option<PathBuf>,
    /// Rotor inertia per joint of the nominal H's diagonal (replacing an MJCF's), comma
    /// separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    armature: Vec<f64>,
    /// The controlled joints of the MuJoCo file, comma separated (as `[arm] joints`).
    #[arg(long, value_delimiter = ',')]
    joints: Vec<String>,
    /// Nominal joint = MuJoCo joint pairs, comma separated (as `[arm] joint_map`).
    #[arg(long, value_delimiter = ',')]
    joint_map: Vec<String>,
    /// With --a: also print the one-pass model torque H a + C v + G + D qd (v: comma separated).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    v: Vec<f64>,
    /// The acceleration of the model torque, comma separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    a: Vec<f64>,
    /// Evaluate many states at once: a JSON array of {"q", "qd", "v"?, "a"?}; prints a JSON
    /// array (without the MuJoCo side).
    #[arg(long, conflicts_with_all = ["q", "qd", "v", "a", "mujoco", "plant"])]
    states: Option<PathBuf>,
}

fn cmd_model(a: &ModelArgs) -> Result<Outcome> {
    use pipeline::model::{model, model_states, State};
    if let Some(file) = &a.states {
        let arm = pipeline::model::arm_flags(&a.joints, &a.joint_map)?;
        let out = model_states(&a.nominal, &a.armature, file, &arm)?;
        cobot_track::outln!("{}", serde_json::to_string(&out)?);
        return Ok(Outcome::Done);
    }
    let mujoco = a
        .plant
        .as_deref()
        .or(a.mujoco.then_some(a.nominal.as_path()));
    let state = State {
        q: a.q.clone(),
        qd: a.qd.clone(),
        v: (!a.v.is_empty()).then(|| a.v.clone()),
        a: (!a.a.is_empty()).then(|| a.a.clone()),
    };
    let arm = pipeline::model::arm_flags(&a.joints, &a.joint_map)?;
    let out = model(&a.nominal, &a.armature, &state, mujoco, &arm)?;
    cobot_track::outln!("{}", serde_json::to_string_pretty(&out)?);
    Ok(Outcome::Done)
}

fn reproduce_options(
    p: &PaperArgs,
    video: bool,
    studies: bool,
) -> pipeline::reproduce::ReproduceOptions {
    pipeline::reproduce::ReproduceOptions {
        scenarios: p.scenarios.clone(),
        force: p.force,
        resume: p.resume,
        video,
        studies,
    }
}

fn cmd_study(a: &StudyArgs) -> Result<Outcome> {
    use cobot_track::config::learning::LearnScheme;
    let Some(what) = &a.what else {
        let opts = reproduce_options(&a.all.paper, false, true);
        return Ok(pipeline::reproduce::reproduce(&a.all.out, &opts)?);
    };
    match what {
        StudyCommand::Tuners(t) => {
            if !t.from.is_empty() {
                return Ok(pipeline::study::render_from(&t.from, &t.out, t.force)?);
            }
            let mut o = pipeline::study::StudyOptions::new(t.quick);
            o.scenarios = t.scenarios.clone();
            o.seeds = t.seeds.unwrap_or(o.seeds);
            o.budget = t.budget.unwrap_or(o.budget);
            o.held_out = t.held_out.unwrap_or(o.held_out);
            if !t.schemes.is_empty() {
                o.schemes = t
                    .schemes
                    .iter()
                    .map(|s| LearnScheme::parse(s).map_err(|e| anyhow::anyhow!("--schemes: {e}")))
                    .collect::<Result<_>>()?;
            }
            o.arms = t.arms.clone();
            o.threads = t.threads;
            o.force = t.force;
            Ok(pipeline::study::study_tuners(&t.out, &o)?)
        }
        StudyCommand::HeldoutPlant(h) => Ok(pipeline::heldout::write_held_out_plant(
            &h.set, h.index, &h.on, &h.out,
        )?),
        StudyCommand::Margins(m) => Ok(pipeline::margins::study_margins(
            &m.out,
            &pipeline::margins::MarginsOptions {
                scenarios: m.scenarios.clone(),
                quick: m.quick,
                threads: m.threads,
                force: m.force,
            },
        )?),
        StudyCommand::Uncertainty(u) => Ok(pipeline::uncertainty::study_uncertainty(
            &u.scenario,
            &u.out,
            u.plants,
            u.threads,
            u.force,
        )?),
        StudyCommand::Functions(f) => {
            use cobot_track::tune::functions::{run_function, FunctionRun, TestFunction};
            let r = run_function(&FunctionRun {
                scheme: LearnScheme::parse(&f.scheme)
                    .map_err(|e| anyhow::anyhow!("--scheme: {e}"))?,
                function: TestFunction::parse(&f.function)
                    .map_err(|e| anyhow::anyhow!("--function: {e}"))?,
                dim: f.dim,
                x0: f.x0,
                lower: f.lower,
                upper: f.upper,
                sigma0: f.sigma0,
                population: f.population,
                initial: f.initial,
                budget: f.budget,
                target: f.target,
                seeds: f.seeds,
            })?;
            cobot_track::outln!("{}", serde_json::to_string(&r)?);
            Ok(Outcome::Done)
        }
    }
}

fn cmd_bench(a: &BenchArgs) -> Result<Outcome> {
    fsguard::cap_count("--repeat", a.repeat as u64, fsguard::MAX_REPEAT)?;
    if let Some(file) = &a.scenario {
        let b = pipeline::bench::bench_scenario(file, a.repeat)?;
        if a.json {
            cobot_track::outln!("{}", serde_json::to_string_pretty(&b)?);
        } else {
            cobot_track::out!("{}", pipeline::bench::bench_scenario_table(&b));
        }
        return Ok(Outcome::Done);
    }
    let opts = pipeline::bench::BenchOptions {
        repeat: a.repeat,
        reproduce: !a.no_reproduce,
    };
    let b = pipeline::bench::bench(&a.scenarios, &opts)?;
    if a.json {
        cobot_track::outln!("{}", serde_json::to_string_pretty(&b)?);
    } else {
        cobot_track::out!("{}", pipeline::bench::bench_table(&b));
    }
    Ok(Outcome::Done)
}

fn cmd_render(a: &RenderArgs) -> Result<Outcome> {
    let opts = pipeline::render::render_options(a.fps, a.width, a.height)?;
    let (dir, summary) =
        pipeline::render::render(&a.scenario, &a.controller, &a.out, a.force, &opts)?;
    cobot_track::outln!(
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
    Ok(Outcome::Done)
}

fn cmd_sweep(a: &SweepArgs) -> Result<Outcome> {
    let shard = match &a.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard { index: 0, count: 1 },
    };
    let opts = pipeline::sweep::SweepOptions {
        samples: a.samples,
        threads: a.threads,
        shard,
        force: a.force,
        resume: a.resume,
        keep_current: a.keep_current,
    };
    Ok(pipeline::sweep::sweep(&a.scenario, &a.out, &opts)?)
}

fn dispatch(command: &Command) -> Result<Outcome> {
    Ok(match command {
        Command::Model(a) => cmd_model(a)?,
        Command::Run(a) => pipeline::run::run(&a.scenario, &a.out, a.force)?.1,
        Command::Bound(a) => {
            let kappas = if a.kappa.is_empty() {
                pipeline::bound::DEFAULT_KAPPAS.to_vec()
            } else {
                a.kappa.clone()
            };
            pipeline::bound::bound(&a.scenario, &a.out, a.force, &kappas)?.1
        }
        Command::Learn(a) => {
            let opts = pipeline::learn::LearnOptions {
                resume: a.resume,
                iterations: a.iterations,
            };
            match &a.pareto {
                Some(rhos) => {
                    pipeline::learn::pareto(&a.scenario, &a.out, a.force, &opts, rhos, a.threads)?
                }
                None => pipeline::learn::learn_on(&a.scenario, &a.out, a.force, &opts, a.threads)?,
            }
        }
        Command::Reproduce(a) => {
            if a.quick {
                anyhow::bail!(
                    "--quick: reproduce no longer runs the held-out plants or the sensitivity \
                     variants, so there is nothing to skip; they run with `cobot-track study --out DIR`"
                );
            }
            let opts = reproduce_options(&a.paper, !a.no_video, false);
            pipeline::reproduce::reproduce(&a.out, &opts)?
        }
        Command::Bench(a) => cmd_bench(a)?,
        Command::Study(a) => cmd_study(a)?,
        Command::Instructions(a) => {
            let opts = pipeline::instructions::InstructionOptions {
                controller: a.controller.clone(),
                model_torque_calls: a.model_torque_calls,
                learning: a.learning.clone(),
            };
            let out = pipeline::instructions::instructions(&a.scenario, &opts)?;
            cobot_track::outln!("{}", serde_json::to_string(&out)?);
            Outcome::Done
        }
        Command::Check(a) => {
            let opts = pipeline::check::CheckOptions {
                update: a.update,
                junit: a.junit.clone(),
                force: a.force,
            };
            pipeline::check::check(&a.scenarios, &a.baseline, &opts)?
        }
        Command::Render(a) => cmd_render(a)?,
        Command::Sweep(a) => cmd_sweep(a)?,
        Command::SweepMerge(a) => {
            pipeline::sweep::merge(&a.shards, &a.out, a.force)?;
            Outcome::Done
        }
        Command::Inventory(a) => {
            pipeline::run::inventory_of(&a.scenario, a.out.as_deref(), a.force)
                .context("writing the inventory")?;
            Outcome::Done
        }
    })
}

/// Most characters of an error line; longer ones are cut (the cut is marked).
const MAX_MESSAGE: usize = 400;

/// `text` with every quoted value ('...' or "...") longer than `max` characters clipped:
/// a 100 KB command-line value is not echoed whole.
fn clip_quoted(text: &str, max: usize) -> String {
    let mut out = String::new();
    let mut rest = text;
    while let Some(i) = rest.find(['\'', '"']) {
        let q = rest[i..].chars().next().unwrap_or('\'');
        out.push_str(&rest[..=i]);
        let after = &rest[i + 1..];
        match after.find(q) {
            Some(j) => {
                out.push_str(&fsguard::clip(&after[..j], max));
                out.push(q);
                rest = &after[j + 1..];
            }
            None => {
                out.push_str(&fsguard::clip(after, max));
                rest = "";
            }
        }
    }
    out.push_str(rest);
    out
}

/// One line for a clap error, like every other error of the tool.
fn usage_error(e: &clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::MissingSubcommand | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        cobot_track::errln!("error: a command is required (see cobot-track --help)");
        return ExitCode::from(2);
    }
    let text = e.to_string();
    let para: Vec<&str> = text
        .lines()
        .take_while(|l| !l.trim().is_empty())
        .map(str::trim)
        .collect();
    let first = clip_quoted(&para.join(" "), 60);
    cobot_track::errln!(
        "error: {} (see cobot-track --help)",
        fsguard::clip(first.trim_start_matches("error: "), MAX_MESSAGE)
    );
    ExitCode::from(2)
}

/// Prints one `error:` line, its length capped.
fn print_error(msg: &str) {
    let one_line = msg.lines().map(str::trim).collect::<Vec<_>>().join(" ");
    cobot_track::errln!("error: {}", fsguard::clip(&one_line, MAX_MESSAGE));
}

/// A panic (a bug: user input is refused with an error, never a panic) is reported as one
/// line, whatever `RUST_BACKTRACE` says: where and what, not a multi-line backtrace.
fn one_line_panics() {
    std::panic::set_hook(Box::new(|info| {
        let what = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic".into());
        let at = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        // "panicked", as the default hook says it, so that tests looking for panics find it.
        print_error(&format!(
            "internal error (a bug, please report it): panicked{at}: {what}"
        ));
    }));
}

/// `first, second, ... and N more`.
fn listed(names: &[String]) -> String {
    const SHOWN: usize = 10;
    let mut s = names
        .iter()
        .take(SHOWN)
        .map(|n| fsguard::clip(n, 80))
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > SHOWN {
        s.push_str(&format!(" and {} more", names.len() - SHOWN));
    }
    s
}

fn main() -> ExitCode {
    // Signals are answered from the start: during set-up and runs they remove the staging
    // and end the process; learning and sweep loops stop at a checkpoint.
    pipeline::install_interrupt_handler();
    one_line_panics();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) if !e.use_stderr() => e.exit(), // --help, --version
        Err(e) => return usage_error(&e),
    };
    #[cfg(feature = "mujoco")]
    {
        cobot_track::io::urdf_files::set_package_paths(cli.package_path.clone());
        cobot_track::io::urdf_files::set_notice_sink(|n| cobot_track::errln!("note: {n}"));
    }
    let Some(command) = &cli.command else {
        cobot_track::errln!("error: a command is required (see cobot-track --help)");
        return ExitCode::from(2);
    };
    match dispatch(command) {
        Ok(Outcome::Done) => ExitCode::SUCCESS,
        Ok(Outcome::Interrupted) => ExitCode::from(130),
        Ok(Outcome::Diverged(names)) => {
            print_error(&format!("diverged: {}", listed(&names)));
            ExitCode::FAILURE
        }
        Ok(Outcome::CheckFailed(failed)) => {
            print_error(&format!(
                "{} values outside tolerance or missing: {}",
                failed.len(),
                listed(&failed)
            ));
            ExitCode::FAILURE
        }
        Err(e) => {
            print_error(&format!("{e:#}"));
            ExitCode::FAILURE
        }
    }
}
