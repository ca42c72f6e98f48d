//! Data safety: every file a model makes MuJoCo open, and the caps on a model's size (classes
//! 4, 5, 7).

use std::path::Path;

use super::grouped;
use super::harness::*;

/// A binary STL tetrahedron with legs of `size` [m] (MuJoCo reads binary STL).
fn stl(size: f32) -> Vec<u8> {
    let v = [
        [0.0, 0.0, 0.0],
        [size, 0.0, 0.0],
        [0.0, size, 0.0],
        [0.0, 0.0, size],
    ];
    let faces = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
    let mut b = vec![0u8; 80];
    b.extend_from_slice(&(faces.len() as u32).to_le_bytes());
    for f in faces {
        b.extend_from_slice(&[0u8; 12]);
        for i in f {
            for c in v[i] {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        b.extend_from_slice(&[0u8; 2]);
    }
    b
}

/// The two-link MJCF as `arm.xml`, its actuators in `parts.xml` (an include), a mesh
/// `m.stl` on link2 (visual only) and, with `texture`, a texture file of that name.
fn arm_model(dir: &Path, include: &str, texture: Option<&str>) -> Result<(), String> {
    let xml = repo_text("models/two_link.xml");
    let (head, rest) = xml.split_once("  <actuator>").unwrap();
    let (actuators, tail) = rest.split_once("</actuator>").unwrap();
    let mut asset = "<asset>\n    <mesh name=\"m\" file=\"m.stl\"/>".to_string();
    if let Some(t) = texture {
        asset += &format!("\n    <texture name=\"t\" type=\"2d\" file=\"{t}\"/>");
    }
    let text = format!("{head}  <include file=\"{include}\"/>{tail}");
    let text = rep(&text, "<asset>", &asset);
    let text = rep(
        &text,
        "<site name=\"tip\"",
        "<geom type=\"mesh\" mesh=\"m\" group=\"3\"/>\n          <site name=\"tip\"",
    );
    put(dir, "arm.xml", text.as_bytes())?;
    put(
        dir,
        "parts.xml",
        format!("<mujocoinclude>\n  <actuator>{actuators}</actuator>\n</mujocoinclude>\n")
            .as_bytes(),
    )?;
    put(dir, "m.stl", &stl(0.01))
}

/// The two-link URDF as `arm.urdf` with a visual mesh `m.stl` on link2.
fn arm_urdf(dir: &Path) -> Result<(), String> {
    let t = rep(
        &repo_text("models/two_link.urdf"),
        "<link name=\"link2\">",
        "<link name=\"link2\">\n    <visual><geometry><mesh filename=\"m.stl\"/></geometry></visual>",
    );
    put(dir, "arm.urdf", t.as_bytes())
}

fn remove(dir: &Path, rel: &str) -> Result<(), String> {
    std::fs::remove_file(dir.join(rel)).map_err(|e| format!("{rel}: {e}"))
}

/// `model` comparing the nominal URDF with the MuJoCo model `plant`.
fn model_on(plant: &str) -> Vec<String> {
    strings(&[
        "model",
        "--urdf",
        "two_link.urdf",
        "--q",
        "0,0",
        "--qd",
        "0,0",
        "--plant",
        plant,
    ])
}

/// A URDF serial chain of `n` links after the base.
fn chain_urdf(n: usize) -> String {
    let mut t =
        String::from("<?xml version=\"1.0\"?>\n<robot name=\"big\">\n<link name=\"l0\"/>\n");
    for i in 1..=n {
        t += &format!(
            "<link name=\"l{i}\"><inertial><mass value=\"1\"/><inertia ixx=\"0.01\" iyy=\"0.01\" \
             izz=\"0.01\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial></link>\n<joint name=\"j{i}\" \
             type=\"revolute\"><parent link=\"l{}\"/><child link=\"l{i}\"/><axis xyz=\"0 0 1\"/>\
             <limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>\n",
            i - 1
        );
    }
    t + "</robot>\n"
}

/// Class 5: the files a model makes MuJoCo open are checked before MuJoCo opens them.
pub fn model_file_cases() -> Vec<Case> {
    let quick = 3.0;
    let total = cobot_track::util::fsguard::MAX_MODEL_TOTAL_BYTES;
    let arm = |c: Case| {
        c.prep(|d| project(d, ""))
            .args_from(|_| model_on("arm.xml"))
    };
    vec![
        arm(Case::new("an MJCF include that is a FIFO", &[]))
            .prep(|d| arm_model(d, "parts.xml", None))
            .prep(|d| remove(d, "parts.xml"))
            .prep(|d| fifo(d, "parts.xml"))
            .fails(&[&["parts.xml"], A_FIFO])
            .limit(10)
            .quick(quick),
        arm(Case::new("an MJCF mesh that is a FIFO", &[]))
            .prep(|d| arm_model(d, "parts.xml", None))
            .prep(|d| remove(d, "m.stl"))
            .prep(|d| fifo(d, "m.stl"))
            .fails(&[&["m.stl"], A_FIFO])
            .limit(10)
            .quick(quick),
        Case::new("a URDF mesh that is a FIFO", &[])
            .prep(|d| project(d, ""))
            .prep(arm_urdf)
            .prep(|d| fifo(d, "m.stl"))
            .args_from(|_| model_on("arm.urdf"))
            .fails(&[&["m.stl"], A_FIFO])
            .limit(10)
            .quick(quick),
        Case::new("a URDF mesh that is a folder", &[])
            .prep(|d| project(d, ""))
            .prep(arm_urdf)
            .prep(|d| mkdir(d, "m.stl"))
            .args_from(|_| model_on("arm.urdf"))
            .fails(&[&["m.stl"], A_FOLDER])
            .limit(10)
            .quick(quick),
        arm(Case::new("an MJCF texture that is a folder", &[]))
            .prep(|d| arm_model(d, "parts.xml", Some("tex.png")))
            .prep(|d| mkdir(d, "tex.png"))
            .fails(&[&["tex.png"], A_FOLDER])
            .limit(10)
            .quick(quick),
        arm(Case::new("an MJCF include of /dev/zero", &[]))
            .prep(|d| arm_model(d, "/dev/zero", None))
            .fails(&[&["/dev/zero"], A_DEVICE])
            .limit(10)
            .quick(quick),
        arm(Case::new("an MJCF include cycle", &[]))
            .prep(|d| arm_model(d, "parts.xml", None))
            .prep(|d| {
                put(
                    d,
                    "parts.xml",
                    b"<mujocoinclude><include file=\"arm.xml\"/></mujocoinclude>\n",
                )
            })
            .fails(&[&["arm.xml"], &["included twice"]])
            .limit(10)
            .quick(quick),
        arm(Case::new("MJCF files together over the size cap", &[]))
            .prep(|d| arm_model(d, "parts.xml", None))
            .prep(move |d| {
                // Sparse: the size is what counts, and it is known from the metadata.
                let f = std::fs::File::create(d.join("m.stl")).map_err(|e| e.to_string())?;
                f.set_len(total - 1000).map_err(|e| e.to_string())
            })
            .fails(&[&["arm.xml"], TOO_LARGE])
            .limit(20)
            .quick(quick),
    ]
}

/// Class 4: a model's bodies, joints and geoms and `--states` are capped before anything
/// big is allocated.
pub fn model_size_cases() -> Vec<Case> {
    let replicate = |n: usize, inner: &str| {
        format!(
            "<mujoco><worldbody><replicate count=\"{n}\" offset=\"0.1 0 0\">{inner}</replicate>\
             </worldbody></mujoco>\n"
        )
    };
    let bodies = replicate(2000, "<body><geom size=\".01\"/></body>");
    let geoms = replicate(101, &"<geom size=\".01\"/>".repeat(100));
    let mut states = String::from("[");
    for i in 0..=cobot_track::pipeline::model::MAX_STATES {
        if i > 0 {
            states.push(',');
        }
        states += "{\"q\":[0,0],\"qd\":[0,0]}";
    }
    states.push(']');
    vec![
        // 5,000 joints took 4.6 GB before the cap.
        Case::new(
            "a URDF with 5,000 joints",
            &["model", "--urdf", "big.urdf", "--q", "0", "--qd", "0"],
        )
        .file("big.urdf", chain_urdf(5000))
        .fails(&[&["big.urdf"], &["joints", "links"], LIMITED])
        .limit(10)
        .quick(2.0),
        Case::new("an MJCF with 2,000 replicated bodies", &[])
            .prep(|d| project(d, ""))
            .file("rep.xml", bodies)
            .args_from(|_| model_on("rep.xml"))
            .fails(&[&["rep.xml"], &["2000 bodies"], LIMITED])
            .limit(10)
            .quick(2.0),
        Case::new("an MJCF with 10,100 geoms", &[])
            .prep(|d| project(d, ""))
            .file("geoms.xml", geoms)
            .args_from(|_| model_on("geoms.xml"))
            .fails(&[&["geoms.xml"], &["10100 geoms"], LIMITED])
            .limit(10)
            .quick(2.0),
        Case::new(
            "model --states over the cap",
            &[
                "model",
                "--urdf",
                "two_link.urdf",
                "--states",
                "states.json",
            ],
        )
        .prep(|d| project(d, ""))
        .file("states.json", states)
        .fails(&[&["states.json"], &["states"], LIMITED])
        .limit(10)
        .quick(3.0),
    ]
}

/// The project with `l.toml` simulating `arm.xml` (an include and a mesh).
fn arm_project(d: &Path) -> Result<(), String> {
    project(d, "")?;
    arm_model(d, "parts.xml", None)?;
    put(
        d,
        "l.toml",
        rep(
            &learn_text(),
            "model = \"two_link.xml\"",
            "model = \"arm.xml\"",
        )
        .as_bytes(),
    )
}

/// Class 7: resuming after a file the model opens changed is refused, naming it.
pub fn model_file_resume_cases() -> Vec<Case> {
    vec![
        Case::new("learn --resume after an included file changed", &[])
            .prep(arm_project)
            .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
            .prep(|d| {
                let t = read(d, "parts.xml")?;
                put(d, "parts.xml", format!("{t}<!-- edited -->\n").as_bytes())
            })
            .args_from(resume_args("l.toml", "res", 2))
            .fails(&[&["parts.xml"], &["changed"]]),
        Case::new("learn --resume after a mesh changed", &[])
            .prep(arm_project)
            .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
            .prep(|d| put(d, "m.stl", &stl(0.02)))
            .args_from(resume_args("l.toml", "res", 2))
            .fails(&[&["m.stl"], &["changed"]]),
        Case::new(
            "learn --resume with the include and mesh unchanged (allowed)",
            &[],
        )
        .prep(arm_project)
        .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
        .args_from(resume_args("l.toml", "res", 2))
        .succeeds()
        .outputs(&["res", "res.checkpoint.json"]),
    ]
}

/// The caps docs/safety.md lists, each on its table row: the row naming `label` states the
/// constant's value.
#[test]
fn docs_safety_lists_the_model_caps() {
    use cobot_track::util::fsguard as g;
    let doc = repo_text("docs/safety.md");
    let row = |label: &str| -> String {
        doc.lines()
            .find(|l| l.starts_with('|') && l.contains(label))
            .unwrap_or_else(|| panic!("docs/safety.md has no table row for {label}"))
            .to_string()
    };
    let caps = [
        ("joints of a model", grouped(g::MAX_JOINTS)),
        ("bodies of a model", grouped(g::MAX_BODIES)),
        ("geoms of an MJCF", grouped(g::MAX_GEOMS)),
        (
            "include nesting",
            cobot_track::io::mjcf_files::MAX_INCLUDE_DEPTH.to_string(),
        ),
        (
            "files one model names",
            grouped(cobot_track::io::mjcf_files::MAX_MODEL_FILES as u64),
        ),
        (
            "states of one `model --states`",
            grouped(cobot_track::pipeline::model::MAX_STATES as u64),
        ),
        ("states x joints x joints", "5,000,000".to_string()),
        (
            "a model with every file it names",
            format!("{} MiB", g::MAX_MODEL_TOTAL_BYTES >> 20),
        ),
        (
            "bytes of one run's log",
            format!("{} MiB", cobot_track::scenario::MAX_LOG_BYTES >> 20),
        ),
    ];
    assert_eq!(
        cobot_track::pipeline::model::MAX_STATE_ENTRIES,
        5_000_000,
        "update the row of states x joints x joints"
    );
    for (label, value) in caps {
        let r = row(label);
        let cells: Vec<&str> = r.split('|').map(str::trim).collect();
        assert!(
            cells.iter().skip(2).any(|c| c.starts_with(value.as_str())),
            "docs/safety.md row for {label} does not state {value}: {r}"
        );
    }
}
