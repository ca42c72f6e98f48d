//! The `cobot-track` command line.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use nalgebra::{DMatrix, DVector};
use serde_json::json;

use cobot_track::dynamics::{check_state, Dynamics, SerialChain};
use cobot_track::plant::{joint_addresses, load_model};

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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let res = match &cli.command {
        Command::Model(a) => cmd_model(a),
    };
    match res {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
