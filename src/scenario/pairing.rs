//! How a scenario fits its plant: the nominal joints paired with the plant's, and the start
//! pose and the reference checked against the plant's joint ranges.

use crate::dynamics::pairing::{pair_joints, Joints, Pairing};
use crate::dynamics::{Mimic, UrdfModel};
use crate::reference::Trajectory;
use crate::sim::{MujocoPlant, Plant};
use crate::util::error::Result;
use crate::util::validate::{self, show};

use super::cfg;

/// The one rule pairing a nominal tree's joints with a plant's (`[arm] joint_map`, equal
/// names, position), shared by `run` and `model`: the plant's controlled joints, its joint
/// tree and the positions its joints are held at.
pub fn pair_with_plant(
    full: &UrdfModel,
    mimics: &[Mimic],
    plant: &MujocoPlant,
    map: &std::collections::BTreeMap<String, String>,
) -> Result<Pairing> {
    let all = plant.all_joints();
    let controlled: Vec<usize> = plant
        .joint_names()
        .iter()
        .filter_map(|n| all.iter().position(|(a, _, _)| a == n))
        .collect();
    pair_tables(full, mimics, &all, &controlled, map)
}

/// [`pair_with_plant`] on a plant's joint table: (name, joint above, held position) per
/// joint, and the controlled ones among them.
pub fn pair_tables(
    full: &UrdfModel,
    mimics: &[Mimic],
    all: &[(String, Option<usize>, f64)],
    controlled: &[usize],
    map: &std::collections::BTreeMap<String, String>,
) -> Result<Pairing> {
    let nom_names: Vec<String> = full.bodies.iter().map(|b| b.joint.clone()).collect();
    let nom_parent: Vec<Option<usize>> = full.bodies.iter().map(|b| b.parent).collect();
    let pl_names: Vec<String> = all.iter().map(|(n, _, _)| n.clone()).collect();
    let pl_parent: Vec<Option<usize>> = all.iter().map(|(_, p, _)| *p).collect();
    let values: Vec<f64> = all.iter().map(|(_, _, v)| *v).collect();
    let pairing = pair_joints(
        Joints {
            names: &nom_names,
            parent: &nom_parent,
        },
        Joints {
            names: &pl_names,
            parent: &pl_parent,
        },
        controlled,
        &values,
        mimics,
        map,
    )?;
    if let Some(r) = pairing.rows.iter().find(|r| r.matched == "unpaired") {
        return Err(cfg(format!(
            "the nominal model has {} joints but plant.model has {}: nominal joint '{}' has no \
             plant joint to pair with (name it in [arm] joint_map)",
            full.dof(),
            all.len(),
            r.nominal
        )));
    }
    Ok(pairing)
}

/// A start pose (`[initial] q`, or the keyframe it names) outside a joint's range (the model
/// file's) is refused, naming the joint, the value and the range; unlimited joints are not
/// checked.
pub(super) fn check_start_in_range(key: &str, q: &[f64], plant: &MujocoPlant) -> Result<()> {
    for (j, r) in plant.joint_ranges().iter().enumerate() {
        let Some((lo, hi)) = r else { continue };
        if q[j] < lo - validate::START_RANGE_TOLERANCE
            || q[j] > hi + validate::START_RANGE_TOLERANCE
        {
            return Err(cfg(format!(
                "{key}: joint {} ({}) starts at {}, outside its range [{lo}, {hi}] in {}",
                j + 1,
                plant.joint_names()[j],
                show(q[j]),
                plant.path().display()
            )));
        }
    }
    Ok(())
}

/// A reference that leaves a joint's range (the model file's) is refused, naming the joint
/// and the time.
pub(super) fn check_ranges(
    reference: &dyn Trajectory,
    plant: &MujocoPlant,
    duration: f64,
) -> Result<()> {
    let n = plant.dof();
    let ranges = plant.joint_ranges();
    let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for k in 0..=1000 {
        let t = duration * k as f64 / 1000.0;
        reference.eval(t, &mut q, &mut qd, &mut qdd);
        for (j, r) in ranges.iter().enumerate() {
            if let Some((lo, hi)) = r {
                if q[j] < *lo || q[j] > *hi {
                    return Err(cfg(format!(
                        "reference: joint {} ({}) reaches {:.4} at t = {t} s, outside its range [{lo}, {hi}] in {}",
                        j + 1,
                        plant.joint_names()[j],
                        q[j],
                        plant.path().display()
                    )));
                }
            }
        }
    }
    Ok(())
}
