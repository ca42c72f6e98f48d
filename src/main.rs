//! The `cobot-track` command line.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use nalgebra::{DMatrix, DVector};
use serde_json::json;

use cobot_track::dynamics::{check_state, Dynamics, SerialChain};
use cobot_track::output::Staging;
use cobot_track::plant::inventory::inventory;
use cobot_track::plant::{joint_addresses, load_model};
use cobot_track::scenario::{comparison_table, metrics_document, Scenario};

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

fn cmd_run(a: &RunArgs) -> Result<ExitCode> {
    let mut sc = load_scenario(&a.scenario)?;
    let staging = Staging::new(&a.out, a.force)?;
    let inv = inventory(&sc.chain, &sc.plant);
    print!("{inv}");
    let runs = sc.run_all().context("running the scenario")?;
    staging.write(
        "metrics.json",
        serde_json::to_string_pretty(&metrics_document(&sc, &runs))? + "\n",
    )?;
    for r in &runs {
        staging.write(&format!("{}.csv", r.name), r.log.to_csv())?;
    }
    staging.write("scenario.resolved.toml", sc.resolved_toml()?)?;
    staging.write("inventory.json", serde_json::to_string_pretty(&inv)? + "\n")?;
    let dir = staging.commit()?;
    print!("{}", comparison_table(&runs));
    println!("wrote {}", dir.display());
    let diverged: Vec<&str> = runs
        .iter()
        .filter(|r| r.diverged.is_some())
        .map(|r| r.name.as_str())
        .collect();
    if !diverged.is_empty() {
        eprintln!("error: diverged: {}", diverged.join(", "));
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_inventory(a: &InventoryArgs) -> Result<()> {
    let sc = load_scenario(&a.scenario)?;
    let inv = inventory(&sc.chain, &sc.plant);
    print!("{inv}");
    if let Some(out) = &a.out {
        let tmp = out.with_extension("json.partial");
        std::fs::write(&tmp, serde_json::to_string_pretty(&inv)? + "\n")
            .with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, out).with_context(|| format!("writing {}", out.display()))?;
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let res = match &cli.command {
        Command::Model(a) => cmd_model(a).map(|()| ExitCode::SUCCESS),
        Command::Run(a) => cmd_run(a),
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
