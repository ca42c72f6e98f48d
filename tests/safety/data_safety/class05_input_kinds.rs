//! Data safety, class 5: inputs of any size or kind.

use super::harness::*;

pub fn cases() -> Vec<Case> {
    let scenario_cap = cobot_track::util::fsguard::MAX_SCENARIO_BYTES;
    let model_cap = cobot_track::util::fsguard::MAX_MODEL_BYTES;
    let with_model = |m: &str| edit("model = \"two_link.xml\"", &format!("model = \"{m}\""));
    let m_zero = with_model("/dev/zero");
    let m_arm = with_model("arm.xml");
    let m_arm2 = m_arm.clone();
    let m_arm3 = m_arm.clone();
    // A guarded read answers in milliseconds; reading /dev/zero until memory runs out (4 GiB
    // here) takes seconds.
    let quick = 3.0;
    vec![
        Case::new("run /dev/zero", &["run", "/dev/zero", "--out", "res"])
            .fails(&[&["/dev/zero"], A_DEVICE])
            .limit(10)
            .quick(quick),
        Case::new("a FIFO as scenario", &["run", "s.toml", "--out", "res"])
            .prep(|d| project(d, ""))
            .prep(|d| std::fs::remove_file(d.join("s.toml")).map_err(|e| e.to_string()))
            .prep(|d| fifo(d, "s.toml"))
            .fails(&[&["s.toml"], A_FIFO])
            .limit(10)
            .quick(quick),
        Case::new(
            "a symlink to a folder as scenario",
            &["run", "s.toml", "--out", "res"],
        )
        .prep(|d| mkdir(d, "dir"))
        .prep(|d| symlink(d, "s.toml", "dir"))
        .fails(&[&["s.toml"], A_FOLDER])
        .limit(10)
        .quick(quick),
        Case::new(
            "a scenario larger than the cap",
            &["run", "big.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| {
            let mut t = base().into_bytes();
            t.extend_from_slice(b"# ");
            t.resize(scenario_cap as usize + 4096, b'x');
            t.push(b'\n');
            put(d, "big.toml", &t)
        })
        .fails(&[&["big.toml"], TOO_LARGE])
        .limit(10)
        .quick(quick),
        Case::new("/dev/zero as model", &["run", "s.toml", "--out", "res"])
            .in_project()
            .prep(move |d| put(d, "s.toml", m_zero.as_bytes()))
            .fails(&[&["/dev/zero"], A_DEVICE])
            .limit(10)
            .quick(quick),
        Case::new("a FIFO as model", &["run", "s.toml", "--out", "res"])
            .in_project()
            .prep(move |d| put(d, "s.toml", m_arm.as_bytes()))
            .prep(|d| fifo(d, "arm.xml"))
            .fails(&[&["arm.xml"], A_FIFO])
            .limit(10)
            .quick(quick),
        Case::new("a folder as model", &["run", "s.toml", "--out", "res"])
            .in_project()
            .prep(move |d| put(d, "s.toml", m_arm2.as_bytes()))
            .prep(|d| mkdir(d, "arm.xml"))
            .fails(&[&["arm.xml"], A_FOLDER])
            .limit(10)
            .quick(quick),
        Case::new(
            "a model larger than the cap",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", m_arm3.as_bytes()))
        .prep(move |d| {
            let xml = repo_text("models/two_link.xml");
            let mut t = rep(&xml, "<mujoco model", "<!-- ").into_bytes();
            t.resize(model_cap as usize + 4096, b'x');
            t.extend_from_slice(b" -->\n<mujoco model");
            t.extend_from_slice(xml.split_once("<mujoco model").unwrap().1.as_bytes());
            put(d, "arm.xml", &t)
        })
        .fails(&[&["arm.xml"], TOO_LARGE])
        .limit(10)
        .quick(quick),
        Case::new(
            "/dev/zero as the nominal URDF",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(|d| {
            put(
                d,
                "s.toml",
                edit("urdf = \"two_link.urdf\"", "urdf = \"/dev/zero\"").as_bytes(),
            )
        })
        .fails(&[&["/dev/zero"], A_DEVICE])
        .limit(10)
        .quick(quick),
        Case::new("a FIFO as gains file", &["run", "s.toml", "--out", "res"])
            .in_project()
            .prep(|d| {
                put(
                    d,
                    "s.toml",
                    edit("\"gains.toml\"", "\"pipe_gains.toml\"").as_bytes(),
                )
            })
            .prep(|d| fifo(d, "pipe_gains.toml"))
            .fails(&[&["pipe_gains.toml"], A_FIFO])
            .limit(10)
            .quick(quick),
        Case::new(
            "a FIFO as tolerances.toml of check",
            &["check", "s.toml", "--baseline", "golden"],
        )
        .in_project()
        .prep(golden)
        .prep(|d| fifo(d, "golden/tolerances.toml"))
        .fails(&[&["tolerances.toml"], A_FIFO])
        .limit(10)
        .quick(quick),
        Case::new(
            "/dev/zero as the learning checkpoint",
            &["learn", "l.toml", "--out", "res", "--resume"],
        )
        .in_project()
        .prep(|d| symlink(d, "res.checkpoint.json", "/dev/zero"))
        .fails(&[&["checkpoint"], A_DEVICE])
        .limit(10)
        .quick(quick),
        Case::new(
            "model --urdf /dev/zero",
            &["model", "--urdf", "/dev/zero", "--q", "0,0", "--qd", "0,0"],
        )
        .fails(&[&["/dev/zero"], A_DEVICE])
        .limit(10)
        .quick(quick),
    ]
}

#[test]
fn class05_inputs_of_any_size_or_kind() {
    super::class(5);
}
