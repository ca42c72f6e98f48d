//! Limits from the model files: torque limits from the switched-off actuators (MJCF
//! forcerange, ctrlrange x gain x gear for motors) and URDF effort, applied by default and
//! listed in the inventory; a `torque_limit` perturbation overrides them; a reference that
//! leaves a joint's range is refused, naming the joint and the time.

use crate::common::root;
use cobot_track::scenario::ScenarioConfig;
use cobot_track::sim::{Plant, PlantConfig};

fn plant(model: &str) -> cobot_track::sim::MujocoPlant {
    let cfg: PlantConfig = toml::from_str(&format!("model = \"{model}\"")).unwrap();
    cfg.build(&root("")).unwrap()
}

#[test]
fn torque_limits_come_from_the_model_files() {
    let want = [150.0, 150.0, 150.0, 28.0, 28.0, 28.0];
    for file in ["models/ur5e_class.xml", "models/ur5e_class.urdf"] {
        let p = plant(file);
        assert_eq!(p.torque_limits(), &want, "{file}");
        assert_eq!(p.model_torque_limits(), &want, "{file}");
        // The clamp is applied: a command of 1000 N m gives the limit.
        let mut p = p;
        let mut applied = vec![0.0; 6];
        p.apply(&[1000.0, -1000.0, 0.0, 1000.0, -1000.0, 0.0], &mut applied)
            .unwrap();
        assert_eq!(applied, [150.0, -150.0, 0.0, 28.0, -28.0, 0.0], "{file}");
    }
    // The paper arm's motors have no limits.
    assert!(plant("models/two_link.xml")
        .torque_limits()
        .iter()
        .all(|l| l.is_infinite()));
    // Ranges: the elbow of the UR5e-class arm is limited to +-pi.
    let r = plant("models/ur5e_class.xml").joint_ranges()[2].unwrap();
    assert!((r.1 - std::f64::consts::PI).abs() < 1e-12);
}

#[test]
fn a_perturbation_overrides_the_file_limit_and_the_inventory_names_the_source() {
    let cfg: PlantConfig = toml::from_str(
        "model = \"models/ur5e_class.xml\"\n[[perturbation.joints]]\njoint = \"joint4\"\ntorque_limit = 10.0\n",
    )
    .unwrap();
    let p = cfg.build(&root("")).unwrap();
    assert_eq!(p.torque_limits()[3], 10.0);
    assert_eq!(p.torque_limits()[0], 150.0);
    let chain =
        cobot_track::dynamics::UrdfModel::from_urdf_file(&root("models/ur5e_class.urdf")).unwrap();
    let inv = cobot_track::sim::inventory::inventory(&chain, &p);
    let src = |item: &str| {
        inv.differences
            .iter()
            .find(|d| d.item.starts_with(item))
            .map(|d| d.source.clone())
            .unwrap()
    };
    assert_eq!(src("joint1.torque_limit"), "model file");
    assert_eq!(src("joint4.torque_limit"), "perturbation");
}

#[test]
fn a_reference_out_of_a_joint_range_is_refused() {
    let (mut cfg, dir) = ScenarioConfig::load(&root("scenarios/cobot_sine.toml")).unwrap();
    if let cobot_track::reference::ReferenceConfig::Sine { amplitude, .. } = &mut cfg.reference {
        amplitude[2] = 2.0; // the elbow from 1.57 rad by 2 rad: beyond pi
    }
    let e = cfg.build(&dir).err().unwrap().to_string();
    assert!(
        e.contains("joint 3 (joint3)") && e.contains("outside its range"),
        "{e}"
    );
}

#[test]
fn poses_from_the_model_keyframes() {
    let (mut cfg, dir) = ScenarioConfig::load(&root("scenarios/cobot_sine.toml")).unwrap();
    // cobot_sine's reference is offset to the keyframe "home"; the start is on it.
    let sc = cfg.build(&dir).unwrap();
    assert_eq!(sc.options.q0, [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]);
    // [initial] keyframe = "home" gives the same start.
    cfg.initial = toml::from_str("keyframe = \"home\"").ok();
    assert_eq!(cfg.build(&dir).unwrap().options.q0, sc.options.q0);
    // A missing keyframe is refused, listing the ones there are.
    cfg.initial = toml::from_str("keyframe = \"away\"").ok();
    let e = cfg.build(&dir).err().unwrap().to_string();
    assert!(
        e.contains("initial.keyframe = \"away\"") && e.contains("keyframes: home"),
        "{e}"
    );
}

#[test]
fn a_xacro_or_an_mjcf_as_the_nominal_gets_one_line_saying_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let x = dir.path().join("arm.urdf.xacro");
    std::fs::write(
        &x,
        "<robot name=\"r\" xmlns:xacro=\"http://www.ros.org/wiki/xacro\"><xacro:include filename=\"a.xacro\"/></robot>",
    )
    .unwrap();
    let e = cobot_track::dynamics::UrdfModel::from_urdf_file(&x)
        .unwrap_err()
        .to_string();
    assert!(e.contains("xacro") && e.contains("expand it"), "{e}");
    let e = cobot_track::dynamics::UrdfModel::from_urdf_file(&root("models/ur5e_class.xml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("is an MJCF"), "{e}");
}
