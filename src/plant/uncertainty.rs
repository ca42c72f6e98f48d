//! What `bound = "derived"` is derived from: the range of every uncertain parameter of the
//! plant, between the nominal model's value and the compiled plant's
//! (docs/control.md#derived-bound), and the plant's own rigid-body torque along a run for the
//! Eq. 19 check.

use mujoco_rs::prelude::*;

use super::mujoco::{body_inertia_matrix, MujocoPlant};
use super::Plant;
use crate::config::controller::{
    BoundSpec, ControllerConfig, DerivedBody, DerivedJoint, DerivedRecord,
};
use crate::config::scenario::ScenarioConfig;
use crate::dynamics::{ChainModel, GRAVITY};
use crate::error::{Error, Result};

fn refuse(what: String) -> Error {
    Error::Config(format!(
        "bound = \"derived\": {what}; the derived bound covers mass and inertia scales, joint \
         damping, armature, friction loss and disturbances (give coefficients {{ d0, d1, d2 }} instead)"
    ))
}

/// `[min(a, b), max(a, b)]`.
fn between(a: f64, b: f64) -> [f64; 2] {
    [a.min(b), a.max(b)]
}

/// The ranges of the uncertain parameters of `plant` against the nominal chain: per body the
/// mass and rotational-inertia scales (compiled plant / nominal, with 1), per joint the true
/// damping and armature (with the nominal's), the friction loss and the largest disturbance.
/// Refuses what the bound does not cover: a shifted centre of mass, a payload, another
/// gravity, an inertia that is not a multiple of the nominal's.
pub fn derived_record(plant: &MujocoPlant, chain: &ChainModel) -> Result<DerivedRecord> {
    let p = &plant.config().perturbation;
    if p.payload.is_some() {
        return Err(refuse("plant.perturbation.payload is declared".into()));
    }
    let m = plant.model();
    let g = m.opt().gravity;
    if g[0] != 0.0 || g[1] != 0.0 || (g[2] + GRAVITY).abs() > 1e-12 {
        return Err(refuse(format!(
            "the plant's gravity {g:?} is not the nominal (0, 0, -{GRAVITY})"
        )));
    }
    let compiled = plant.compiled_values();
    let mut rec = DerivedRecord::default();
    for (index, b) in chain.bodies.iter().enumerate() {
        let Some(id) = plant.body_index(&b.name) else {
            return Err(refuse(format!(
                "body '{}' of the nominal model is not in the plant",
                b.name
            )));
        };
        let com = m.body_ipos()[id];
        if (0..3).any(|a| (com[a] - b.com[a]).abs() > 1e-9) {
            return Err(refuse(format!(
                "the centre of mass of body '{}' differs from the nominal ({com:?} vs {:?} m)",
                b.name,
                b.com.as_slice()
            )));
        }
        let mass = compiled.body_mass[id];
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
        if mass_scale != 1.0 || inertia_scale != 1.0 {
            rec.bodies.push(DerivedBody {
                body: b.name.clone(),
                index,
                mass_scale: between(1.0, mass_scale),
                inertia_scale: between(1.0, inertia_scale),
            });
        }
    }
    let xi = plant.disturbance().bound(plant.dof());
    for (j, b) in chain.bodies.iter().enumerate() {
        let d = plant.dof_addresses()[j];
        rec.joints.push(DerivedJoint {
            joint: b.joint.clone(),
            damping: between(b.damping, compiled.dof_damping[d]),
            armature: between(b.armature, compiled.dof_armature[d]),
            frictionloss: compiled.dof_frictionloss[d],
            disturbance: xi[j],
        });
    }
    Ok(rec)
}

/// The derived ranges a controller declaration needs (`None` unless it declares
/// `bound = "derived"`).
pub fn derived_inputs(
    c: &ControllerConfig,
    plant: &MujocoPlant,
    chain: &ChainModel,
) -> Result<Option<DerivedRecord>> {
    match c {
        ControllerConfig::Pdr {
            bound: BoundSpec::Derived(_),
            ..
        }
        | ControllerConfig::Pdrf {
            bound: BoundSpec::Derived(_),
            ..
        } => derived_record(plant, chain).map(Some).map_err(|e| match e {
            Error::Config(m) => Error::Config(format!("controller '{}': {m}", c.name())),
            other => other,
        }),
        _ => Ok(None),
    }
}

/// Writes what was derived into every `bound = "derived"` of a resolved scenario.
pub fn record_derived(
    cfg: &mut ScenarioConfig,
    plant: &MujocoPlant,
    chain: &ChainModel,
) -> Result<()> {
    for c in cfg.controllers.iter_mut() {
        if let ControllerConfig::Pdr { bound, .. } | ControllerConfig::Pdrf { bound, .. } = c {
            if let BoundSpec::Derived(r) = bound {
                *r = Some(derived_record(plant, chain)?);
            }
        }
    }
    Ok(())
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
