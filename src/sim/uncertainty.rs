//! What `bound = "derived"` is derived from: the DECLARED range of every uncertain
//! parameter (docs/control.md#derived-bound), from the scenario's `[uncertainty]` table or
//! from its `[sweep]`, never from the plant it runs; and the plant's own rigid-body torque
//! along a run for the Eq. 19 check.

use mujoco_rs::prelude::*;

use super::plant::{body_inertia_matrix, MujocoPlant};
use super::Plant;
use crate::config::controller::{DerivedBody, DerivedJoint, DerivedRecord};
use crate::config::plant::Names;
use crate::config::uncertainty::{BodyUncertainty, JointUncertainty, UncertaintyConfig};
use crate::dynamics::{UrdfModel, GRAVITY};
use crate::util::error::{Error, Result};

/// The doc section that describes the `[uncertainty]` table.
pub(crate) const UNCERTAINTY_DOC: &str = "docs/control.md#derived-bound";

/// The refusal when `bound = "derived"` has nothing declared to derive from; `who` names the
/// key or the use (`controllers[1].bound = "derived"`).
pub(crate) fn missing_uncertainty(who: &str) -> Error {
    Error::Config(format!(
        "{who}: the scenario declares no uncertainty; add an [uncertainty] table \
         ([[uncertainty.bodies]] body, mass_scale = [lo, hi], inertia_scale = [lo, hi]; \
         [[uncertainty.joints]] joint, damping, armature, frictionloss, disturbance = [lo, hi]) \
         or a [sweep], see {UNCERTAINTY_DOC}"
    ))
}

fn refuse(what: String) -> Error {
    Error::Config(format!(
        "bound = \"derived\": {what}; the derived bound covers mass and inertia scales, joint \
         damping, armature, friction loss and disturbances (give coefficients {{ d0, d1, d2 }} instead)"
    ))
}

/// One plant's parameters relative to the nominal chain: a point of the uncertainty box.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PlantPoint {
    /// Per nominal body: true mass / nominal mass.
    pub mass_scale: Vec<f64>,
    /// Per nominal body: true rotational inertia / nominal.
    pub inertia_scale: Vec<f64>,
    /// Per joint: true damping, armature, friction loss and the largest |disturbance|.
    pub damping: Vec<f64>,
    pub armature: Vec<f64>,
    pub frictionloss: Vec<f64>,
    pub disturbance: Vec<f64>,
}

/// Mass and rotational-inertia scale of the plant's body `id` against nominal body `b`.
fn body_scales(
    plant: &MujocoPlant,
    id: usize,
    b: &crate::dynamics::urdf::Body,
) -> Result<(f64, f64)> {
    let m = plant.model();
    let com = m.body_ipos()[id];
    if (0..3).any(|a| (com[a] - b.com[a]).abs() > 1e-9) {
        return Err(refuse(format!(
            "the centre of mass of body '{}' differs from the nominal ({com:?} vs {:?} m)",
            b.name,
            b.com.as_slice()
        )));
    }
    let mass = plant.compiled_values().body_mass[id];
    let mass_scale = if b.mass > 0.0 {
        mass / b.mass
    } else if mass == 0.0 {
        1.0
    } else {
        return Err(refuse(format!(
            "body '{}' is massless in the nominal model",
            b.name
        )));
    };
    let inertia = body_inertia_matrix(m, id);
    let norm = b.inertia.abs().max();
    let inertia_scale = if norm > 0.0 {
        inertia.trace() / b.inertia.trace()
    } else {
        1.0
    };
    if (inertia - b.inertia * inertia_scale).abs().max() > 1e-9 * norm.max(1e-12) {
        return Err(refuse(format!(
            "the rotational inertia of body '{}' is not a multiple of the nominal's",
            b.name
        )));
    }
    Ok((mass_scale, inertia_scale))
}

/// Mass and rotational-inertia (trace) scale of nominal body `index` in the plant, without
/// the checks of [`plant_point`] (`None` when the body is not in the plant or is massless).
pub(crate) fn body_scale(
    plant: &MujocoPlant,
    chain: &UrdfModel,
    index: usize,
) -> Option<(f64, f64)> {
    let b = chain.bodies.get(index)?;
    let id = plant.body_index(&b.name)?;
    if b.mass <= 0.0 || b.inertia.trace() <= 0.0 {
        return None;
    }
    let mass = plant.compiled_values().body_mass[id] / b.mass;
    let inertia = body_inertia_matrix(plant.model(), id).trace() / b.inertia.trace();
    Some((mass, inertia))
}

/// Where `plant` lies against the nominal chain: per body the mass and rotational-inertia
/// scales, per joint the damping, armature, friction loss and largest disturbance. Refuses
/// what the bound does not cover: a shifted centre of mass, a payload, another gravity, an
/// inertia that is not a multiple of the nominal's. Used for the ends of a `[sweep]`'s
/// ranges and to report the plants of the uncertainty study, never for the bound of the
/// plant a scenario runs.
pub(crate) fn plant_point(plant: &MujocoPlant, chain: &UrdfModel) -> Result<PlantPoint> {
    if plant.config().perturbation.payload.is_some() {
        return Err(refuse("plant.perturbation.payload is declared".into()));
    }
    let g = plant.model().opt().gravity;
    if g[0] != 0.0 || g[1] != 0.0 || (g[2] + GRAVITY).abs() > 1e-12 {
        return Err(refuse(format!(
            "the plant's gravity {g:?} is not the nominal (0, 0, -{GRAVITY})"
        )));
    }
    let compiled = plant.compiled_values();
    let xi = plant.disturbance().bound(plant.dof());
    let mut p = PlantPoint {
        mass_scale: Vec::new(),
        inertia_scale: Vec::new(),
        damping: Vec::new(),
        armature: Vec::new(),
        frictionloss: Vec::new(),
        disturbance: xi,
    };
    for (j, b) in chain.bodies.iter().enumerate() {
        let Some(id) = plant.body_index(&b.name) else {
            return Err(refuse(format!(
                "body '{}' of the nominal model is not in the plant",
                b.name
            )));
        };
        let (ms, is) = body_scales(plant, id, b)?;
        p.mass_scale.push(ms);
        p.inertia_scale.push(is);
        let d = plant.dof_addresses()[j];
        p.damping.push(compiled.dof_damping[d]);
        p.armature.push(compiled.dof_armature[d]);
        p.frictionloss.push(compiled.dof_frictionloss[d]);
    }
    Ok(p)
}

/// `[min, max]` of `f` over the points.
fn hull(points: &[PlantPoint], f: impl Fn(&PlantPoint) -> f64) -> [f64; 2] {
    let lo = points.iter().map(&f).fold(f64::INFINITY, f64::min);
    let hi = points.iter().map(&f).fold(f64::NEG_INFINITY, f64::max);
    [lo, hi]
}

/// The `[uncertainty]` table of the smallest box holding `points` (the ends of a `[sweep]`'s
/// ranges), with the plant's joint names. A body whose scales are exactly 1 everywhere is
/// left out.
pub(crate) fn table_from_points(
    points: &[PlantPoint],
    chain: &UrdfModel,
    plant: &MujocoPlant,
) -> UncertaintyConfig {
    let mut u = UncertaintyConfig::default();
    for (i, b) in chain.bodies.iter().enumerate() {
        let ms = hull(points, |p| p.mass_scale[i]);
        let is = hull(points, |p| p.inertia_scale[i]);
        if ms != [1.0, 1.0] || is != [1.0, 1.0] {
            u.bodies.push(BodyUncertainty {
                body: b.name.clone(),
                bodies: Vec::new(),
                mass_scale: Some(ms),
                inertia_scale: Some(is),
            });
        }
    }
    for (j, name) in plant.joint_names().iter().enumerate() {
        u.joints.push(JointUncertainty {
            joint: name.clone(),
            joints: Vec::new(),
            damping: Some(hull(points, |p| p.damping[j])),
            armature: Some(hull(points, |p| p.armature[j])),
            frictionloss: Some(hull(points, |p| p.frictionloss[j])),
            disturbance: Some(hull(points, |p| p.disturbance[j])),
        });
    }
    u
}

/// Largest magnitude of a declared range's end (a scale of a billion is no arm).
pub(crate) const MAX_RANGE_VALUE: f64 = 1e9;

/// Checks one declared range: finite, `lo <= hi`, and `lo > 0` (`positive`) or `lo >= 0`.
pub(crate) fn check_pair(key: &str, r: [f64; 2], positive: bool) -> Result<[f64; 2]> {
    let [lo, hi] = r;
    let show = crate::util::validate::show;
    let bad = |why: &str| {
        Err(Error::Config(format!(
            "{key} = [{}, {}]: {why}",
            show(lo),
            show(hi)
        )))
    };
    if !(lo.is_finite() && hi.is_finite()) {
        return bad("both ends must be finite numbers");
    }
    if lo.abs() > MAX_RANGE_VALUE || hi.abs() > MAX_RANGE_VALUE {
        return bad(&format!(
            "each end must be at most {MAX_RANGE_VALUE:e} in magnitude"
        ));
    }
    if lo > hi {
        return bad("lo must not exceed hi");
    }
    if positive && lo <= 0.0 {
        return bad("a scale must be > 0");
    }
    if !positive && lo < 0.0 {
        return bad("must be >= 0");
    }
    Ok(r)
}

/// The index of the joint named `name` (plant or nominal name) among the controlled joints.
fn joint_index(name: &str, plant: &MujocoPlant, chain: &UrdfModel) -> Option<usize> {
    plant
        .joint_names()
        .iter()
        .position(|j| j == name)
        .or_else(|| chain.bodies.iter().position(|b| b.joint == name))
}

/// The table with `"*"` and lists expanded: `body = "*"` is every body of the nominal chain,
/// `joint = "*"` every controlled joint; joints may be listed by plant or nominal name.
pub(crate) fn expand_table(
    u: &UncertaintyConfig,
    plant: &MujocoPlant,
    chain: &UrdfModel,
) -> Result<UncertaintyConfig> {
    let bodies: Vec<String> = chain.bodies.iter().map(|b| b.name.clone()).collect();
    let joints = plant.joint_names().to_vec();
    let body_known = |n: &str| bodies.iter().any(|b| b == n);
    let joint_known = |n: &str| joint_index(n, plant, chain).is_some();
    u.expanded(
        &Names {
            every: &bodies,
            known: &body_known,
            offer: &bodies,
        },
        &Names {
            every: &joints,
            known: &joint_known,
            offer: &joints,
        },
    )
}

/// The bound's ranges from a declared `[uncertainty]` table: every value checked (messages
/// name the key), bodies and joints found in the nominal chain; what is not listed is exact
/// (the nominal value, no friction, no disturbance). Reads nothing of the plant but its joint
/// names.
pub(crate) fn record_from_table(
    u: &UncertaintyConfig,
    plant: &MujocoPlant,
    chain: &UrdfModel,
) -> Result<DerivedRecord> {
    let mut rec = DerivedRecord::default();
    for (i, b) in u.bodies.iter().enumerate() {
        let key = format!("uncertainty.bodies[{i}]");
        let Some(index) = chain.bodies.iter().position(|c| c.name == b.body) else {
            return Err(Error::Config(format!(
                "{key}.body = '{}': not a body of the controlled arm ({})",
                crate::util::fsguard::clip(&b.body, 40),
                chain
                    .bodies
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        };
        if rec.bodies.iter().any(|r| r.index == index) {
            return Err(Error::Config(format!(
                "{key}.body = '{}' is listed twice",
                b.body
            )));
        }
        let one = [1.0, 1.0];
        rec.bodies.push(DerivedBody {
            body: b.body.clone(),
            index,
            mass_scale: check_pair(
                &format!("{key}.mass_scale"),
                b.mass_scale.unwrap_or(one),
                true,
            )?,
            inertia_scale: check_pair(
                &format!("{key}.inertia_scale"),
                b.inertia_scale.unwrap_or(one),
                true,
            )?,
        });
    }
    rec.bodies.sort_by_key(|b| b.index);
    let mut joints: Vec<DerivedJoint> = chain
        .bodies
        .iter()
        .map(|b| DerivedJoint {
            joint: b.joint.clone(),
            damping: [b.damping, b.damping],
            armature: [b.armature, b.armature],
            frictionloss: 0.0,
            disturbance: 0.0,
        })
        .collect();
    let mut seen = vec![false; joints.len()];
    for (i, j) in u.joints.iter().enumerate() {
        let key = format!("uncertainty.joints[{i}]");
        let Some(k) = joint_index(&j.joint, plant, chain) else {
            return Err(Error::Config(format!(
                "{key}.joint = '{}': not a controlled joint ({})",
                crate::util::fsguard::clip(&j.joint, 40),
                plant.joint_names().join(", ")
            )));
        };
        if std::mem::replace(&mut seen[k], true) {
            return Err(Error::Config(format!(
                "{key}.joint = '{}' is listed twice",
                j.joint
            )));
        }
        let r = &mut joints[k];
        if let Some(v) = j.damping {
            r.damping = check_pair(&format!("{key}.damping"), v, false)?;
        }
        if let Some(v) = j.armature {
            r.armature = check_pair(&format!("{key}.armature"), v, false)?;
        }
        if let Some(v) = j.frictionloss {
            r.frictionloss = check_pair(&format!("{key}.frictionloss"), v, false)?[1];
        }
        if let Some(v) = j.disturbance {
            r.disturbance = check_pair(&format!("{key}.disturbance"), v, false)?[1];
        }
    }
    rec.joints = joints;
    Ok(rec)
}

/// Writes the ranges used into every `bound = "derived"` of a resolved scenario.
pub(crate) fn record_derived(
    cfg: &mut crate::config::scenario::ScenarioConfig,
    record: &DerivedRecord,
) {
    use crate::config::controller::{BoundSpec, ControllerConfig};
    for c in cfg.controllers.iter_mut() {
        if let ControllerConfig::Pdr { bound, .. } | ControllerConfig::Pdrf { bound, .. } = c {
            if let BoundSpec::Derived(r) = bound {
                *r = Some(record.clone());
            }
        }
    }
}

impl MujocoPlant {
    /// The plant's own model torque with the Christoffel factorization of C,
    /// `M(q) a + Gamma(q; qd, v) + G(q) + D qd` (M with armature, D the plant's damping), at
    /// each row of `(q, qd, v, a)` (4 n entries per row). Friction loss and the disturbance
    /// are not in it. Uses one scratch MjData; the plant's state is untouched.
    pub fn christoffel_torques(&self, rows: &[f64]) -> Result<Vec<f64>> {
        let n = self.dof();
        let model = self.model();
        let nv = model.nv() as usize;
        let (qpos_adr, dof_adr) = (
            self.qpos_addresses().to_vec(),
            self.dof_addresses().to_vec(),
        );
        let mut data = MjData::new(model);
        let damping = self.compiled_values().dof_damping;
        let mut full = vec![0.0; nv * nv];
        let mut out = Vec::with_capacity(rows.len() / 4);
        for row in rows.chunks_exact(4 * n) {
            let (q, rest) = row.split_at(n);
            let (qd, rest) = rest.split_at(n);
            let (v, a) = rest.split_at(n);
            for (i, &adr) in qpos_adr.iter().enumerate() {
                data.qpos_mut()[adr] = q[i];
            }
            let mut bias_at = |w: &dyn Fn(usize) -> f64| -> Vec<f64> {
                for (i, &adr) in dof_adr.iter().enumerate() {
                    data.qvel_mut()[adr] = w(i);
                }
                data.forward();
                dof_adr.iter().map(|&adr| data.qfrc_bias()[adr]).collect()
            };
            let plus = bias_at(&|i| qd[i] + v[i]);
            let minus = bias_at(&|i| qd[i] - v[i]);
            let grav = bias_at(&|_| 0.0);
            data.full_m(&mut full)
                .map_err(|e| Error::Model(e.to_string()))?;
            for i in 0..n {
                let ma: f64 = (0..n)
                    .map(|k| full[dof_adr[i] * nv + dof_adr[k]] * a[k])
                    .sum();
                let t = ma + 0.25 * (plus[i] - minus[i]) + grav[i] + damping[dof_adr[i]] * qd[i];
                if !t.is_finite() {
                    return Err(Error::State(format!(
                        "the plant's torque on joint {} is not finite at q = {q:?}",
                        i + 1
                    )));
                }
                out.push(t);
            }
        }
        Ok(out)
    }
}
