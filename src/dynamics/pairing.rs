//! Pairing the nominal model's joints with the plant's, for `run` and `model` alike.
//!
//! The rule: the pairs of `[arm] joint_map` (nominal name -> plant name) first; then equal
//! names; then by position in the tree: the controlled chain joint by joint from the root
//! (the one unpaired nominal joint under the previous pair's nominal joint), and the
//! remaining joints in depth-first order when both sides have as many left. The controlled
//! plant joints must all be paired, with nominal joints that form one serial chain from the
//! root and are no mimic joints. Every uncontrolled nominal joint gets the value it is fixed
//! at: its mimicked value for a mimic joint, else its plant joint's initial position (a
//! joint left unpaired is marked `unpaired`; the scenario refuses it).

use std::collections::BTreeMap;

use super::urdf::Mimic;
use crate::config::scenario::JointPair;
use crate::util::error::Result;
use crate::util::validate::config as cfg;

/// One side's joints: names, the joint above each (`None`: the world), in depth-first order.
#[derive(Debug, Clone, Copy)]
pub struct Joints<'a> {
    pub names: &'a [String],
    pub parent: &'a [Option<usize>],
}

/// The result of pairing.
#[derive(Debug, Clone)]
pub struct Pairing {
    /// The nominal joint of each controlled plant joint, in the controlled order.
    pub kept: Vec<usize>,
    /// One value per nominal joint: where an uncontrolled joint is fixed (kept joints: 0).
    pub fixed: Vec<f64>,
    /// The table, one row per nominal joint.
    pub rows: Vec<JointPair>,
}

impl Pairing {
    /// Whether any controlled pair was matched otherwise than by equal names.
    pub fn renamed(&self) -> bool {
        self.rows
            .iter()
            .any(|r| r.controlled && r.matched != "name")
    }

    /// The table as text: nominal joint, plant joint, how matched.
    pub fn table(&self) -> String {
        let w = self
            .rows
            .iter()
            .map(|r| r.nominal.len())
            .max()
            .unwrap_or(0)
            .max(13);
        let mut out = format!(
            "{:<w$}  {:<24}  how matched\n",
            "nominal joint", "plant joint"
        );
        for r in &self.rows {
            let plant = if r.plant.is_empty() { "-" } else { &r.plant };
            let how = match r.value {
                Some(v) if !r.controlled => format!("{}, fixed at {v}", r.matched),
                _ => r.matched.clone(),
            };
            out.push_str(&format!("{:<w$}  {plant:<24}  {how}\n", r.nominal));
        }
        out
    }
}

/// Checks the map against both sides: names that exist, one-to-one.
fn check_map(map: &BTreeMap<String, String>, nom: Joints, plant: Joints) -> Result<()> {
    let mut seen: BTreeMap<&str, &str> = BTreeMap::new();
    for (n, p) in map {
        if !nom.names.contains(n) {
            return Err(cfg(format!(
                "arm.joint_map: nominal joint '{n}' does not exist (the nominal model has: {})",
                nom.names.join(", ")
            )));
        }
        if !plant.names.contains(p) {
            return Err(cfg(format!(
                "arm.joint_map: {n} = '{p}': the plant has no joint '{p}' (it has: {})",
                plant.names.join(", ")
            )));
        }
        if let Some(other) = seen.insert(p, n) {
            return Err(cfg(format!(
                "arm.joint_map is not one-to-one: nominal joints '{other}' and '{n}' both map to plant joint '{p}'"
            )));
        }
    }
    Ok(())
}

/// Pairs the nominal joints `nom` with the plant joints `plant`, of which `controlled` (plant
/// indices, root first) are driven; `mimics` are the nominal mimic joints and `plant_value`
/// the initial position of each plant joint.
pub(crate) fn pair_joints(
    nom: Joints,
    plant: Joints,
    controlled: &[usize],
    plant_value: &[f64],
    mimics: &[Mimic],
    map: &BTreeMap<String, String>,
) -> Result<Pairing> {
    check_map(map, nom, plant)?;
    let (nn, np) = (nom.names.len(), plant.names.len());
    // partner[i]: plant joint of nominal joint i, and how.
    let mut partner: Vec<Option<(usize, &str)>> = vec![None; nn];
    let mut taken = vec![false; np];
    for (n, p) in map {
        let i = nom.names.iter().position(|x| x == n).unwrap_or(0);
        let j = plant.names.iter().position(|x| x == p).unwrap_or(0);
        partner[i] = Some((j, "map"));
        taken[j] = true;
    }
    for (slot, name) in partner.iter_mut().zip(nom.names) {
        if slot.is_some() {
            continue;
        }
        if let Some(j) = plant.names.iter().position(|x| x == name) {
            if !taken[j] {
                *slot = Some((j, "name"));
                taken[j] = true;
            }
        }
    }
    let kept = pair_chain(nom, plant, controlled, &mut partner, &mut taken)?;
    pair_rest(nn, np, &mut partner, &mut taken);
    for &k in &kept {
        if let Some(m) = mimics.iter().find(|m| m.joint == k) {
            return Err(cfg(format!(
                "arm: nominal joint '{}' is a mimic joint (of '{}') and cannot be controlled",
                nom.names[k], nom.names[m.of]
            )));
        }
    }
    let fixed = fixed_values(nom, &kept, &partner, plant_value, mimics)?;
    let rows = (0..nn)
        .map(|i| {
            let ctrl = kept.contains(&i);
            let mimic = mimics.iter().find(|m| m.joint == i);
            JointPair {
                nominal: nom.names[i].clone(),
                plant: partner[i].map_or(String::new(), |(j, _)| plant.names[j].clone()),
                matched: match (partner[i], mimic) {
                    (_, Some(m)) if !ctrl => format!("mimic of {}", nom.names[m.of]),
                    (Some((_, how)), _) => how.to_string(),
                    (None, _) => "unpaired".into(),
                },
                controlled: ctrl,
                value: (!ctrl).then_some(fixed[i]),
            }
        })
        .collect();
    Ok(Pairing { kept, fixed, rows })
}

/// The controlled chain, joint by joint: a joint already paired keeps its partner, else the
/// one unpaired nominal joint under the previous partner is taken. The partners must form
/// a serial chain from the root in the nominal tree.
fn pair_chain(
    nom: Joints,
    plant: Joints,
    controlled: &[usize],
    partner: &mut [Option<(usize, &str)>],
    taken: &mut [bool],
) -> Result<Vec<usize>> {
    let mut kept: Vec<usize> = Vec::with_capacity(controlled.len());
    for &c in controlled {
        let prev = kept.last().copied();
        let i = match partner.iter().position(|p| p.is_some_and(|(j, _)| j == c)) {
            Some(i) => i,
            None => {
                let cands: Vec<usize> = (0..nom.names.len())
                    .filter(|&i| nom.parent[i] == prev && partner[i].is_none())
                    .collect();
                let [i] = cands[..] else {
                    let under =
                        prev.map_or("the root".to_string(), |p| format!("'{}'", nom.names[p]));
                    let names: Vec<&str> = cands.iter().map(|&i| nom.names[i].as_str()).collect();
                    if names.is_empty() {
                        return Err(cfg(format!(
                            "arm: cannot pair plant joint '{}' by position: no unpaired joint of the nominal model is left under {under}; give [arm] joint_map = {{ NOMINAL = \"{}\" }} naming its partner, or leave it out of [arm] joints",
                            plant.names[c],
                            plant.names[c]
                        )));
                    }
                    return Err(cfg(format!(
                        "arm: cannot pair plant joint '{}' by position: the nominal model has {} unpaired joints under {under} ({}); give [arm] joint_map = {{ NOMINAL = \"{}\" }}",
                        plant.names[c],
                        cands.len(),
                        names.join(", "),
                        plant.names[c]
                    )));
                };
                partner[i] = Some((c, "position"));
                taken[c] = true;
                i
            }
        };
        if nom.parent[i] != prev {
            let above = prev.map_or("the root".to_string(), |p| format!("'{}'", nom.names[p]));
            return Err(cfg(format!(
                "arm: the controlled joints must form one serial chain from the root in the nominal model too; nominal joint '{}' (plant '{}') does not hang directly under {above}",
                nom.names[i], plant.names[c]
            )));
        }
        kept.push(i);
    }
    Ok(kept)
}

/// The remaining joints by depth-first position, when both sides have as many left.
fn pair_rest(nn: usize, np: usize, partner: &mut [Option<(usize, &str)>], taken: &mut [bool]) {
    let free_nom: Vec<usize> = (0..nn).filter(|&i| partner[i].is_none()).collect();
    let free_plant: Vec<usize> = (0..np).filter(|&j| !taken[j]).collect();
    if free_nom.len() == free_plant.len() {
        for (&i, &j) in free_nom.iter().zip(&free_plant) {
            partner[i] = Some((j, "position"));
            taken[j] = true;
        }
    }
}

/// Where each uncontrolled nominal joint is fixed.
fn fixed_values(
    nom: Joints,
    kept: &[usize],
    partner: &[Option<(usize, &str)>],
    plant_value: &[f64],
    mimics: &[Mimic],
) -> Result<Vec<f64>> {
    let mut fixed: Vec<f64> = (0..nom.names.len())
        .map(|i| match partner[i] {
            Some((j, _)) if !kept.contains(&i) => plant_value.get(j).copied().unwrap_or(0.0),
            _ => 0.0,
        })
        .collect();
    for m in mimics {
        if kept.contains(&m.of) {
            return Err(cfg(format!(
                "arm: nominal joint '{}' mimics controlled joint '{}'; a joint that moves with a \
                 controlled one cannot be fixed (control it neither, or give it its own joint)",
                nom.names[m.joint], nom.names[m.of]
            )));
        }
        fixed[m.joint] = m.multiplier * fixed[m.of] + m.offset;
    }
    Ok(fixed)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn names_then_position_then_map() {
        let nom_names = s(&["a1", "a2", "f1", "f2"]);
        let nom_par = [None, Some(0), Some(1), Some(1)];
        let pl_names = s(&["j1", "j2", "left", "right"]);
        let pl_par = [None, Some(0), Some(1), Some(1)];
        let nom = Joints {
            names: &nom_names,
            parent: &nom_par,
        };
        let pl = Joints {
            names: &pl_names,
            parent: &pl_par,
        };
        let mimic = [Mimic {
            joint: 3,
            of: 2,
            multiplier: -1.0,
            offset: 0.01,
        }];
        let p = pair_joints(
            nom,
            pl,
            &[0, 1],
            &[0.0, 0.0, 0.02, 0.03],
            &mimic,
            &BTreeMap::new(),
        )
        .unwrap();
        assert_eq!(p.kept, vec![0, 1]);
        assert_eq!(p.fixed, vec![0.0, 0.0, 0.02, -0.01]);
        assert_eq!(p.rows[0].matched, "position");
        assert_eq!(p.rows[2].plant, "left");
        assert!(p.renamed());
        // The fingers cannot be paired by position as part of the chain.
        let e = pair_joints(nom, pl, &[0, 1, 2], &[0.0; 4], &[], &BTreeMap::new()).unwrap_err();
        assert!(e.to_string().contains("joint_map"), "{e}");
        let mut map = BTreeMap::new();
        map.insert("f1".to_string(), "left".to_string());
        let p = pair_joints(nom, pl, &[0, 1, 2], &[0.0; 4], &[], &map).unwrap();
        assert_eq!(p.kept, vec![0, 1, 2]);
        map.insert("f2".to_string(), "left".to_string());
        let e = pair_joints(nom, pl, &[0, 1], &[0.0; 4], &[], &map).unwrap_err();
        assert!(e.to_string().contains("one-to-one"), "{e}");
        map.clear();
        map.insert("nope".to_string(), "left".to_string());
        assert!(pair_joints(nom, pl, &[0, 1], &[0.0; 4], &[], &map).is_err());
        map.clear();
        map.insert("f1".to_string(), "nope".to_string());
        assert!(pair_joints(nom, pl, &[0, 1], &[0.0; 4], &[], &map).is_err());
        // A controlled mimic joint is refused, naming it.
        map.clear();
        map.insert("f2".to_string(), "left".to_string());
        let e = pair_joints(nom, pl, &[0, 1, 2], &[0.0; 4], &mimic, &map).unwrap_err();
        assert!(e.to_string().contains("'f2' is a mimic joint"), "{e}");
    }
}
