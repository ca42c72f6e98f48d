//! `model`: the nominal dynamics at a state, optionally beside MuJoCo's on a model file.

use super::LoadOptions;
use std::path::Path;

use nalgebra::{DMatrix, DVector};
use serde_json::json;

use crate::bail;
use crate::config::scenario::ArmConfig;
use crate::dynamics::pairing::Pairing;
use crate::dynamics::reduce::reduce;
use crate::dynamics::{check_state, tree, Body, Dynamics, TreeModel, UrdfModel};
use crate::scenario::pair_tables;
use crate::sim::MujocoReference;
use crate::util::error::{Context, Error, Result};
use crate::util::fsguard;
use crate::util::validate::{vector, Kind, Sign};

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

/// One state to evaluate: `q`, `qd`, and optionally `v`, `a` for the model torque.
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct State {
    #[serde(deserialize_with = "joint_vector")]
    pub q: Vec<f64>,
    #[serde(deserialize_with = "joint_vector")]
    pub qd: Vec<f64>,
    #[serde(default, deserialize_with = "some_joint_vector")]
    pub v: Option<Vec<f64>>,
    #[serde(default, deserialize_with = "some_joint_vector")]
    pub a: Option<Vec<f64>>,
}

/// Most states of one `--states` file.
pub const MAX_STATES: usize = 100_000;
/// Most states x joints^2 of one `--states` call: each state's output holds two joints x
/// joints matrices (H and C), kept in memory until printed. 5,000,000 lets a 7-joint arm
/// have all [`MAX_STATES`] states (4.9 million) and a 256-joint model 76.
pub const MAX_STATE_ENTRIES: u64 = 5_000_000;

/// A JSON array read one element at a time: refused at the element past `max` (so a huge
/// array never sits in memory), each element also bounded by its own reader.
struct Bounded<T> {
    items: Vec<T>,
    max: usize,
    what: &'static str,
}

impl<'de, T: serde::Deserialize<'de>> serde::de::Visitor<'de> for Bounded<T> {
    type Value = Vec<T>;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "an array of at most {} {}", self.max, self.what)
    }

    fn visit_seq<A: serde::de::SeqAccess<'de>>(mut self, mut seq: A) -> Result<Vec<T>, A::Error> {
        while let Some(x) = seq.next_element::<T>()? {
            if self.items.len() == self.max {
                return Err(serde::de::Error::custom(format!(
                    "more than {} {}; at most {}",
                    self.max, self.what, self.max
                )));
            }
            self.items.push(x);
        }
        Ok(self.items)
    }
}

fn bounded<'de, T: serde::Deserialize<'de>, D: serde::Deserializer<'de>>(
    d: D,
    max: usize,
    what: &'static str,
) -> Result<Vec<T>, D::Error> {
    d.deserialize_seq(Bounded {
        items: Vec::new(),
        max,
        what,
    })
}

/// A state's vector: at most [`fsguard::MAX_JOINTS`] entries, one per joint.
fn joint_vector<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    bounded(d, fsguard::MAX_JOINTS as usize, "entries (one per joint)")
}

/// [`joint_vector`], or `null`.
fn some_joint_vector<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<Vec<f64>>, D::Error> {
    struct Joints(Vec<f64>);
    impl<'de> serde::Deserialize<'de> for Joints {
        fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            joint_vector(d).map(Joints)
        }
    }
    Ok(<Option<Joints> as serde::Deserialize>::deserialize(d)?.map(|j| j.0))
}

/// The states of a `--states` file, at most [`MAX_STATES`].
struct States(Vec<State>);

impl<'de> serde::Deserialize<'de> for States {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        bounded(d, MAX_STATES, "states").map(States)
    }
}

/// The nominal model the controllers would use: the file's tree (MJCF or URDF, by its
/// extension) with `armature` (replacing the file's, when given) and the file's gravity.
fn nominal(path: &Path, armature: &[f64], load: &LoadOptions) -> Result<(TreeModel, Vec<String>)> {
    let file = crate::sim::read_nominal_with(path, "nominal model", load)
        .context("loading the nominal model")?;
    if !armature.is_empty() {
        vector(
            "--armature",
            armature,
            Some(file.chain.dof()),
            Sign::NonNegative,
            Kind::Config,
        )?;
    }
    let m = TreeModel::from_urdf_model(&file.chain, armature)?.with_gravity(file.gravity);
    Ok((m, file.notices))
}

/// The nominal URDF's tree reduced to the joints paired with `reference`'s controlled
/// joints, by the rule `run` uses ([`crate::scenario::pair_tables`]); the others are fixed at
/// the file's `qpos0` (mimic joints at their mimicked value).
fn paired_nominal(
    urdf: &Path,
    armature: &[f64],
    file: &Path,
    arm: &ArmConfig,
    load: &LoadOptions,
) -> Result<(TreeModel, Pairing, MujocoReference, Vec<String>)> {
    fsguard::check_input(urdf, "nominal model", fsguard::MAX_MODEL_BYTES)
        .context("loading the nominal model")?;
    let is_mjcf = matches!(
        crate::sim::NominalFormat::of(urdf).context("loading the nominal model")?,
        crate::sim::NominalFormat::Mjcf
    );
    let (full, mimics, gravity, notices) = if is_mjcf {
        let f = crate::sim::read_nominal_with(urdf, "nominal model", load)
            .context("loading the nominal model")?;
        (f.chain, Vec::new(), f.gravity, f.notices)
    } else {
        let (full, mimics) =
            UrdfModel::read_tree_file(urdf).context("loading the nominal model")?;
        let g = nalgebra::Vector3::new(0.0, 0.0, -crate::dynamics::GRAVITY);
        (full, mimics, g, Vec::new())
    };
    let reference = MujocoReference::load_arm_with(file, &arm.joints, load)
        .map_err(flag_words)
        .context("loading the MuJoCo model")?;
    let all = reference.all_joints();
    if all.len() < full.dof() - mimics.len() {
        bail!(
            "{} has {} joints but the nominal model {} has {}",
            file.display(),
            all.len(),
            urdf.display(),
            full.dof()
        );
    }
    let controlled: Vec<usize> = reference
        .joints()
        .iter()
        .filter_map(|n| all.iter().position(|(a, _, _)| a == n))
        .collect();
    let pairing =
        pair_tables(&full, &mimics, &all, &controlled, &arm.joint_map).map_err(flag_words)?;
    let bodies = reduce(full.tree_bodies(), &pairing.kept, &pairing.fixed)?;
    let chain = UrdfModel::from_tree_bodies(&full.name, bodies);
    if !armature.is_empty() {
        vector(
            "--armature",
            armature,
            Some(chain.dof()),
            Sign::NonNegative,
            Kind::Config,
        )?;
    }
    Ok((
        TreeModel::from_urdf_model(&chain, armature)?.with_gravity(gravity),
        pairing,
        reference,
        notices,
    ))
}

/// `--joints` and `--joint-map NOMINAL=PLANT,...` as an `[arm]` table.
pub fn arm_flags(joints: &[String], pairs: &[String]) -> Result<ArmConfig> {
    let mut arm = ArmConfig {
        joints: joints.to_vec(),
        ..Default::default()
    };
    for pair in pairs {
        let Some((n, p)) = pair.split_once('=') else {
            bail!("--joint-map {pair}: give NOMINAL=PLANT pairs");
        };
        if arm
            .joint_map
            .insert(n.trim().into(), p.trim().into())
            .is_some()
        {
            bail!("--joint-map: nominal joint '{}' is given twice", n.trim());
        }
    }
    Ok(arm)
}

/// H, C, G, D, the bias and (with `v`, `a`) the controllers' one-pass model torque
/// `H a + C v + G + D qd` at one state, as JSON.
fn evaluate(m: &TreeModel, s: &State) -> Result<serde_json::Value> {
    check_state(m, &s.q, &s.qd)?;
    let (qv, qdv) = (
        DVector::from_column_slice(&s.q),
        DVector::from_column_slice(&s.qd),
    );
    let h = m.mass_matrix(&qv);
    let c = m.coriolis_matrix(&qv, &qdv);
    let g = Dynamics::gravity(m, &qv);
    let bias = Dynamics::bias(m, &qv, &qdv);
    let mut out = json!({
        "joints": Dynamics::joint_names(m),
        "q": s.q, "qd": s.qd,
        "H": rows(&h), "C": rows(&c),
        "G": g.as_slice(), "D": m.damping(), "bias": bias.as_slice(),
    });
    let mut all: Vec<f64> = h
        .iter()
        .chain(c.iter())
        .chain(g.iter())
        .chain(bias.iter())
        .copied()
        .collect();
    match (&s.v, &s.a) {
        (Some(v), Some(a)) => {
            let n = m.dof();
            vector("v", v, Some(n), Sign::Any, Kind::State)?;
            vector("a", a, Some(n), Sign::Any, Kind::State)?;
            let mut tau = vec![0.0; n];
            tree::model_torque(m, &mut m.make_data(), &s.q, &s.qd, v, a, &mut tau);
            all.extend(&tau);
            out["v"] = json!(v);
            out["a"] = json!(a);
            out["model_torque"] = json!(tau);
        }
        (None, None) => {}
        _ => bail!("v and a go together (the model torque H a + C v + G + D qd)"),
    }
    if let Some(v) = all.iter().find(|v| !v.is_finite()) {
        return Err(Error::State(format!(
            "the nominal dynamics at this state are not finite ({v}); the state is out of range"
        )));
    }
    Ok(out)
}

/// `cobot-track model --states FILE`: every state of a JSON array, evaluated. `--joints`
/// and `--joint-map` are refused, as by the single-state form without a MuJoCo side (this
/// form has none), rather than ignored.
pub fn model_states(
    nominal_file: &Path,
    armature: &[f64],
    file: &Path,
    arm: &ArmConfig,
    load: &LoadOptions,
) -> Result<serde_json::Value> {
    if !arm.is_empty() {
        bail!("--joints and --joint-map need the MuJoCo side (--plant FILE or --mujoco), which --states does not take");
    }
    let (m, _) = nominal(nominal_file, armature, load)?;
    let text = fsguard::read_input_text(file, "states file", fsguard::MAX_STATE_BYTES)?;
    // Counted while parsing: the array is refused at its state past the cap.
    let States(states) = serde_json::from_str(&text)
        .map_err(Error::from)
        .with_context(|| format!("{} is not a JSON array of states", file.display()))?;
    let n = m.dof() as u64;
    if (states.len() as u64).saturating_mul(n * n) > MAX_STATE_ENTRIES {
        bail!(
            "{}: {} states of a {n}-joint model; at most {MAX_STATE_ENTRIES} states x joints^2 \
             per call ({} states here)",
            file.display(),
            states.len(),
            MAX_STATE_ENTRIES / (n * n).max(1)
        );
    }
    let out: Result<Vec<_>> = states
        .iter()
        .enumerate()
        .map(|(i, s)| evaluate(&m, s).with_context(|| format!("state {}", i + 1)))
        .collect();
    Ok(serde_json::Value::Array(out?))
}

/// `cobot-track model`: H, C, G and the bias of the nominal file (MJCF or URDF, with
/// `armature`) at a state; with `mujoco`, also MuJoCo's M and bias on `mujoco` (the plant:
/// the nominal file itself or another), the largest difference, and where it comes from.
/// With `mujoco` the nominal joints are paired with the file's controlled joints
/// (`arm.joints`, default all of them as one chain) by the rule of `run` (`arm.joint_map`,
/// equal names, position); the pairing is in the output and, when names differ, printed on
/// stderr.
pub fn model(
    nominal_file: &Path,
    armature: &[f64],
    s: &State,
    mujoco: Option<&Path>,
    arm: &ArmConfig,
    load: &LoadOptions,
) -> Result<serde_json::Value> {
    let Some(file) = mujoco else {
        if !arm.is_empty() {
            bail!("--joints and --joint-map need the MuJoCo side (--plant FILE or --mujoco)");
        }
        let (m, notices) = nominal(nominal_file, armature, load)?;
        let mut out = evaluate(&m, s)?;
        if !notices.is_empty() {
            out["notices"] = json!(notices);
        }
        return Ok(out);
    };
    let (m, pairing, reference, notices) = paired_nominal(nominal_file, armature, file, arm, load)?;
    if pairing.renamed() || pairing.rows.iter().any(|r| !r.controlled) {
        errp!("{}", pairing.table());
    }
    let mut out = evaluate(&m, s)?;
    if !notices.is_empty() {
        out["notices"] = json!(notices);
    }
    out["pairing"] = json!(pairing.rows);
    let whole = pairing.rows.iter().all(|r| r.controlled);
    let mj = reference
        .dynamics(&s.q, &s.qd)
        .context("loading the MuJoCo model")?;
    let n = m.dof();
    if mj.joints.len() != n {
        bail!(
            "{} has {} joints but the nominal model {} has {n}",
            file.display(),
            mj.joints.len(),
            nominal_file.display()
        );
    }
    let (qv, qdv) = (
        DVector::from_column_slice(&s.q),
        DVector::from_column_slice(&s.qd),
    );
    let h = m.mass_matrix(&qv);
    let bias = Dynamics::bias(&m, &qv, &qdv);
    let mm = DMatrix::from_row_slice(n, n, &mj.mass);
    let diff = max_abs_diff(mm.iter().chain(mj.bias.iter()), h.iter().chain(bias.iter()));
    out["mujoco"] = json!({ "file": file.display().to_string(), "M": rows(&mm), "bias": mj.bias });
    out["max_abs_diff"] = json!(diff);
    match crate::sim::mjcf_nominal_with(file, load) {
        // The per-body comparison needs whole trees: only when no joint was fixed.
        Ok(plant) if whole && plant.bodies.len() == n => {
            let (sources, breakdown) = breakdown(&m, &plant, true, s, &mm, &mj.bias, &bias)?;
            out["difference_sources"] = json!(sources);
            out["breakdown"] = breakdown;
        }
        // A reduced arm (`--joints`): armature, damping and gravity of the controlled joints,
        // and what is left of H and the bias, without the per-body list.
        Ok(plant) => match controlled_bodies(&plant, reference.joints()) {
            Some(sel) => {
                let (sources, breakdown) = breakdown(&m, &sel, false, s, &mm, &mj.bias, &bias)?;
                out["difference_sources"] = json!(sources);
                out["breakdown"] = breakdown;
            }
            None => out["difference_sources"] = json!(sources(&h, &mm, &bias, &mj.bias)),
        },
        // A plant the tree cannot describe (e.g. a body with two joints): H and the bias only.
        _ => out["difference_sources"] = json!(sources(&h, &mm, &bias, &mj.bias)),
    }
    Ok(out)
}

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
fn controlled_bodies(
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
fn breakdown(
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
                "not compared on a reduced arm (--joints)".into()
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
fn sources(h: &DMatrix<f64>, m: &DMatrix<f64>, b: &DVector<f64>, mb: &[f64]) -> Vec<String> {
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

/// A scenario key in a library message, as the `model` command spells its flag: the joints
/// and the joint map come from `--joints` and `--joint-map` here, not from `[arm]`.
fn flag_words(e: Error) -> Error {
    match e {
        Error::Config(m) => Error::Config(
            m.replace("arm.joint_map", "--joint-map")
                .replace("arm.joints", "--joints"),
        ),
        other => other,
    }
}
