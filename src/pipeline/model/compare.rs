//! Where the nominal model and the plant differ: bodies, joints and the sources of the
//! differences in H and the bias.

use nalgebra::{DMatrix, DVector};
use serde_json::json;

use crate::dynamics::{tree, Body, Dynamics, TreeModel};
use crate::util::error::Result;

use super::{max_abs_diff, State};
use crate::util::opt::Opt;

/// Relative tolerance below which two parameters or results count as equal.
const SAME: f64 = 1e-9;

fn differ(a: &[f64], b: &[f64]) -> bool {
    let scale = a
        .iter()
        .chain(b)
        .fold(0.0f64, |m, x| m.max(x.abs()))
        .max(1e-12);
    max_abs_diff(a.iter(), b.iter()) > SAME * scale
}

/// Distance [m] and angle [rad] below which two bodies' centres of mass, joint axes and
/// joint positions count as the same.
const GEOM_TOL: f64 = 1e-6;

/// Per moving body (matched by position in the joint order): what of its mass, centre of
/// mass, inertia and joint (axis and position, type) differs between nominal and plant, all
/// judged in the world frame at the state's `q`. A URDF puts a link's frame at its joint, an
/// MJCF anywhere on the body; comparing body-frame numbers would report every body of two
/// files that describe the same arm in different conventions.
fn body_differences(m: &TreeModel, plant: &[Body], q: &[f64]) -> Vec<serde_json::Value> {
    let Ok(p) = TreeModel::new(plant.to_vec()) else {
        return Vec::new();
    };
    if p.dof() != m.dof() || q.len() != m.dof() {
        return Vec::new();
    }
    let (mut da, mut db) = (m.make_data(), p.make_data());
    tree::forward_kinematics(m, &mut da, q);
    tree::forward_kinematics(&p, &mut db, q);
    let mut out = Vec::new();
    for (i, (a, b)) in m.bodies().iter().zip(p.bodies()).enumerate() {
        let (ra, rb) = (da.body_rotation(i), db.body_rotation(i));
        let (pa, pb) = (da.body_position(i), db.body_position(i));
        let mut what = serde_json::Map::new();
        if differ(&[a.mass], &[b.mass]) {
            what.insert("mass".into(), json!([a.mass, b.mass]));
        }
        let (ca, cb) = (pa + ra * a.com, pb + rb * b.com);
        if (ca - cb).norm() > GEOM_TOL {
            what.insert("com_world".into(), json!([ca.as_slice(), cb.as_slice()]));
        }
        let (ia, ib) = (
            ra * a.inertia * ra.transpose(),
            rb * b.inertia * rb.transpose(),
        );
        if differ(ia.as_slice(), ib.as_slice()) {
            let d = max_abs_diff(ia.iter(), ib.iter());
            what.insert("inertia_max_abs_diff".into(), json!(d));
        }
        let (ua, ub) = ((ra * a.axis).normalize(), (rb * b.axis).normalize());
        let angle = ua.angle(&ub);
        let off = pa - pb;
        let apart = (off - ua * off.dot(&ua)).norm();
        if angle > GEOM_TOL || apart > GEOM_TOL || a.kind != b.kind {
            what.insert(
                "kinematics".into(),
                json!({ "axis_angle_rad": angle, "axis_distance_m": apart, "same_type": a.kind == b.kind }),
            );
        }
        if !what.is_empty() {
            what.insert("joint".into(), json!(i + 1));
            what.insert("name".into(), json!(a.joint));
            out.push(serde_json::Value::Object(what));
        }
    }
    out
}

/// The plant's bodies of the controlled joints `joints`, in their order (`None` when one is
/// not found).
pub(super) fn controlled_bodies(
    plant: &crate::sim::MjcfNominal,
    joints: &[String],
) -> Option<crate::sim::MjcfNominal> {
    let bodies = joints
        .iter()
        .map(|j| plant.bodies.iter().find(|b| &b.joint == j).cloned())
        .collect::<Option<Vec<_>>>()?;
    Some(crate::sim::MjcfNominal {
        bodies,
        ..plant.clone()
    })
}

/// Names each source of a nominal-vs-plant difference: armature and damping (per joint,
/// both sides), gravity, and what is left of H and the bias once the nominal takes the
/// plant's armature (masses, inertias, kinematics), with the bodies that differ.
pub(super) fn breakdown(
    m: &TreeModel,
    plant: &crate::sim::MjcfNominal,
    whole: bool,
    s: &State,
    mm: &DMatrix<f64>,
    mj_bias: &[f64],
    bias: &DVector<f64>,
) -> Result<(Vec<String>, serde_json::Value)> {
    let p_arm: Vec<f64> = plant.bodies.iter().map(|b| b.armature).collect();
    let p_damp: Vec<f64> = plant.bodies.iter().map(|b| b.damping).collect();
    let mut same_arm = m.bodies().to_vec();
    for (b, a) in same_arm.iter_mut().zip(&p_arm) {
        b.armature = *a;
    }
    let with_arm = TreeModel::new(same_arm)?.with_gravity(m.gravity_vector());
    let h2 = with_arm.mass_matrix(&DVector::from_column_slice(&s.q));
    let rest_h = max_abs_diff(mm.iter(), h2.iter());
    let rest_bias = max_abs_diff(mj_bias.iter(), bias.iter());
    let bodies = if whole {
        body_differences(m, &plant.bodies, &s.q)
    } else {
        Vec::new()
    };
    let (g_nom, g_plant) = (m.gravity_vector(), plant.gravity);
    let mut out = Vec::new();
    if differ(m.armature(), &p_arm) {
        out.push(format!(
            "armature (H's diagonal): nominal {:?}, plant {p_arm:?}",
            m.armature()
        ));
    }
    if differ(m.damping(), &p_damp) {
        out.push(format!(
            "damping (D, outside H and the bias): nominal {:?}, plant {p_damp:?}",
            m.damping()
        ));
    }
    if differ(g_nom.as_slice(), g_plant.as_slice()) {
        out.push(format!(
            "gravity: nominal {:?}, plant {:?}",
            g_nom.as_slice(),
            g_plant.as_slice()
        ));
    }
    let scale = mm
        .amax()
        .max(mj_bias.iter().fold(0.0f64, |a, x| a.max(x.abs())))
        .max(1e-12);
    if rest_h > SAME * scale || rest_bias > SAME * scale || !bodies.is_empty() {
        let names: Vec<String> = bodies
            .iter()
            .map(|b| {
                let keys: Vec<&str> = b
                    .as_object()
                    .map(|o| {
                        o.keys()
                            .filter(|k| *k != "joint" && *k != "name")
                            .map(String::as_str)
                            .collect()
                    })
                    .unwrap_or_default();
                format!("{} ({})", b["name"].as_str().unwrap_or(""), keys.join(", "))
            })
            .collect();
        out.push(format!(
            "masses, inertias or kinematics: with the plant's armature H still differs by {rest_h:.3e} \
             and the bias by {rest_bias:.3e}; bodies that differ: {}",
            if !whole {
                format!("not compared on a reduced arm ({})", Opt::Joints)
            } else if names.is_empty() {
                "none".into()
            } else {
                names.join("; ")
            }
        ));
    }
    if out.is_empty() {
        out.push("none: the two models agree".into());
    }
    let detail = json!({
        "armature": { "nominal": m.armature(), "plant": p_arm },
        "damping": { "nominal": m.damping(), "plant": p_damp },
        "gravity": { "nominal": g_nom.as_slice(), "plant": g_plant.as_slice() },
        "with_plant_armature": { "max_abs_diff_H": rest_h, "max_abs_diff_bias": rest_bias },
        "bodies": bodies,
    });
    Ok((out, detail))
}

/// Names where a nominal-vs-MuJoCo difference comes from: H's diagonal alone (armature), the
/// off-diagonal inertia (masses, inertias, kinematics), the bias (masses, COMs, gravity).
pub(super) fn sources(
    h: &DMatrix<f64>,
    m: &DMatrix<f64>,
    b: &DVector<f64>,
    mb: &[f64],
) -> Vec<String> {
    let n = h.nrows();
    let scale = m.amax().max(1e-12);
    let tol = 1e-9 * scale;
    let mut out = Vec::new();
    let off = (0..n)
        .flat_map(|i| (0..n).filter(move |j| *j != i).map(move |j| (i, j)))
        .fold(0.0f64, |a, (i, j)| a.max((h[(i, j)] - m[(i, j)]).abs()));
    let diag: Vec<f64> = (0..n).map(|i| m[(i, i)] - h[(i, i)]).collect();
    let bias = (0..n).fold(0.0f64, |a, i| a.max((b[i] - mb[i]).abs()));
    if diag.iter().any(|d| d.abs() > tol) {
        if off <= tol {
            out.push(format!(
                "H's diagonal only: armature (MuJoCo's minus the nominal's) = {diag:?}"
            ));
        } else {
            out.push(format!(
                "H's diagonal (armature or inertia), largest {:.3e}",
                diag.iter().fold(0.0f64, |a, d| a.max(d.abs()))
            ));
        }
    }
    if off > tol {
        out.push(format!(
            "H off the diagonal (masses, inertias or kinematics), largest {off:.3e}"
        ));
    }
    if bias > tol {
        out.push(format!(
            "the bias C qd + G (masses, centres of mass, gravity or kinematics), largest {bias:.3e}"
        ));
    }
    if out.is_empty() {
        out.push("none: the two models agree".into());
    }
    out
}
