//! The command line's arguments (clap).

use std::path::PathBuf;

use clap::{Parser, Subcommand};

use cobot_track::pipeline;

#[derive(Parser)]
#[command(
    name = "cobot-track",
    version,
    about = "Test robot-arm trajectory-tracking controllers against MuJoCo"
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Option<Command>,
    /// Folder to search for ROS packages named by `package://` mesh URIs in URDF files
    /// (repeatable; searched before ROS_PACKAGE_PATH). Meshes that cannot be found are dropped
    /// with a notice: the dynamics come from the links' inertials.
    #[arg(long, global = true, value_name = "DIR")]
    pub(crate) package_path: Vec<std::path::PathBuf>,
}

#[derive(Subcommand)]
pub(crate) enum Command {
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
pub(crate) struct InstructionsArgs {
    /// Scenario file (TOML).
    pub(crate) scenario: PathBuf,
    /// Run this controller's closed loop once, then replay its forces through bare mj_step.
    #[arg(long)]
    pub(crate) controller: Option<String>,
    /// Evaluate the nominal model torque this many times.
    #[arg(long, default_value_t = 0)]
    pub(crate) model_torque_calls: usize,
    /// Run the first iteration of this learning scenario.
    #[arg(long)]
    pub(crate) learning: Option<PathBuf>,
}

#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub(crate) struct StudyArgs {
    #[command(subcommand)]
    pub(crate) what: Option<StudyCommand>,
    #[command(flatten)]
    pub(crate) all: StudyAllArgs,
}

/// `cobot-track study --out DIR`: every study of the reproduction in one folder.
#[derive(clap::Args)]
pub(crate) struct StudyAllArgs {
    /// Output folder: the reproduction's files plus heldout/, baselines/, references/,
    /// sensitivity.json, margins/ and uncertainty/.
    #[arg(long, default_value = "out/study")]
    pub(crate) out: PathBuf,
    #[command(flatten)]
    pub(crate) paper: PaperArgs,
}

/// What `reproduce` and `study` read and how they write.
#[derive(clap::Args)]
pub(crate) struct PaperArgs {
    /// Folder holding the paper scenarios (paper_learn, _step, _sine) and, for `study`, the
    /// held-out sets and references.
    #[arg(long, default_value = "scenarios")]
    pub(crate) scenarios: PathBuf,
    /// Replace a non-empty output folder.
    #[arg(long)]
    pub(crate) force: bool,
    /// Continue an interrupted learning phase from DIR.checkpoint.json.
    #[arg(long)]
    pub(crate) resume: bool,
}

#[derive(Subcommand)]
pub(crate) enum StudyCommand {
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
pub(crate) struct UncertaintyArgs {
    /// Scenario file with a `pdr` controller and an [uncertainty] table (or a [sweep]).
    pub(crate) scenario: PathBuf,
    /// Output folder (the study writes its uncertainty/ folder in it).
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Plants per set (in range, out of range), 1 to 10000.
    #[arg(long, default_value_t = pipeline::uncertainty::DEFAULT_PLANTS)]
    pub(crate) plants: usize,
    /// Worker threads (default: one per core); the results are the same at any count.
    #[arg(long)]
    pub(crate) threads: Option<usize>,
    /// Replace a non-empty output folder.
    #[arg(long)]
    pub(crate) force: bool,
}

#[derive(clap::Args)]
pub(crate) struct HeldoutPlantArgs {
    /// The held-out set's file: scenarios/paper_sweep.toml (in distribution) or
    /// scenarios/paper_heldout_ood.toml (out of distribution).
    pub(crate) set: PathBuf,
    /// The row's `index` column.
    pub(crate) index: usize,
    /// The scenario to put the plant in (e.g. scenarios/paper_step.toml).
    #[arg(long)]
    pub(crate) on: PathBuf,
    /// The scenario file to write (must not exist).
    #[arg(long)]
    pub(crate) out: PathBuf,
}

#[derive(clap::Args)]
pub(crate) struct MarginsArgs {
    /// Output folder (the study writes its margins/ folder in it).
    #[arg(long, default_value = "out/study")]
    pub(crate) out: PathBuf,
    /// Folder holding paper_step.toml and paper_sine.toml.
    #[arg(long, default_value = "scenarios")]
    pub(crate) scenarios: PathBuf,
    /// Three periods and three delays instead of 13 each.
    #[arg(long)]
    pub(crate) quick: bool,
    /// Worker threads (default: one per core); the results are the same at any count.
    #[arg(long)]
    pub(crate) threads: Option<usize>,
    /// Replace a non-empty output folder.
    #[arg(long)]
    pub(crate) force: bool,
}

#[derive(clap::Args)]
pub(crate) struct TunersArgs {
    /// Output folder.
    #[arg(long, default_value = "out/tuners")]
    pub(crate) out: PathBuf,
    /// Folder holding paper_learn.toml, paper_sweep.toml, cobot_learn.toml and arm7_learn.toml.
    #[arg(long, default_value = "scenarios")]
    pub(crate) scenarios: PathBuf,
    /// 1 seed, a budget of 20 episodes and 5 held-out plants (every scheme and arm).
    #[arg(long)]
    pub(crate) quick: bool,
    /// Seeds per scheme (default 10; extremum seeking is deterministic and runs once).
    #[arg(long)]
    pub(crate) seeds: Option<u64>,
    /// Episodes per run (default 300).
    #[arg(long)]
    pub(crate) budget: Option<u64>,
    /// Held-out plants (default 50).
    #[arg(long)]
    pub(crate) held_out: Option<u64>,
    /// Schemes, comma-separated (default es,spsa,cmaes,bo).
    #[arg(long, value_delimiter = ',')]
    pub(crate) schemes: Vec<String>,
    /// Arms, comma-separated (default paper-2link,ur5e-class,arm7).
    #[arg(long, value_delimiter = ',')]
    pub(crate) arms: Vec<String>,
    /// Worker threads (default: one per core); the results are the same at any count.
    #[arg(long)]
    pub(crate) threads: Option<usize>,
    /// Render the table and figure from these tuners.json files instead of running
    /// (a later file's row replaces an earlier one of the same arm and scheme).
    #[arg(long = "from", num_args = 1..)]
    pub(crate) from: Vec<PathBuf>,
    /// Replace a non-empty output folder.
    #[arg(long)]
    pub(crate) force: bool,
}

#[derive(clap::Args)]
pub(crate) struct FunctionsArgs {
    /// cmaes or bo.
    #[arg(long)]
    pub(crate) scheme: String,
    /// sphere or rosenbrock.
    #[arg(long)]
    pub(crate) function: String,
    #[arg(long)]
    pub(crate) dim: usize,
    #[arg(long, default_value_t = 10)]
    pub(crate) seeds: u64,
    /// Most evaluations per seed.
    #[arg(long)]
    pub(crate) budget: usize,
    /// A seed's run stops once the best value reaches it.
    #[arg(long, default_value_t = 1e-8)]
    pub(crate) target: f64,
    /// Start, every coordinate.
    #[arg(long, default_value_t = 3.0, allow_hyphen_values = true)]
    pub(crate) x0: f64,
    #[arg(long, default_value_t = -5.0, allow_hyphen_values = true)]
    pub(crate) lower: f64,
    #[arg(long, default_value_t = 5.0, allow_hyphen_values = true)]
    pub(crate) upper: f64,
    /// CMA-ES's initial step size.
    #[arg(long, default_value_t = 2.0)]
    pub(crate) sigma0: f64,
    /// CMA-ES's population (default 4 + floor(3 ln n)).
    #[arg(long)]
    pub(crate) population: Option<usize>,
    /// Bayesian optimisation's random initial points.
    #[arg(long, default_value_t = 10)]
    pub(crate) initial: usize,
}

#[derive(clap::Args)]
pub(crate) struct BoundArgs {
    /// Scenario file (TOML).
    pub(crate) scenario: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Kappa values of the sweep, comma-separated (default 0.5,2,8,32,128).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub(crate) kappa: Vec<f64>,
    /// Replace a non-empty output folder.
    #[arg(long)]
    pub(crate) force: bool,
}

#[derive(clap::Args)]
pub(crate) struct RunArgs {
    /// Scenario file (TOML).
    pub(crate) scenario: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Replace a non-empty output folder.
    #[arg(long)]
    pub(crate) force: bool,
}

#[derive(clap::Args)]
pub(crate) struct LearnArgs {
    /// Scenario file with a [learning] table.
    pub(crate) scenario: PathBuf,
    /// Output folder (learning.csv, gains.toml); the checkpoint is kept beside it as
    /// DIR.checkpoint.json.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Continue from DIR.checkpoint.json.
    #[arg(long)]
    pub(crate) resume: bool,
    /// Replace a non-empty output folder (and ignore an old checkpoint).
    #[arg(long)]
    pub(crate) force: bool,
    /// Override learning.iterations.
    #[arg(long)]
    pub(crate) iterations: Option<u64>,
    /// Worker threads scoring the learning plants (default: one per core); the results
    /// are the same at any count.
    #[arg(long)]
    pub(crate) threads: Option<usize>,
    /// A Pareto study: learn once per price of effort rho (comma-separated), writing
    /// pareto.csv and figures/pareto.png beside each rho's learning.
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    pub(crate) pareto: Option<Vec<f64>>,
}

#[derive(clap::Args)]
pub(crate) struct ReproduceArgs {
    /// Output folder.
    #[arg(long, default_value = "out/paper")]
    pub(crate) out: PathBuf,
    #[command(flatten)]
    pub(crate) paper: PaperArgs,
    /// Skip the rendering of the PDRF sine run.
    #[arg(long)]
    pub(crate) no_video: bool,
    /// Removed: the main job no longer runs the studies (see `cobot-track study`).
    #[arg(long, hide = true)]
    pub(crate) quick: bool,
}

#[derive(clap::Args)]
pub(crate) struct BenchArgs {
    /// Folder holding the paper scenarios.
    #[arg(long, default_value = "scenarios")]
    pub(crate) scenarios: PathBuf,
    /// Repetitions of each timing (the best is reported).
    #[arg(long, default_value_t = 3)]
    pub(crate) repeat: usize,
    /// Bench this scenario's arm instead of the paper scenarios: bare mj_step, the closed
    /// loop of each controller with the full log, their ratio, the model torque per call.
    #[arg(long)]
    pub(crate) scenario: Option<PathBuf>,
    /// Skip the whole-reproduction timing.
    #[arg(long)]
    pub(crate) no_reproduce: bool,
    /// Print the figures as one JSON object instead of a table.
    #[arg(long)]
    pub(crate) json: bool,
}

#[derive(clap::Args)]
pub(crate) struct RenderArgs {
    /// Scenario file.
    pub(crate) scenario: PathBuf,
    /// Name of the controller whose run is rendered.
    #[arg(long)]
    pub(crate) controller: String,
    /// Output folder.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Frames per second of simulated time.
    #[arg(long, default_value_t = 25.0)]
    pub(crate) fps: f64,
    #[arg(long, default_value_t = 640)]
    pub(crate) width: u32,
    #[arg(long, default_value_t = 480)]
    pub(crate) height: u32,
    /// Replace a non-empty output folder.
    #[arg(long)]
    pub(crate) force: bool,
}

#[derive(clap::Args)]
pub(crate) struct SweepArgs {
    /// Scenario file with a [sweep] table.
    pub(crate) scenario: PathBuf,
    /// Number of sampled plants (over all shards).
    #[arg(long)]
    pub(crate) samples: usize,
    /// Output folder.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub(crate) threads: Option<usize>,
    /// Run only shard I of K (samples with index % K == I), e.g. from a Slurm array task.
    #[arg(long)]
    pub(crate) shard: Option<String>,
    /// Replace a non-empty output folder (and ignore an old checkpoint).
    #[arg(long)]
    pub(crate) force: bool,
    /// Continue from DIR.checkpoint.json.
    #[arg(long)]
    pub(crate) resume: bool,
    /// For resubmitted jobs: keep OUT when it holds this shard of this very sweep (exit 0),
    /// recompute it, saying so, when the sweep changed since (a stale checkpoint included).
    #[arg(long)]
    pub(crate) keep_current: bool,
}

#[derive(clap::Args)]
pub(crate) struct SweepMergeArgs {
    /// Output folders of the shards.
    #[arg(required = true)]
    pub(crate) shards: Vec<PathBuf>,
    /// Output folder of the merged result.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Replace a non-empty output folder.
    #[arg(long)]
    pub(crate) force: bool,
}

#[derive(clap::Args)]
pub(crate) struct CheckArgs {
    /// Scenario files to run and compare.
    #[arg(required = true)]
    pub(crate) scenarios: Vec<PathBuf>,
    /// Folder of golden files (<scenario name>.json, optional tolerances.toml).
    #[arg(long)]
    pub(crate) baseline: PathBuf,
    /// Write the current metrics as the new golden files instead of comparing.
    #[arg(long)]
    pub(crate) update: bool,
    /// Also write the comparison as JUnit XML.
    #[arg(long)]
    pub(crate) junit: Option<PathBuf>,
    /// Replace an existing --junit file, or an existing file at a golden file's path, that
    /// the tool did not write.
    #[arg(long)]
    pub(crate) force: bool,
}

#[derive(clap::Args)]
pub(crate) struct InventoryArgs {
    /// Scenario file (TOML).
    pub(crate) scenario: PathBuf,
    /// Also write the inventory as JSON to this file.
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Replace an existing --out file.
    #[arg(long)]
    pub(crate) force: bool,
}

#[derive(clap::Args)]
pub(crate) struct ModelArgs {
    /// The nominal model: an MJCF (.xml) or a URDF (.urdf). `--urdf` is the old name.
    #[arg(long, visible_alias = "urdf")]
    pub(crate) nominal: PathBuf,
    /// Joint angles, comma separated [rad or m].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub(crate) q: Vec<f64>,
    /// Joint velocities, comma separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub(crate) qd: Vec<f64>,
    /// Also evaluate MuJoCo's M and qfrc_bias on the same model.
    #[arg(long)]
    pub(crate) mujoco: bool,
    /// Model file for the MuJoCo side (MJCF or URDF; default: the nominal file itself).
    /// Implies --mujoco. `--mjcf` is the old name.
    #[arg(long, visible_alias = "mjcf")]
    pub(crate) plant: Option<PathBuf>,
    /// Rotor inertia per joint of the nominal H's diagonal (replacing an MJCF's), comma
    /// separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub(crate) armature: Vec<f64>,
    /// The controlled joints of the MuJoCo file, comma separated (as `[arm] joints`).
    #[arg(long, value_delimiter = ',')]
    pub(crate) joints: Vec<String>,
    /// Nominal joint = MuJoCo joint pairs, comma separated (as `[arm] joint_map`).
    #[arg(long, value_delimiter = ',')]
    pub(crate) joint_map: Vec<String>,
    /// With --a: also print the one-pass model torque H a + C v + G + D qd (v: comma separated).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub(crate) v: Vec<f64>,
    /// The acceleration of the model torque, comma separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub(crate) a: Vec<f64>,
    /// Evaluate many states at once: a JSON array of {"q", "qd", "v"?, "a"?}; prints a JSON
    /// array (without the MuJoCo side).
    #[arg(long, conflicts_with_all = ["q", "qd", "v", "a", "mujoco", "plant"])]
    pub(crate) states: Option<PathBuf>,
}
