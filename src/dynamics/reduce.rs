//! Reducing a kinematic tree to its controlled joints.
//!
//! A joint that is not controlled (a gripper's finger, a locked joint) is fixed at a given
//! value and merged like a fixed joint: its body's mass, centre of mass and inertia, placed
//! where the fixed joint holds it, are added to the nearest kept ancestor (bodies under no
//! kept joint are welded to the world and drop out), and a kept body under it gets the
//! composed origin. At that value and with zero velocity and acceleration of the fixed
//! joints the reduced tree's H and bias are exactly the full tree's rows and columns of the
//! kept joints. Format-independent: it works on [`Body`] lists from any reader.

use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};

use super::tree::Body;
use super::urdf::JointKind;
use crate::util::error::{Error, Result};

/// Pose of body `b`'s frame in its parent's frame with its joint at `q`.
pub(crate) fn joint_pose(b: &Body, q: f64) -> Isometry3<f64> {
    let motion = match b.kind {
        JointKind::Revolute => {
            let axis = Unit::new_normalize(b.axis);
            Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&axis, q),
            )
        }
        JointKind::Prismatic => Isometry3::from_parts(
            Translation3::from(b.axis.normalize() * q),
            UnitQuaternion::identity(),
        ),
    };
    b.origin * motion
}

/// Adds a rigid mass (`mass`, `com`, `inertia` about its COM, in a frame whose pose in the
/// target's frame is `t`) to the target body's inertial parameters.
pub(crate) fn add_inertia(
    target: (&mut f64, &mut Vector3<f64>, &mut Matrix3<f64>),
    mass: f64,
    com: &Vector3<f64>,
    inertia: &Matrix3<f64>,
    t: &Isometry3<f64>,
) {
    let (m0, c0, i0) = target;
    if mass == 0.0 {
        return;
    }
    let r = t.rotation.to_rotation_matrix().into_inner();
    let c1 = t.transform_point(&(*com).into()).coords;
    let i1 = r * inertia * r.transpose();
    let m = *m0 + mass;
    let c = (*c0 * *m0 + c1 * mass) / m;
    let shift =
        |mm: f64, d: Vector3<f64>| mm * (Matrix3::identity() * d.dot(&d) - d * d.transpose());
    *i0 = *i0 + shift(*m0, *c0 - c) + i1 + shift(mass, c1 - c);
    *m0 = m;
    *c0 = c;
}

/// The tree reduced to the bodies `kept` (indices into `bodies`, any order; the result keeps
/// the original order), every other joint fixed at its entry of `fixed` (one value per body
/// of `bodies`; the kept entries are ignored). Fails on an index out of range, a repeated
/// index, a non-finite fixed value or an empty selection.
pub fn reduce(bodies: Vec<Body>, kept: &[usize], fixed: &[f64]) -> Result<Vec<Body>> {
    let n = bodies.len();
    if fixed.len() != n {
        return Err(Error::Model(format!(
            "reduce: {} fixed values for {n} bodies",
            fixed.len()
        )));
    }
    let mut keep = vec![false; n];
    for &k in kept {
        if k >= n || keep[k] {
            return Err(Error::Model(format!(
                "reduce: kept body index {k} is out of range or repeated"
            )));
        }
        keep[k] = true;
    }
    if kept.is_empty() {
        return Err(Error::Model("reduce: no joint is kept".into()));
    }
    for (i, b) in bodies.iter().enumerate() {
        if !keep[i] && !fixed[i].is_finite() {
            return Err(Error::Model(format!(
                "reduce: joint '{}' is fixed at a non-finite value {}",
                b.joint, fixed[i]
            )));
        }
        if b.parent.is_some_and(|p| p >= i) {
            return Err(Error::Model(format!(
                "reduce: body '{}' comes before its parent",
                b.name
            )));
        }
    }
    // For each body: its nearest kept ancestor-or-self (new index) and the pose of its frame
    // in that ancestor's frame (or in the world).
    let mut new_index = vec![None; n];
    let mut anchor: Vec<(Option<usize>, Isometry3<f64>)> = Vec::with_capacity(n);
    let mut out: Vec<Body> = Vec::with_capacity(kept.len());
    for (i, b) in bodies.iter().enumerate() {
        let (up, up_pose) = match b.parent {
            Some(p) => anchor[p],
            None => (None, Isometry3::identity()),
        };
        if keep[i] {
            let mut nb = b.clone();
            nb.parent = up;
            nb.origin = up_pose * b.origin;
            new_index[i] = Some(out.len());
            anchor.push((Some(out.len()), Isometry3::identity()));
            out.push(nb);
        } else {
            let pose = up_pose * joint_pose(b, fixed[i]);
            if let Some(a) = up {
                let t = &mut out[a];
                add_inertia(
                    (&mut t.mass, &mut t.com, &mut t.inertia),
                    b.mass,
                    &b.com,
                    &b.inertia,
                    &pose,
                );
            }
            anchor.push((up, pose));
        }
    }
    Ok(out)
}

/// Every path from the root to a leaf of the tree, as body indices (a serial chain is one
/// path). Bodies whose parent is the world each start a path.
pub fn chains(bodies: &[Body]) -> Vec<Vec<usize>> {
    let parents: Vec<Option<usize>> = bodies.iter().map(|b| b.parent).collect();
    chains_of(&parents)
}

/// [`chains`] of a tree given by its parent indices.
pub(crate) fn chains_of(parents: &[Option<usize>]) -> Vec<Vec<usize>> {
    let n = parents.len();
    let mut has_child = vec![false; n];
    for p in parents.iter().flatten() {
        if *p < n {
            has_child[*p] = true;
        }
    }
    (0..n)
        .filter(|&i| !has_child[i])
        .map(|leaf| {
            let mut path = vec![leaf];
            let mut cur = parents[leaf];
            while let Some(p) = cur.filter(|p| *p < n && !path.contains(p)) {
                path.push(p);
                cur = parents[p];
            }
            path.reverse();
            path
        })
        .collect()
}

/// Whether the tree is one serial chain (every body's parent is the one before it).
pub(crate) fn is_chain(parents: &[Option<usize>]) -> bool {
    parents
        .iter()
        .enumerate()
        .all(|(i, p)| *p == i.checked_sub(1))
}

/// The chains of a tree in a message: the common trunk as `first..last`, then each branch
/// (`joint1..joint7 + finger_joint1; joint1..joint7 + finger_joint2`).
pub(crate) fn describe_chains(chains: &[Vec<String>]) -> String {
    let span = |s: &[String]| match s {
        [] => String::new(),
        [one] => one.clone(),
        [a, b] => format!("{a}, {b}"),
        [a, .., b] => format!("{a}..{b}"),
    };
    let trunk = chains
        .first()
        .map(|c0| {
            (0..c0.len())
                .take_while(|&k| chains.iter().all(|c| c.get(k) == c0.get(k)))
                .count()
        })
        .unwrap_or(0);
    // Keep at least one joint of each branch out of the trunk.
    let trunk = chains
        .iter()
        .map(|c| c.len().saturating_sub(1))
        .min()
        .unwrap_or(0)
        .min(trunk);
    chains
        .iter()
        .map(|c| {
            let (t, rest) = c.split_at(trunk);
            if t.is_empty() {
                span(rest)
            } else {
                format!("{} + {}", span(t), span(rest))
            }
        })
        .collect::<Vec<_>>()
        .join("; ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::tree::{bias, crba, TreeModel};
    use nalgebra::DMatrix;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn v3(r: &mut ChaCha8Rng, s: f64) -> Vector3<f64> {
        Vector3::new(r.gen_range(-s..s), r.gen_range(-s..s), r.gen_range(-s..s))
    }

    fn rot(r: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
        let a = Unit::new_normalize(v3(r, 1.0) + Vector3::new(0.0, 0.0, 1e-3));
        UnitQuaternion::from_axis_angle(&a, r.gen_range(-3.0..3.0))
    }

    fn tree(r: &mut ChaCha8Rng, n: usize) -> Vec<Body> {
        (0..n)
            .map(|i| {
                let d = Vector3::new(
                    r.gen_range(0.001..0.05),
                    r.gen_range(0.001..0.05),
                    r.gen_range(0.001..0.05),
                );
                let p = Vector3::new(d.y + d.z, d.x + d.z, d.x + d.y);
                let rr = rot(r).to_rotation_matrix().into_inner();
                Body {
                    name: format!("b{i}"),
                    joint: format!("j{i}"),
                    kind: if r.gen_bool(0.3) {
                        JointKind::Prismatic
                    } else {
                        JointKind::Revolute
                    },
                    parent: (i > 0 && r.gen_bool(0.9)).then(|| r.gen_range(0..i)),
                    origin: Isometry3::from_parts(Translation3::from(v3(r, 0.3)), rot(r)),
                    axis: v3(r, 1.0) + Vector3::new(0.0, 0.0, 0.05),
                    mass: r.gen_range(0.2..3.0),
                    com: v3(r, 0.15),
                    inertia: rr * Matrix3::from_diagonal(&p) * rr.transpose(),
                    damping: r.gen_range(0.0..1.0),
                    armature: r.gen_range(0.0..0.1),
                    friction: 0.0,
                }
            })
            .collect()
    }

    /// H and bias of the reduced tree are the full tree's rows and columns of the kept
    /// joints when the fixed joints sit at their values at rest.
    #[test]
    fn reduced_dynamics_are_the_kept_rows_and_columns() {
        let mut r = ChaCha8Rng::seed_from_u64(11);
        for trial in 0..200 {
            let n = r.gen_range(2..12);
            let bodies = tree(&mut r, n);
            let mut kept: Vec<usize> = (0..n).filter(|_| r.gen_bool(0.6)).collect();
            if kept.is_empty() {
                kept.push(r.gen_range(0..n));
            }
            let q: Vec<f64> = (0..n).map(|_| r.gen_range(-2.0..2.0)).collect();
            let mut qd: Vec<f64> = (0..n).map(|_| r.gen_range(-2.0..2.0)).collect();
            for (i, v) in qd.iter_mut().enumerate() {
                if !kept.contains(&i) {
                    *v = 0.0;
                }
            }
            let full = TreeModel::new(bodies.clone()).unwrap();
            let red = TreeModel::new(reduce(bodies, &kept, &q).unwrap()).unwrap();
            let (mut h, mut hr) = (DMatrix::zeros(n, n), DMatrix::zeros(kept.len(), kept.len()));
            crba(&full, &mut full.make_data(), &q, &mut h);
            let qk: Vec<f64> = kept.iter().map(|&i| q[i]).collect();
            let qdk: Vec<f64> = kept.iter().map(|&i| qd[i]).collect();
            crba(&red, &mut red.make_data(), &qk, &mut hr);
            let (mut b, mut br) = (vec![0.0; n], vec![0.0; kept.len()]);
            bias(&full, &mut full.make_data(), &q, &qd, &mut b);
            bias(&red, &mut red.make_data(), &qk, &qdk, &mut br);
            for (a, &i) in kept.iter().enumerate() {
                assert!(
                    (b[i] - br[a]).abs() <= 1e-12 * b[i].abs().max(1.0),
                    "trial {trial}"
                );
                for (c, &j) in kept.iter().enumerate() {
                    let d = (h[(i, j)] - hr[(a, c)]).abs();
                    assert!(
                        d <= 1e-12 * h[(i, j)].abs().max(1.0),
                        "trial {trial}: H {d:e}"
                    );
                }
            }
        }
    }

    #[test]
    fn bad_selections_are_refused() {
        let mut r = ChaCha8Rng::seed_from_u64(3);
        let b = tree(&mut r, 3);
        assert!(reduce(b.clone(), &[], &[0.0; 3]).is_err());
        assert!(reduce(b.clone(), &[0, 0], &[0.0; 3]).is_err());
        assert!(reduce(b.clone(), &[5], &[0.0; 3]).is_err());
        assert!(reduce(b.clone(), &[0], &[0.0; 2]).is_err());
        assert!(reduce(b, &[0], &[0.0, f64::NAN, 0.0]).is_err());
    }

    #[test]
    fn chains_are_listed_with_their_trunk() {
        let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let c = [
            names(&["joint1", "joint2", "joint7", "finger_joint1"]),
            names(&["joint1", "joint2", "joint7", "finger_joint2"]),
        ];
        assert_eq!(
            describe_chains(&c),
            "joint1..joint7 + finger_joint1; joint1..joint7 + finger_joint2"
        );
        assert!(is_chain(&[None, Some(0), Some(1)]));
        assert!(!is_chain(&[None, Some(0), Some(0)]));
    }
}
