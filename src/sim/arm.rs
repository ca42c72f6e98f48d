//! The controlled joints of a MuJoCo model: every joint as a tree, the selection of the arm
//! (`[arm] joints`, or by default all moving joints when they form one chain), the actuators
//! of the controlled joints switched off (the others keep holding their `ctrl`), and the
//! couplings (tendons, joint equalities) a controlled joint may not take part in.

use std::path::Path;

use mujoco_rs::mujoco_c::{mjtBias, mjtEq, mjtJoint, mjtTrn, mjtWrap};
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::MjtObjBase;

use super::plant::name_of;
use crate::dynamics::reduce::{chains_of, describe_chains, is_chain};
use crate::util::error::{Error, Result};

/// The actuator group the switched-off actuators are moved to (MuJoCo disables actuator
/// groups 0..=30 through `opt.disableactuator`).
const OFF_GROUP: i32 = 30;

/// Every joint of a compiled model, in MuJoCo's (depth-first) order.
#[derive(Debug, Clone)]
pub(crate) struct JointTable {
    pub names: Vec<String>,
    /// The joint just above each joint: the previous joint of its body, else the last joint
    /// of the nearest ancestor body that has joints (`None`: under the world).
    pub parent: Vec<Option<usize>>,
    pub qpos_adr: Vec<usize>,
    pub dof_adr: Vec<usize>,
    /// Hinge or slide (one position, one velocity).
    pub simple: Vec<bool>,
    /// What each joint is (`hinge`, `slide`, `ball`, `free`), for messages.
    pub kind: Vec<&'static str>,
}

impl JointTable {
    pub fn read(m: &MjModel) -> Self {
        let njnt = m.njnt() as usize;
        let mut t = JointTable {
            names: Vec::with_capacity(njnt),
            parent: Vec::with_capacity(njnt),
            qpos_adr: Vec::with_capacity(njnt),
            dof_adr: Vec::with_capacity(njnt),
            simple: Vec::with_capacity(njnt),
            kind: Vec::with_capacity(njnt),
        };
        for j in 0..njnt {
            let name = name_of(m, MjtObjBase::mjOBJ_JOINT, j);
            t.names.push(if name.is_empty() {
                format!("joint{}", j + 1)
            } else {
                name
            });
            let b = m.jnt_bodyid()[j] as usize;
            let parent = if j as i32 > m.body_jntadr()[b] {
                Some(j - 1)
            } else {
                let mut a = m.body_parentid()[b] as usize;
                loop {
                    if a == 0 {
                        break None;
                    }
                    if m.body_jntnum()[a] > 0 {
                        break Some((m.body_jntadr()[a] + m.body_jntnum()[a] - 1) as usize);
                    }
                    a = m.body_parentid()[a] as usize;
                }
            };
            t.parent.push(parent);
            t.qpos_adr.push(m.jnt_qposadr()[j] as usize);
            t.dof_adr.push(m.jnt_dofadr()[j] as usize);
            t.simple.push(matches!(
                m.jnt_type()[j],
                mjtJoint::mjJNT_HINGE | mjtJoint::mjJNT_SLIDE
            ));
            t.kind.push(match m.jnt_type()[j] {
                mjtJoint::mjJNT_HINGE => "hinge",
                mjtJoint::mjJNT_SLIDE => "slide",
                mjtJoint::mjJNT_BALL => "ball",
                _ => "free",
            });
        }
        t
    }

    fn chains_text(&self) -> String {
        let names: Vec<Vec<String>> = chains_of(&self.parent)
            .into_iter()
            .map(|c| c.into_iter().map(|i| self.names[i].clone()).collect())
            .collect();
        describe_chains(&names)
    }

    /// Every joint, in any tree, when all are hinges or slides.
    pub(crate) fn select_all(&self, path: &Path) -> Result<Vec<usize>> {
        if let Some(j) = self.simple.iter().position(|s| !s) {
            return Err(Error::Model(format!(
                "{}: joint '{}' is a {} joint; only hinge and slide joints are supported",
                path.display(),
                self.names[j],
                self.kind[j]
            )));
        }
        if self.names.is_empty() {
            return Err(Error::Model(format!("{} has no joints", path.display())));
        }
        Ok((0..self.names.len()).collect())
    }

    /// The controlled joints (indices, root first): `wanted` (names), or all joints when
    /// they form one chain of hinges and slides. They must form one serial chain from the
    /// root with no uncontrolled joint between them.
    pub fn select(&self, wanted: &[String], path: &Path) -> Result<Vec<usize>> {
        if self.names.is_empty() {
            return Err(Error::Model(format!("{} has no joints", path.display())));
        }
        if wanted.is_empty() {
            if let Some(j) = self.simple.iter().position(|s| !s) {
                // A ball or free joint is not a branch: name it as what it is.
                return Err(Error::Config(format!(
                    "arm: joint '{}' of {} is a {} joint, which cannot be controlled; give [arm] \
                     joints = [...] naming hinge and slide joints only; chains from the root: {}",
                    self.names[j],
                    path.display(),
                    self.kind[j],
                    self.chains_text()
                )));
            }
            if is_chain(&self.parent) {
                return Ok((0..self.names.len()).collect());
            }
            return Err(Error::Config(format!(
                "arm: the moving joints of {} form a tree; give [arm] joints = [...]; chains from the root: {}",
                path.display(),
                self.chains_text()
            )));
        }
        let mut out: Vec<usize> = Vec::with_capacity(wanted.len());
        for (k, w) in wanted.iter().enumerate() {
            let Some(j) = self.names.iter().position(|n| n == w) else {
                return Err(Error::Config(format!(
                    "arm.joints[{k}] = '{w}': {} has no such joint (it has: {})",
                    path.display(),
                    self.names.join(", ")
                )));
            };
            if out.contains(&j) {
                return Err(Error::Config(format!("arm.joints: '{w}' is given twice")));
            }
            if !self.simple[j] {
                return Err(Error::Model(format!(
                    "arm.joints[{k}] = '{w}': it is a {} joint; only hinge and slide joints can be \
                     controlled",
                    self.kind[j]
                )));
            }
            let expected = out.last().copied();
            if self.parent[j] != expected {
                let why = match (self.parent[j], expected) {
                    (None, Some(e)) => format!("it does not hang under '{}'", self.names[e]),
                    (Some(p), None) => format!(
                        "joint '{}' above it is not controlled (the chain must start at the root)",
                        self.names[p]
                    ),
                    (Some(p), Some(e)) if self.is_above(e, p) => format!(
                        "joint '{}' between '{}' and it is not controlled",
                        self.names[p], self.names[e]
                    ),
                    (_, Some(e)) => format!("it does not hang under '{}'", self.names[e]),
                    (None, None) => unreachable!(),
                };
                return Err(Error::Config(format!(
                    "arm.joints: the controlled joints must form one serial chain from the root, \
                     given root first; joint '{w}' breaks it: {why}"
                )));
            }
            out.push(j);
        }
        Ok(out)
    }

    /// Whether joint `a` is an ancestor of joint `b`.
    fn is_above(&self, a: usize, b: usize) -> bool {
        let mut cur = self.parent[b];
        while let Some(p) = cur {
            if p == a {
                return true;
            }
            cur = self.parent[p];
        }
        false
    }
}

/// The joints of fixed tendon `t` (joint wraps).
fn tendon_joints(m: &MjModel, t: usize) -> Vec<usize> {
    let (adr, num) = (m.tendon_adr()[t] as usize, m.tendon_num()[t] as usize);
    (adr..adr + num)
        .filter(|&w| m.wrap_type()[w] == mjtWrap::mjWRAP_JOINT)
        .map(|w| m.wrap_objid()[w] as usize)
        .collect()
}

/// Refuses tendons and joint or tendon equalities that involve a controlled joint (the
/// nominal model knows nothing of them); those on uncontrolled joints are accepted.
pub(crate) fn check_couplings(m: &MjModel, table: &JointTable, controlled: &[usize]) -> Result<()> {
    let ctrl = |j: usize| controlled.contains(&j);
    for t in 0..m.ntendon() as usize {
        if let Some(&j) = tendon_joints(m, t).iter().find(|&&j| ctrl(j)) {
            return Err(Error::Model(format!(
                "tendon '{}' couples controlled joint '{}': tendons are accepted on uncontrolled joints only",
                name_of(m, MjtObjBase::mjOBJ_TENDON, t),
                table.names[j]
            )));
        }
    }
    for e in 0..m.neq() as usize {
        if m.eq_type()[e] != mjtEq::mjEQ_JOINT {
            continue;
        }
        let (a, b) = (m.eq_obj1id()[e], m.eq_obj2id()[e]);
        if let Some(j) = [a, b]
            .into_iter()
            .filter(|&x| x >= 0)
            .map(|x| x as usize)
            .find(|&x| ctrl(x))
        {
            return Err(Error::Model(format!(
                "joint equality '{}' constrains controlled joint '{}': equalities are accepted on uncontrolled joints only",
                name_of(m, MjtObjBase::mjOBJ_EQUALITY, e),
                table.names[j]
            )));
        }
    }
    Ok(())
}

/// The plant drives the controlled joints by torque: their actuators (on the joint, or on a
/// tendon through it) are switched off, with a notice naming the servos among them. Every
/// other actuator keeps working (a gripper's servo holds its `ctrl`).
pub(crate) fn switch_off_actuators(
    m: &mut MjModel,
    controlled: &[usize],
    notices: &mut Vec<String>,
) {
    let mut servos = Vec::new();
    let mut off = Vec::new();
    for a in 0..m.nactuator() as usize {
        let id = m.actuator_trnid()[a][0];
        let drives = id >= 0
            && match m.actuator_trntype()[a] {
                mjtTrn::mjTRN_JOINT => controlled.contains(&(id as usize)),
                mjtTrn::mjTRN_TENDON => tendon_joints(m, id as usize)
                    .iter()
                    .any(|j| controlled.contains(j)),
                _ => false,
            };
        if drives {
            off.push(a);
            if m.actuator_biastype()[a] != mjtBias::mjBIAS_NONE {
                servos.push(name_of(m, MjtObjBase::mjOBJ_ACTUATOR, a));
            }
        }
    }
    for a in off {
        m.actuator_group_mut()[a] = OFF_GROUP;
    }
    if !servos.is_empty() {
        notices.push(format!(
            "the model's position/velocity servo actuators on the controlled joints ({}) were \
             switched off; those joints are driven by torque",
            servos.join(", ")
        ));
    }
    m.opt_mut().disableactuator |= 1 << OFF_GROUP;
}
