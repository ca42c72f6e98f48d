//! `model`: the nominal dynamics at a state, optionally beside MuJoCo's on a model file.

use super::LoadOptions;
use std::path::Path;

use nalgebra::{DMatrix, DVector};
use serde_json::json;

use crate::bail;
use crate::config::scenario::ArmConfig;
use crate::dynamics::pairing::Pairing;
use crate::dynamics::reduce::reduce;
use crate::dynamics::{check_state, tree, Dynamics, TreeModel, UrdfModel};
use crate::scenario::pair_tables;
use crate::sim::MujocoReference;
use crate::util::error::{Context, Error, Result};
use crate::util::fsguard;
use crate::util::opt::Opt;
use crate::util::validate::{vector, Kind, Sign};

mod compare;

use compare::{breakdown, controlled_bodies, sources};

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
            &Opt::Armature.to_string(),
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
        let (full, mimics) = UrdfModel::read_tree_file(urdf)
            .map_err(flag_words)
            .context("loading the nominal model")?;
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
            &Opt::Armature.to_string(),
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
            bail!(
                "{opt_joint_map} {pair}: give NOMINAL=PLANT pairs",
                opt_joint_map = Opt::JointMap
            );
        };
        if arm
            .joint_map
            .insert(n.trim().into(), p.trim().into())
            .is_some()
        {
            bail!(
                "{opt_joint_map}: nominal joint '{}' is given twice",
                n.trim(),
                opt_joint_map = Opt::JointMap
            );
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
        bail!(
            "{} and {} need the MuJoCo side ({} FILE or {}), which {} does not take",
            Opt::Joints,
            Opt::JointMap,
            Opt::Plant,
            Opt::Mujoco,
            Opt::States
        );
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
            bail!(
                "{} and {} need the MuJoCo side ({} FILE or {})",
                Opt::Joints,
                Opt::JointMap,
                Opt::Plant,
                Opt::Mujoco
            );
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

/// `[arm] joint_map = { NOMINAL = "j" }` in a message as the flag's form,
/// `--joint-map NOMINAL=j`.
fn map_table_as_flag(m: &str) -> String {
    const HEAD: &str = "[arm] joint_map = { NOMINAL = \"";
    let Some(i) = m.find(HEAD) else {
        return m.to_string();
    };
    let rest = &m[i + HEAD.len()..];
    let Some(j) = rest.find("\" }") else {
        return m.to_string();
    };
    format!(
        "{}{} NOMINAL={}{}",
        &m[..i],
        Opt::JointMap,
        &rest[..j],
        &rest[j + 3..]
    )
}

/// A scenario key in a library message, as the `model` command spells its flag: the joints
/// and the joint map come from `--joints` and `--joint-map` here, not from `[arm]`.
fn flag_words(e: Error) -> Error {
    let words = |m: String| {
        map_table_as_flag(&m)
            .replace(
                "[arm] joints = [...]",
                &format!("{} J1,J2,...", Opt::Joints),
            )
            .replace("[arm] joint_map", &Opt::JointMap.to_string())
            .replace("arm.joint_map", &Opt::JointMap.to_string())
            .replace("[arm] joints", &Opt::Joints.to_string())
            .replace("arm.joints", &Opt::Joints.to_string())
    };
    match e {
        Error::Urdf { path, message } => Error::Urdf {
            path,
            message: words(message),
        },
        e => e.map_config(words),
    }
}
