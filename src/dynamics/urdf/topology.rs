//! The URDF's links and joints walked as a tree: the moving joints, the bodies they carry and
//! the mimic joints.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Vector3};

use crate::util::error::Result;

use super::{link_inertial, pose, urdf_err, Body, Inertial, JointKind, Mimic};

/// The links and joints of a URDF as a tree: names unique, every joint's links present, one
/// parent per link, one root.
pub(super) struct Topology<'a> {
    links: HashMap<&'a str, &'a urdf_rs::Link>,
    children: HashMap<&'a str, Vec<&'a urdf_rs::Joint>>,
    pub(super) root: &'a str,
}

impl<'a> Topology<'a> {
    pub(super) fn read(robot: &'a urdf_rs::Robot, path: &Path) -> Result<Self> {
        if robot.links.is_empty() {
            return Err(urdf_err(path, "the robot has no links"));
        }
        let mut links: HashMap<&str, &urdf_rs::Link> = HashMap::new();
        for l in &robot.links {
            if links.insert(l.name.as_str(), l).is_some() {
                return Err(urdf_err(path, format!("two links are named '{}'", l.name)));
            }
        }
        let mut joint_names = std::collections::HashSet::new();
        for j in &robot.joints {
            if !joint_names.insert(j.name.as_str()) {
                return Err(urdf_err(path, format!("two joints are named '{}'", j.name)));
            }
        }
        let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
        let mut has_parent: HashMap<&str, &str> = HashMap::new();
        for j in &robot.joints {
            for end in [&j.parent.link, &j.child.link] {
                if !links.contains_key(end.as_str()) {
                    return Err(urdf_err(
                        path,
                        format!(
                            "joint '{}' names link '{}', which does not exist",
                            j.name, end
                        ),
                    ));
                }
            }
            if let Some(prev) = has_parent.insert(j.child.link.as_str(), j.name.as_str()) {
                return Err(urdf_err(
                    path,
                    format!(
                        "link '{}' is the child of two joints ('{}' and '{}')",
                        j.child.link, prev, j.name
                    ),
                ));
            }
            children.entry(j.parent.link.as_str()).or_default().push(j);
        }
        let roots: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !has_parent.contains_key(n))
            .collect();
        if roots.len() != 1 {
            return Err(urdf_err(
                path,
                format!(
                    "expected exactly one root link, found {}: {:?}",
                    roots.len(),
                    roots
                ),
            ));
        }
        Ok(Topology {
            links,
            children,
            root: roots[0],
        })
    }
}

/// A moving joint's kind, unit axis, damping and friction.
type MovingJoint = (JointKind, Vector3<f64>, f64, f64);

/// The moving joint `j`, or `None` for a fixed joint.
fn moving_joint(j: &urdf_rs::Joint, path: &Path) -> Result<Option<MovingJoint>> {
    let kind = match j.joint_type {
        urdf_rs::JointType::Fixed => return Ok(None),
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => JointKind::Revolute,
        urdf_rs::JointType::Prismatic => JointKind::Prismatic,
        ref other => {
            return Err(urdf_err(
                path,
                format!(
                    "joint '{}' has type {:?}, which is not supported",
                    j.name, other
                ),
            ))
        }
    };
    let a = Vector3::from(j.axis.xyz.0);
    let norm = a.norm();
    if !norm.is_finite() || norm < 1e-12 {
        return Err(urdf_err(
            path,
            format!("joint '{}' has a zero or non-finite axis", j.name),
        ));
    }
    let (damping, friction) = j
        .dynamics
        .as_ref()
        .map(|d| (d.damping, d.friction))
        .unwrap_or((0.0, 0.0));
    for (key, v) in [("damping", damping), ("friction", friction)] {
        if !v.is_finite() || v < 0.0 {
            return Err(urdf_err(
                path,
                format!(
                    "joint '{}': {key} {v} must be a non-negative number",
                    j.name
                ),
            ));
        }
    }
    Ok(Some((kind, a / norm, damping, friction)))
}

/// A link still to visit: its name, its moving ancestor, the pose of its frame in the
/// ancestor's frame, its depth, and the moving joint that attaches it (a new body).
type Pending<'a> = (
    &'a str,
    Option<usize>,
    Isometry3<f64>,
    usize,
    Option<(&'a urdf_rs::Joint, MovingJoint)>,
);

/// Walks the tree from the root depth first (children in file order, so the bodies come in
/// the order MuJoCo numbers them), merging fixed children into their moving ancestor.
/// Returns the bodies (inertials not yet set), their merged inertials and the links visited.
pub(super) fn walk(
    robot: &urdf_rs::Robot,
    topo: &Topology,
    path: &Path,
) -> Result<(Vec<Body>, Vec<Inertial>, usize)> {
    let mut bodies: Vec<Body> = Vec::new();
    let mut inertials: Vec<Inertial> = Vec::new();
    let mut stack: Vec<Pending> = vec![(topo.root, None, Isometry3::identity(), 0, None)];
    let mut visited = 0usize;
    while let Some((name, mut anc, mut t, depth, joint)) = stack.pop() {
        visited += 1;
        if depth > robot.links.len() {
            return Err(urdf_err(path, "the joints form a cycle"));
        }
        if let Some((j, (kind, axis, damping, friction))) = joint {
            bodies.push(Body {
                name: j.child.link.clone(),
                joint: j.name.clone(),
                kind,
                parent: anc,
                origin: t,
                axis,
                mass: 0.0,
                com: Vector3::zeros(),
                inertia: Matrix3::zeros(),
                damping,
                armature: 0.0,
                friction,
            });
            inertials.push(Inertial::zero());
            anc = Some(bodies.len() - 1);
            t = Isometry3::identity();
        }
        let inl = link_inertial(path, topo.links[name])?;
        if let Some(a) = anc {
            inertials[a].add(&inl, &t);
        }
        let kids = topo.children.get(name).map(|v| v.as_slice()).unwrap_or(&[]);
        for j in kids.iter().rev() {
            let origin = t * pose(&j.origin);
            let moving = moving_joint(j, path)?.map(|m| (*j, m));
            stack.push((j.child.link.as_str(), anc, origin, depth + 1, moving));
        }
    }
    Ok((bodies, inertials, visited))
}

/// The mimic joints, as body indices: each follows a moving joint with finite factors.
pub(super) fn mimics(robot: &urdf_rs::Robot, bodies: &[Body], path: &Path) -> Result<Vec<Mimic>> {
    let index = |name: &str| bodies.iter().position(|b| b.joint == name);
    let mut out = Vec::new();
    for j in &robot.joints {
        let Some(m) = &j.mimic else { continue };
        let Some(joint) = index(&j.name) else {
            continue; // a fixed joint's mimic changes nothing
        };
        let Some(of) = index(&m.joint) else {
            return Err(urdf_err(
                path,
                format!(
                    "joint '{}' mimics '{}', which is not a moving joint of the robot",
                    j.name, m.joint
                ),
            ));
        };
        let (multiplier, offset) = (m.multiplier.unwrap_or(1.0), m.offset.unwrap_or(0.0));
        if !multiplier.is_finite() || !offset.is_finite() {
            return Err(urdf_err(
                path,
                format!(
                    "joint '{}': mimic multiplier and offset must be finite",
                    j.name
                ),
            ));
        }
        if of == joint {
            return Err(urdf_err(path, format!("joint '{}' mimics itself", j.name)));
        }
        out.push(Mimic {
            joint,
            of,
            multiplier,
            offset,
        });
    }
    for m in &out {
        if out.iter().any(|o| o.joint == m.of) {
            return Err(urdf_err(
                path,
                format!(
                    "joint '{}' mimics '{}', which is itself a mimic joint",
                    bodies[m.joint].joint, bodies[m.of].joint
                ),
            ));
        }
    }
    Ok(out)
}
