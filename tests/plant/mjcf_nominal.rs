//! An MJCF file as the nominal model: the tree built from MuJoCo's compiled, unperturbed
//! parameters agrees with MuJoCo's own mass matrix and bias; the MJCF and URDF nominals of
//! the UR5e-class arm agree where the two files describe the same arm; missing meshes.

use crate::common::root;
use cobot_track::dynamics::Dynamics;
use cobot_track::dynamics::JointKind;
use cobot_track::dynamics::TreeModel;
use cobot_track::sim::mjcf_nominal;
use cobot_track::sim::read_nominal;
use cobot_track::sim::MujocoReference;
use nalgebra::DVector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Random states drawn per file.
const STATES: usize = 200;

/// `max |a - b| / max |b|`.
fn rel(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-300);
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

fn nominal_of(file: &str) -> TreeModel {
    let n = mjcf_nominal(&root(file)).unwrap();
    TreeModel::new(n.bodies).unwrap().with_gravity(n.gravity)
}

fn random_state(rng: &mut ChaCha8Rng, m: &TreeModel) -> (Vec<f64>, Vec<f64>) {
    let q = m
        .bodies()
        .iter()
        .map(|b| match b.kind {
            JointKind::Revolute => rng.gen_range(-3.1..3.1),
            JointKind::Prismatic => rng.gen_range(-0.2..0.2),
        })
        .collect();
    let qd = (0..m.dof()).map(|_| rng.gen_range(-2.0..2.0)).collect();
    (q, qd)
}

/// Worst relative difference of H and of the bias against MuJoCo's, over seeded states.
fn worst_against_mujoco(file: &str, seed: u64) -> (f64, f64) {
    let m = nominal_of(file);
    let r = MujocoReference::load(&root(file)).unwrap();
    assert_eq!(m.joint_names(), r.joints(), "{file}: joint order");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut wh, mut wb) = (0.0f64, 0.0f64);
    for _ in 0..STATES {
        let (q, qd) = random_state(&mut rng, &m);
        let mj = r.dynamics(&q, &qd).unwrap();
        let (qv, qdv) = (DVector::from_vec(q), DVector::from_vec(qd));
        let h = m.mass_matrix(&qv).transpose(); // row-major like MuJoCo's
        let b = Dynamics::bias(&m, &qv, &qdv);
        wh = wh.max(rel(h.as_slice(), &mj.mass));
        wb = wb.max(rel(b.as_slice(), &mj.bias));
    }
    println!("{file}: {STATES} states, worst relative difference H {wh:.2e}, bias {wb:.2e}");
    (wh, wb)
}

fn agrees_with_mujoco(file: &str, seed: u64) {
    let (wh, wb) = worst_against_mujoco(file, seed);
    assert!(
        wh <= 1e-9,
        "{file}: H differs from MuJoCo's M by {wh:e} (relative)"
    );
    assert!(
        wb <= 1e-9,
        "{file}: bias differs from MuJoCo's by {wb:e} (relative)"
    );
}

#[test]
fn ur5e_class_agrees_with_mujoco() {
    agrees_with_mujoco("models/ur5e_class.xml", 1);
}

#[test]
fn arm7_agrees_with_mujoco() {
    agrees_with_mujoco("tests/models/arm7.xml", 2);
}

#[test]
fn tree_gripper_agrees_with_mujoco() {
    agrees_with_mujoco("tests/models/tree_gripper.xml", 3);
}

#[test]
fn two_link_agrees_with_mujoco() {
    agrees_with_mujoco("models/two_link.xml", 4);
}

/// Non-zero jnt_pos and ref, a jointless bracket between moving bodies, jointless leaves, a
/// rotated iquat, inertia from geoms and a tilted gravity.
#[test]
fn offset_joints_agree_with_mujoco() {
    let file = "tests/models/offset_joints.xml";
    agrees_with_mujoco(file, 5);
    let n = mjcf_nominal(&root(file)).unwrap();
    let names: Vec<&str> = n.bodies.iter().map(|b| b.name.as_str()).collect();
    assert_eq!(names, ["link1", "link2", "slider", "finger"]);
    assert_eq!(n.bodies[1].parent, Some(0));
    assert_eq!(n.bodies[3].parent, Some(1), "the finger hangs from link2");
    assert_eq!(n.gravity.as_slice(), &[0.3, -0.2, -9.7]);
    let arm: Vec<f64> = n.bodies.iter().map(|b| b.armature).collect();
    assert_eq!(arm, [0.05, 0.02, 0.3, 0.01]);
    assert_eq!(n.bodies[0].damping, 0.2);
}

/// The comparison can fail: the same tree with one joint moved by 3 cm no longer agrees.
#[test]
fn a_misplaced_joint_would_be_caught() {
    let file = "tests/models/offset_joints.xml";
    let n = mjcf_nominal(&root(file)).unwrap();
    let mut bodies = n.bodies.clone();
    bodies[1].origin.translation.vector.x += 0.03; // moves joint 2 by a few cm
    let m = TreeModel::new(bodies).unwrap().with_gravity(n.gravity);
    let r = MujocoReference::load(&root(file)).unwrap();
    let (q, qd) = (vec![0.4, -0.7, 0.05, 1.0], vec![0.5, -1.0, 0.2, 0.3]);
    let mj = r.dynamics(&q, &qd).unwrap();
    let (qv, qdv) = (DVector::from_vec(q), DVector::from_vec(qd));
    let b = Dynamics::bias(&m, &qv, &qdv);
    assert!(rel(b.as_slice(), &mj.bias) > 1e-4);
}

/// The two files of the UR5e-class arm describe the same arm except the armature, which a
/// URDF cannot hold: with the MJCF's armature given to the URDF nominal, H, the bias and D
/// agree; without it, exactly H's diagonal differs by the armature.
#[test]
fn ur5e_class_mjcf_and_urdf_nominals_agree() {
    let mjcf = read_nominal(&root("models/ur5e_class.xml"), "nominal model").unwrap();
    let urdf = read_nominal(&root("models/ur5e_class.urdf"), "nominal model").unwrap();
    let from_mjcf = TreeModel::from_urdf_model(&mjcf.chain, &[])
        .unwrap()
        .with_gravity(mjcf.gravity);
    let arm = from_mjcf.armature().to_vec();
    assert_eq!(arm, [0.15, 0.15, 0.15, 0.03, 0.03, 0.03]);
    let bare = TreeModel::from_urdf_model(&urdf.chain, &[]).unwrap();
    assert!(bare.armature().iter().all(|a| *a == 0.0));
    let from_urdf = TreeModel::from_urdf_model(&urdf.chain, &arm).unwrap();
    assert_eq!(from_mjcf.joint_names(), from_urdf.joint_names());
    assert_eq!(from_mjcf.damping(), from_urdf.damping());
    assert_eq!(from_mjcf.gravity_vector(), from_urdf.gravity_vector());
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let (mut wh, mut wb) = (0.0f64, 0.0f64);
    for _ in 0..STATES {
        let (q, qd) = random_state(&mut rng, &from_mjcf);
        let (qv, qdv) = (DVector::from_vec(q), DVector::from_vec(qd));
        let h = from_mjcf.mass_matrix(&qv);
        wh = wh.max(rel(from_urdf.mass_matrix(&qv).as_slice(), h.as_slice()));
        let b = Dynamics::bias(&from_mjcf, &qv, &qdv);
        wb = wb.max(rel(
            Dynamics::bias(&from_urdf, &qv, &qdv).as_slice(),
            b.as_slice(),
        ));
        let diff = h - bare.mass_matrix(&qv);
        for i in 0..6 {
            for j in 0..6 {
                let want = if i == j { arm[i] } else { 0.0 };
                assert!((diff[(i, j)] - want).abs() < 1e-12, "H[{i},{j}]");
            }
        }
    }
    println!(
        "ur5e_class MJCF vs URDF nominal (URDF given the armature): H {wh:.2e}, bias {wb:.2e}"
    );
    assert!(wh <= 1e-9 && wb <= 1e-9, "H {wh:e}, bias {wb:e}");
}

const MESH_ARM: &str = r#"<mujoco model="mesh_arm">
  <compiler angle="radian" meshdir="assets"/>
  <asset>
    <mesh name="shell" file="shell.stl"/>
    <mesh file="upper.obj"/>
  </asset>
  <worldbody>
    <body name="base">
      <inertial pos="0 0 0.05" mass="3" diaginertia="0.01 0.01 0.01"/>
      <geom type="mesh" mesh="shell" contype="0" conaffinity="0"/>
      <body name="link1" pos="0 0 0.1">
        <joint name="j1" axis="0 0 1"/>
        <inertial pos="0.1 0 0" mass="1.2" diaginertia="0.004 0.003 0.002"/>
        <geom type="mesh" mesh="shell"/>
        <body name="link2" pos="0.2 0 0">
          <joint name="j2" axis="0 1 0" armature="0.01"/>
          MORE
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"#;

/// Missing mesh files do not block a nominal whose inertials are explicit: the mesh geoms
/// are left out (with a notice) and the dynamics are those of the same arm without meshes.
#[test]
fn missing_meshes_with_explicit_inertials_load() {
    let dir = tempfile::tempdir().unwrap();
    let with = MESH_ARM.replace(
        "MORE",
        r#"<inertial pos="0.1 0 0" mass="0.8" diaginertia="0.002 0.002 0.001"/>
          <geom type="mesh" mesh="upper"/>"#,
    );
    std::fs::write(dir.path().join("arm.xml"), &with).unwrap();
    let n = mjcf_nominal(&dir.path().join("arm.xml")).unwrap();
    assert_eq!(n.bodies.len(), 2);
    assert_eq!(n.bodies[1].mass, 0.8);
    assert_eq!(n.bodies[1].armature, 0.01);
    assert_eq!(n.notices.len(), 1, "{:?}", n.notices);
    assert!(n.notices[0].contains("shell.stl") && n.notices[0].contains("upper.obj"));
    assert!(n.notices[0].contains("3 geom(s)"), "{}", n.notices[0]);
    // Same numbers as the file without any mesh.
    let plain: String = with
        .lines()
        .filter(|l| !l.contains("<mesh") && !l.contains("mesh="))
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(dir.path().join("plain.xml"), plain).unwrap();
    let p = mjcf_nominal(&dir.path().join("plain.xml")).unwrap();
    assert_eq!(p.bodies, n.bodies);
    assert!(p.notices.is_empty());
}

/// A body whose inertia would come from a missing mesh is refused, naming the body, the
/// mesh, the file and what to do.
#[test]
fn mesh_inertia_with_the_mesh_missing_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let text = MESH_ARM.replace("MORE", r#"<geom type="mesh" mesh="upper"/>"#);
    std::fs::write(dir.path().join("arm.xml"), text).unwrap();
    let e = mjcf_nominal(&dir.path().join("arm.xml"))
        .unwrap_err()
        .to_string();
    for needle in [
        "body 'link2'",
        "mesh 'upper'",
        "upper.obj",
        "is missing",
        "<inertial>",
    ] {
        assert!(e.contains(needle), "{needle:?} not in: {e}");
    }
}

/// `cobot_sine.toml` with its nominal model read from `file` (absolute paths, other
/// `[nominal]` keys from `extra`), built.
fn cobot_with_nominal(
    file: &str,
    extra: &str,
) -> cobot_track::Result<cobot_track::scenario::Scenario> {
    let text = std::fs::read_to_string(root("scenarios/cobot_sine.toml")).unwrap();
    let mut out = String::new();
    let mut in_nominal = false;
    for line in text.lines() {
        if line.starts_with('[') {
            in_nominal = line.trim() == "[nominal]";
            out.push_str(line);
            out.push('\n');
            if in_nominal {
                out.push_str(&format!(
                    "model = {:?}\n{extra}\n",
                    root(file).display().to_string()
                ));
            }
            continue;
        }
        if in_nominal {
            continue;
        }
        out.push_str(&line.replace("\"../", &format!("\"{}/", root("").display())));
        out.push('\n');
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.toml");
    std::fs::write(&path, out).unwrap();
    cobot_track::scenario::Scenario::from_file(&path)
}

/// A scenario's `[nominal] model` takes the MJCF: its armature and damping are the file's
/// (so the inventory lists no model-file armature), `[nominal] armature`/`damping` replace
/// them, and the URDF with the armature given in the scenario is the same nominal.
#[test]
fn scenario_nominal_from_the_mjcf() {
    let from_mjcf = cobot_with_nominal("models/ur5e_class.xml", "").unwrap();
    let from_urdf = cobot_with_nominal(
        "models/ur5e_class.urdf",
        "armature = [0.15, 0.15, 0.15, 0.03, 0.03, 0.03]",
    )
    .unwrap();
    let q = DVector::from_vec(vec![0.1, -1.2, 1.3, -1.0, -1.5, 0.3]);
    let a = from_mjcf.nominal.mass_matrix(&q);
    let b = from_urdf.nominal.mass_matrix(&q);
    assert!(rel(a.as_slice(), b.as_slice()) < 1e-12);
    let inv = cobot_track::sim::inventory::inventory(&from_mjcf.chain, &from_mjcf.plant);
    assert!(
        !inv.differences.iter().any(|e| e.item.contains("armature")),
        "{:?}",
        inv.differences
    );
    let replaced = cobot_with_nominal(
        "models/ur5e_class.xml",
        "armature = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\ndamping = [2.0, 2.0, 2.0, 0.5, 0.5, 0.5]",
    )
    .unwrap();
    let c = replaced.nominal.mass_matrix(&q);
    assert!((a[(0, 0)] - c[(0, 0)] - 0.15).abs() < 1e-12);
    let d: Vec<f64> = replaced
        .nominal
        .damping()
        .diagonal()
        .iter()
        .copied()
        .collect();
    assert_eq!(d, [2.0, 2.0, 2.0, 0.5, 0.5, 0.5]);
    let e = cobot_with_nominal("models/ur5e_class.xml", "armature = [0.1, 0.1]")
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("nominal.armature"), "{e}");
}

/// The same file works as the plant: MuJoCo's side leaves the missing meshes' geoms out too
/// (their bodies' inertials are explicit), and its dynamics equal the nominal's.
#[test]
fn missing_meshes_with_explicit_inertials_load_as_the_plant_too() {
    use cobot_track::sim::PlantConfig;
    let dir = tempfile::tempdir().unwrap();
    let with = MESH_ARM.replace(
        "MORE",
        r#"<inertial pos="0.1 0 0" mass="0.8" diaginertia="0.002 0.002 0.001"/>
          <geom type="mesh" mesh="upper"/>"#,
    );
    let path = dir.path().join("arm.xml");
    std::fs::write(&path, &with).unwrap();
    let plant = PlantConfig {
        model: "arm.xml".into(),
        seed: 1,
        timestep: None,
        integrator: None,
        control_period: None,
        sampling: Default::default(),
        perturbation: Default::default(),
    };
    assert!(plant.build(dir.path()).is_ok());
    let r = MujocoReference::load(&path).unwrap();
    let n = mjcf_nominal(&path).unwrap();
    let tree = TreeModel::new(n.bodies).unwrap().with_gravity(n.gravity);
    let (q, qd) = ([0.4, -0.3], [0.7, 1.1]);
    let mj = r.dynamics(&q, &qd).unwrap();
    let (qv, qdv) = (
        DVector::from_column_slice(&q),
        DVector::from_column_slice(&qd),
    );
    let h = tree.mass_matrix(&qv);
    for (a, b) in mj.mass.iter().zip(h.transpose().iter()) {
        assert!((a - b).abs() < 1e-12, "{a} {b}");
    }
    let b = Dynamics::bias(&tree, &qv, &qdv);
    for (x, y) in mj.bias.iter().zip(b.iter()) {
        assert!((x - y).abs() < 1e-12, "{x} {y}");
    }
}
