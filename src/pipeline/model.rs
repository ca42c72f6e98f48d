//! `model`: the nominal dynamics at a state, optionally beside MuJoCo's on a model file.

use std::path::Path;

use nalgebra::{DMatrix, DVector};
use serde_json::json;

use crate::bail;
use crate::dynamics::{check_state, Dynamics, SerialChain};
use crate::error::{Context, Error, Result};
use crate::fsguard;

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|r| m.row(r).iter().copied().collect())
        .collect()
}

/// Largest absolute difference; NaN on either side counts as infinitely different.
fn max_abs_diff<'a>(a: impl Iterator<Item = &'a f64>, b: impl Iterator<Item = &'a f64>) -> f64 {
    a.zip(b).fold(0.0f64, |acc, (x, y)| {
        let d = (x - y).abs();
        if d.is_nan() {
            f64::INFINITY
        } else {
            acc.max(d)
        }
    })
}

/// `cobot-track model`: H, C, G and the bias of the URDF at `(q, qd)`; with `mujoco`, also
/// MuJoCo's M and bias on `mujoco` (the URDF itself or an MJCF twin) and the largest
/// difference.
pub fn model(
    urdf: &Path,
    q: &[f64],
    qd: &[f64],
    mujoco: Option<&Path>,
) -> Result<serde_json::Value> {
    for f in std::iter::once(urdf).chain(mujoco) {
        fsguard::check_input(f, "model", fsguard::MAX_MODEL_BYTES)
            .context("loading the nominal model")?;
    }
    let chain = SerialChain::from_urdf(urdf).context("loading the nominal model")?;
    check_state(&chain, q, qd).context("checking --q and --qd")?;
    let (qv, qdv) = (
        DVector::from_column_slice(q),
        DVector::from_column_slice(qd),
    );
    let h = chain.mass_matrix(&qv);
    let c = chain.coriolis_matrix(&qv, &qdv);
    let g = chain.gravity(&qv);
    let bias = chain.bias(&qv, &qdv);
    if let Some(v) = h
        .iter()
        .chain(c.iter())
        .chain(g.iter())
        .find(|v| !v.is_finite())
    {
        return Err(Error::State(format!(
            "the nominal dynamics at this state are not finite ({v}); the state is out of range"
        )));
    }
    let mut out = json!({
        "joints": chain.joint_names(),
        "q": q, "qd": qd,
        "H": rows(&h), "C": rows(&c),
        "G": g.as_slice(), "bias": bias.as_slice(),
    });
    if let Some(file) = mujoco {
        let mj = crate::plant::mujoco_dynamics(file, q, qd).context("loading the MuJoCo model")?;
        let n = chain.dof();
        if mj.joints.len() != n {
            bail!(
                "{} has {} joints but the nominal model {} has {n}",
                file.display(),
                mj.joints.len(),
                urdf.display()
            );
        }
        if let Some(v) = mj.mass.iter().chain(&mj.bias).find(|v| !v.is_finite()) {
            return Err(Error::State(format!(
                "MuJoCo's dynamics at this state are not finite ({v}); the state is out of range"
            )));
        }
        let mm = DMatrix::from_row_slice(n, n, &mj.mass);
        let diff = max_abs_diff(mm.iter().chain(mj.bias.iter()), h.iter().chain(bias.iter()));
        out["mujoco"] =
            json!({ "file": file.display().to_string(), "M": rows(&mm), "bias": mj.bias });
        out["max_abs_diff"] = json!(diff);
    }
    Ok(out)
}
