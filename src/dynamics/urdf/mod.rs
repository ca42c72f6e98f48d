//! Reading a URDF into the kinematic tree the nominal dynamics needs.
//!
//! Fixed joints are merged away: a link attached by a fixed joint adds its mass and inertia
//! to the nearest moving ancestor (MuJoCo does the same when it compiles a URDF). The moving
//! joints may form a tree (an arm with a gripper's fingers) and may include mimic joints
//! ([`UrdfModel::read_tree_file`]); which of them the controllers drive is chosen later and
//! the rest are fixed ([`crate::dynamics::reduce`]). [`UrdfModel::from_urdf_file`] wants a
//! serial chain without mimic joints. Revolute, continuous and prismatic joints are
//! accepted, floating, planar and spherical joints are refused with a message.

use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::util::core_error::InertiaProblem;
use crate::util::error::{Error, Result};

mod topology;

use topology::{mimics, walk, Topology};

/// Where a URDF's text really uses xacro: the first `<xacro:...>` element, or the first
/// `${...}` substitution in an attribute value or a text (comments do not count), with its
/// line (from 1). A `xmlns:xacro` declaration alone is not a use: many plain URDFs (Drake's,
/// say) carry it. Text that is not well-formed XML is left to the URDF parser's message.
pub(crate) fn xacro_use(text: &str) -> Option<(String, usize)> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(text);
    let line_at = |at: usize| {
        1 + text.as_bytes()[..at.min(text.len())]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
    };
    loop {
        let before = reader.buffer_position() as usize;
        let ev = reader.read_event().ok()?;
        let after = (reader.buffer_position() as usize).min(text.len());
        let raw = text.get(before..after).unwrap_or("");
        match &ev {
            Event::Eof => return None,
            Event::Start(e) | Event::Empty(e) => {
                let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
                if name.starts_with("xacro:") {
                    let at = before + raw.find('<').unwrap_or(0);
                    return Some((format!("element <{name}>"), line_at(at)));
                }
            }
            Event::Text(_) | Event::CData(_) => {}
            _ => continue,
        }
        if let Some(k) = raw.find("${") {
            let end = raw[k..].find('}').map_or(raw.len(), |e| k + e + 1);
            let sub = crate::util::error::clip(&raw[k..end], 60);
            return Some((format!("substitution {sub}"), line_at(before + k)));
        }
    }
}

/// The message refusing a URDF's text that uses xacro ([`xacro_use`]); `None` when it
/// does not.
pub(crate) fn xacro_refusal(text: &str) -> Option<String> {
    xacro_use(text).map(|(what, line)| {
        format!(
            "uses xacro (the {what} at line {line}): expand it to a URDF first (`xacro FILE > arm.urdf`, from ROS) and give that"
        )
    })
}

/// Kind of a moving joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum JointKind {
    Revolute,
    Prismatic,
}

/// One moving body with its joint: the tree's [`Body`](crate::dynamics::Body), which a URDF
/// fills (fixed children merged in; `armature` 0 unless the scenario's `[nominal] armature`
/// sets it, a URDF having no field for it).
pub use crate::dynamics::tree::Body;

/// A URDF mimic joint: `q[joint] = multiplier * q[of] + offset`.
#[derive(Debug, Clone, PartialEq)]
pub struct Mimic {
    /// Body index of the mimic joint.
    pub joint: usize,
    /// Body index of the joint it follows.
    pub of: usize,
    pub multiplier: f64,
    pub offset: f64,
}

/// A URDF's moving bodies and their joints (a serial chain, or any tree in body order); the
/// MJCF reader gives a nominal model in the same form.
#[derive(Debug, Clone)]
pub struct UrdfModel {
    pub name: String,
    pub bodies: Vec<Body>,
}

fn urdf_err(path: &Path, message: impl Into<String>) -> Error {
    Error::Urdf {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    // URDF: R = Rz(yaw) Ry(pitch) Rx(roll).
    let rot = Rotation3::from_euler_angles(r, pi, ya);
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

/// Checks a rotational inertia: finite, symmetric by construction, principal moments
/// non-negative and obeying the triangle inequality (A + B >= C), as MuJoCo demands. The
/// problem found is typed ([`InertiaProblem`]); callers name the body and the kind of input.
pub(crate) fn check_inertia(i: &Matrix3<f64>) -> std::result::Result<(), InertiaProblem> {
    if i.iter().any(|v| !v.is_finite()) {
        return Err(InertiaProblem::NonFinite);
    }
    let eig = i.symmetric_eigenvalues();
    let mut m = [eig[0], eig[1], eig[2]];
    m.sort_by(f64::total_cmp);
    let scale = m[2].abs().max(1e-12);
    if m[0] < -1e-12 * scale {
        return Err(InertiaProblem::NegativeMoment(m[0]));
    }
    if m[0] + m[1] < m[2] * (1.0 - 1e-9) {
        return Err(InertiaProblem::Triangle(m));
    }
    Ok(())
}

struct Inertial {
    mass: f64,
    com: Vector3<f64>,
    inertia: Matrix3<f64>,
}

impl Inertial {
    fn zero() -> Self {
        Inertial {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        }
    }

    /// Adds `other`, given in a frame whose pose in ours is `t`.
    fn add(&mut self, other: &Inertial, t: &Isometry3<f64>) {
        if other.mass == 0.0 {
            return;
        }
        let r = t.rotation.to_rotation_matrix();
        let c2 = t.transform_point(&other.com.into()).coords;
        let i2 = r.matrix() * other.inertia * r.matrix().transpose();
        let m = self.mass + other.mass;
        let c = (self.com * self.mass + c2 * other.mass) / m;
        let shift = |mass: f64, d: Vector3<f64>| {
            mass * (Matrix3::identity() * d.dot(&d) - d * d.transpose())
        };
        self.inertia =
            self.inertia + shift(self.mass, self.com - c) + i2 + shift(other.mass, c2 - c);
        self.mass = m;
        self.com = c;
    }
}

fn link_inertial(path: &Path, link: &urdf_rs::Link) -> Result<Inertial> {
    let inl = &link.inertial;
    let m = inl.mass.value;
    if !m.is_finite() || m < 0.0 {
        return Err(urdf_err(
            path,
            format!(
                "link '{}': mass {} kg is not a non-negative number",
                link.name, m
            ),
        ));
    }
    let t = &inl.inertia;
    let local = Matrix3::new(
        t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
    );
    check_inertia(&local).map_err(|r| urdf_err(path, format!("link '{}': {r}", link.name)))?;
    let o = pose(&inl.origin);
    let r = o.rotation.to_rotation_matrix();
    Ok(Inertial {
        mass: m,
        com: o.translation.vector,
        inertia: r.matrix() * local * r.matrix().transpose(),
    })
}

/// Refuses a URDF with more links than [`crate::util::fsguard::MAX_BODIES`] or more joints than
/// [`crate::util::fsguard::MAX_JOINTS`] (the `<link>` and `<joint>` children of `<robot>`; those
/// of a `<transmission>` only name joints), counted on the text before anything is parsed
/// into memory: urdf-rs and MuJoCo's importer take gigabytes for 100,000 links. The counting
/// pass holds no more than one element at a time; malformed XML is left to the parser's own
/// message.
pub(crate) fn check_urdf_counts(path: &Path, text: &str) -> Result<()> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(text);
    let (mut depth, mut links, mut joints) = (0usize, 0u64, 0u64);
    loop {
        let (e, open) = match reader.read_event() {
            Ok(Event::Start(e)) => (e, true),
            Ok(Event::Empty(e)) => (e, false),
            Ok(Event::End(_)) => {
                depth = depth.saturating_sub(1);
                continue;
            }
            Ok(Event::Eof) | Err(_) => break,
            Ok(_) => continue,
        };
        if depth == 1 {
            match e.local_name().as_ref() {
                b"link" => links += 1,
                b"joint" => joints += 1,
                _ => {}
            }
        }
        depth += usize::from(open);
    }
    for (n, max, what) in [
        (links, crate::util::fsguard::MAX_BODIES, "links"),
        (joints, crate::util::fsguard::MAX_JOINTS, "joints"),
    ] {
        if n > max {
            return Err(urdf_err(path, format!("{n} {what}; at most {max}")));
        }
    }
    Ok(())
}

impl UrdfModel {
    /// Reads and checks a URDF file whose moving joints form one serial chain without mimic
    /// joints; a tree is refused with the chains it has.
    pub fn from_urdf_file(path: &Path) -> Result<Self> {
        let (chain, mimics) = Self::read_tree_file(path)?;
        chain.require_chain(path, &mimics)?;
        Ok(chain)
    }

    /// Fails unless the moving joints are one serial chain without mimic joints.
    pub(crate) fn require_chain(&self, path: &Path, mimics: &[Mimic]) -> Result<()> {
        if let Some(m) = mimics.first() {
            return Err(urdf_err(
                path,
                format!(
                    "joint '{}' mimics joint '{}': a mimic joint cannot be controlled; give \
                     [arm] joints = [...] without it (it is then fixed at its mimicked value)",
                    self.bodies[m.joint].joint, self.bodies[m.of].joint
                ),
            ));
        }
        let parents: Vec<Option<usize>> = self.bodies.iter().map(|b| b.parent).collect();
        if !crate::dynamics::reduce::is_chain(&parents) {
            return Err(urdf_err(
                path,
                format!(
                    "the moving joints form a tree; give [arm] joints = [...]; chains from the root: {}",
                    self.describe_chains()
                ),
            ));
        }
        Ok(())
    }

    /// The root-to-leaf chains of joint names, in a message.
    pub(crate) fn describe_chains(&self) -> String {
        let bodies = self.tree_bodies();
        let names: Vec<Vec<String>> = crate::dynamics::reduce::chains(&bodies)
            .into_iter()
            .map(|c| c.into_iter().map(|i| bodies[i].joint.clone()).collect())
            .collect();
        crate::dynamics::reduce::describe_chains(&names)
    }

    /// The bodies as plain tree descriptors.
    pub(crate) fn tree_bodies(&self) -> Vec<Body> {
        self.bodies.clone()
    }

    /// A chain model of plain tree descriptors (the inverse of [`UrdfModel::tree_bodies`]).
    pub(crate) fn from_tree_bodies(name: &str, bodies: Vec<Body>) -> Self {
        UrdfModel {
            name: name.to_string(),
            bodies,
        }
    }

    /// Reads and checks a URDF file whose moving joints may form a tree and include mimic
    /// joints; returns the model and its mimic joints.
    pub(crate) fn read_tree_file(path: &Path) -> Result<(Self, Vec<Mimic>)> {
        let text = crate::util::fsguard::read_input_text(
            path,
            "URDF",
            crate::util::fsguard::MAX_MODEL_BYTES,
        )?;
        if path.extension().is_some_and(|e| e == "xacro") {
            return Err(urdf_err(
                path,
                "is a xacro macro file: expand it to a URDF first (`xacro FILE > arm.urdf`, from ROS) and give that",
            ));
        }
        if let Some(why) = xacro_refusal(&text) {
            return Err(urdf_err(path, &why));
        }
        if text.contains("<mujoco") {
            return Err(urdf_err(
                path,
                "is an MJCF (MuJoCo) file: give it a .xml extension to read it as an MJCF (a .urdf is read as a URDF)",
            ));
        }
        Self::tree_from_urdf_str(&text, path)
    }

    /// Parses URDF text of a serial chain; `path` only names the source in messages.
    pub fn from_urdf_str(text: &str, path: &Path) -> Result<Self> {
        let (chain, mimics) = Self::tree_from_urdf_str(text, path)?;
        chain.require_chain(path, &mimics)?;
        Ok(chain)
    }

    /// Parses URDF text of a tree with its mimic joints.
    pub(crate) fn tree_from_urdf_str(text: &str, path: &Path) -> Result<(Self, Vec<Mimic>)> {
        check_urdf_counts(path, text)?;
        let robot = urdf_rs::read_from_string(text).map_err(|e| urdf_err(path, e.to_string()))?;
        Self::from_robot(&robot, path)
    }

    fn from_robot(robot: &urdf_rs::Robot, path: &Path) -> Result<(Self, Vec<Mimic>)> {
        let topo = Topology::read(robot, path)?;
        let (mut bodies, inertials, visited) = walk(robot, &topo, path)?;
        if visited != robot.links.len() {
            return Err(urdf_err(
                path,
                format!(
                    "{} of {} links cannot be reached from the root link '{}'",
                    robot.links.len() - visited,
                    robot.links.len(),
                    topo.root
                ),
            ));
        }
        if bodies.is_empty() {
            return Err(urdf_err(path, "the robot has no moving joints"));
        }
        for (b, inl) in bodies.iter_mut().zip(inertials) {
            if inl.mass <= 0.0 {
                return Err(urdf_err(
                    path,
                    format!(
                        "link '{}' (moved by joint '{}') has non-positive mass {} kg",
                        b.name, b.joint, inl.mass
                    ),
                ));
            }
            b.mass = inl.mass;
            b.com = inl.com;
            b.inertia = inl.inertia;
        }
        let mimics = mimics(robot, &bodies, path)?;
        Ok((
            UrdfModel {
                name: robot.name.clone(),
                bodies,
            },
            mimics,
        ))
    }

    /// Number of joints (degrees of freedom).
    pub fn dof(&self) -> usize {
        self.bodies.len()
    }
}

#[cfg(test)]
mod tests {
    use super::xacro_use;

    const NS: &str = "<robot name=\"r\" xmlns:xacro=\"http://www.ros.org/wiki/xacro\">";

    #[test]
    fn links_and_joints_are_counted_on_the_text_against_the_caps() {
        let p = std::path::Path::new("big.urdf");
        let chain = |n: usize| {
            let mut t = String::from("<robot name=\"r\"><link name=\"l0\"/>");
            for i in 1..=n {
                t += &format!("<link name=\"l{i}\"/><joint name=\"j{i}\" type=\"fixed\"/>");
            }
            // A transmission only names a joint.
            t + "<transmission><joint name=\"j1\"/></transmission></robot>"
        };
        let max = crate::util::fsguard::MAX_JOINTS as usize;
        assert!(super::check_urdf_counts(p, &chain(max)).is_ok());
        let e = super::check_urdf_counts(p, &chain(max + 1))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("big.urdf") && e.contains("257 joints; at most 256"),
            "{e}"
        );
        let many_links = format!(
            "<robot name=\"r\">{}</robot>",
            "<link name=\"x\"/>".repeat(crate::util::fsguard::MAX_BODIES as usize + 1)
        );
        let e = super::check_urdf_counts(p, &many_links)
            .unwrap_err()
            .to_string();
        assert!(e.contains("1025 links; at most 1024"), "{e}");
    }

    #[test]
    fn a_namespace_declaration_alone_is_no_use_of_xacro() {
        let t = format!("{NS}\n<!-- ${{x}} <xacro:macro> -->\n<link name=\"a\"/>\n</robot>");
        assert_eq!(xacro_use(&t), None);
        assert_eq!(xacro_use("<robot><link name=\"a\">"), None);
        assert_eq!(xacro_use("not xml <<<"), None);
    }

    #[test]
    fn the_first_xacro_element_or_substitution_is_named_with_its_line() {
        let t = format!("{NS}\n<link name=\"a\"/>\n  <xacro:include filename=\"b\"/>\n</robot>");
        assert_eq!(
            xacro_use(&t),
            Some(("element <xacro:include>".to_string(), 3))
        );
        let t = format!("{NS}\n<link name=\"${{prefix}}a\"/>\n</robot>");
        assert_eq!(
            xacro_use(&t),
            Some(("substitution ${prefix}".to_string(), 2))
        );
        let t = format!("{NS}\n<link name=\"a\">\n<x>\n${{v}}</x></link></robot>");
        assert_eq!(xacro_use(&t), Some(("substitution ${v}".to_string(), 4)));
    }
}
