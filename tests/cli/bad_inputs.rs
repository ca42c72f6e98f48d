//! The bad-input suite: every case drives the binary and must exit non-zero with a one-line
//! message that names the file, key or value, show no panic, and leave no output behind.

use std::path::Path;

use crate::common::{root, run_in, Run};

/// A valid scenario exercising every part of the format (tests/scenarios/suite_base.toml with
/// absolute paths); cases edit one thing in it.
fn base() -> String {
    let m = root("models").display().to_string();
    let g = root("scenarios/paper_gains.toml").display().to_string();
    include_str!("../scenarios/suite_base.toml")
        .replacen(
            "urdf = \"two_link.urdf\"",
            &format!("urdf = \"{m}/two_link.urdf\""),
            1,
        )
        .replacen(
            "model = \"two_link.xml\"",
            &format!("model = \"{m}/two_link.xml\""),
            1,
        )
        .replacen("gains = \"gains.toml\"", &format!("gains = \"{g}\""), 1)
}

struct Case {
    what: &'static str,
    /// Files to write into the working folder (name, contents).
    files: Vec<(&'static str, String)>,
    args: Vec<String>,
    /// Must appear in the message.
    needle: String,
}

impl Case {
    fn with_file(mut self, name: &'static str, text: String) -> Self {
        self.files.insert(0, (name, text));
        self
    }
}

/// The paper's learning scenario with absolute model paths and 2 short iterations.
fn learn_text() -> String {
    std::fs::read_to_string(root("scenarios/paper_learn.toml"))
        .unwrap()
        .replace("../models/", &format!("{}/", root("models").display()))
        .replace("iterations = 500 ", "iterations = 2 ")
}

/// The paper's sweep scenario with absolute paths.
fn sweep_text() -> String {
    std::fs::read_to_string(root("scenarios/paper_sweep.toml"))
        .unwrap()
        .replace("../models/", &format!("{}/", root("models").display()))
        .replace(
            "\"paper_gains.toml\"",
            &format!("\"{}\"", root("scenarios/paper_gains.toml").display()),
        )
}

fn edit(from: &str, to: &str) -> String {
    let b = base();
    assert!(b.contains(from), "case does not apply: {from}");
    b.replacen(from, to, 1)
}

fn scenario_case(what: &'static str, text: String, needle: &str) -> Case {
    Case {
        what,
        files: vec![("s.toml", text)],
        args: vec!["run".into(), "s.toml".into(), "--out".into(), "res".into()],
        needle: needle.into(),
    }
}

/// `s.toml:LINE:1: ` for the line of `text` that holds `snippet` (lines from 1).
fn at(text: &str, snippet: &str) -> String {
    let i = text.find(snippet).expect("the snippet is in the text");
    format!("s.toml:{}:1: ", text[..i].matches('\n').count() + 1)
}

/// A scenario case whose message must start at the line of `snippet` in `text`, then say
/// `rest` (`controllers[1].bound: ...`).
fn located_case(what: &'static str, text: String, snippet: &str, rest: &str) -> Case {
    let needle = format!("{}{rest}", at(&text, snippet));
    scenario_case(what, text, &needle)
}

fn args(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn cases() -> Vec<Case> {
    let two_link = std::fs::read_to_string(root("models/two_link.urdf")).unwrap();
    let mjcf = std::fs::read_to_string(root("models/two_link.xml")).unwrap();
    let gains = std::fs::read_to_string(root("scenarios/paper_gains.toml")).unwrap();
    let m = root("models").display().to_string();
    let g = root("scenarios/paper_gains.toml").display().to_string();
    let mut v = vec![
        scenario_case(
            "TOML syntax error",
            edit("[reference]", "[reference"),
            "s.toml:",
        ),
        scenario_case(
            "unknown top-level key",
            edit("duration = 1.0", "duration = 1.0\ndurtion = 2.0"),
            "unknown field `durtion`",
        ),
        scenario_case(
            "unknown plant key",
            edit("seed = 3", "seed = 3\nsead = 4"),
            "unknown field `sead`",
        ),
        scenario_case(
            "wrong type",
            edit("duration = 1.0", "duration = \"1 s\""),
            "duration = \"1 s\"",
        ),
        scenario_case(
            "negative duration",
            edit("duration = 1.0", "duration = -1.0"),
            "duration = -1",
        ),
        scenario_case(
            "zero duration",
            edit("duration = 1.0", "duration = 0.0"),
            "duration = 0",
        ),
        scenario_case(
            "NaN duration",
            edit("duration = 1.0", "duration = nan"),
            "duration = NaN",
        ),
        scenario_case(
            "infinite duration",
            edit("duration = 1.0", "duration = inf"),
            "duration = inf",
        ),
        scenario_case(
            "missing model file",
            edit("two_link.xml", "missing.xml"),
            "missing.xml",
        ),
        scenario_case(
            "missing nominal URDF",
            edit("two_link.urdf", "missing.urdf"),
            "missing.urdf",
        ),
        scenario_case(
            "bandwidth zero",
            edit(
                "type = \"pd\"\nkp = [10.0, 10.0]\nkd = [5.0, 5.0]",
                "type = \"pd\"\ngains = { bandwidth = 0.0, damping_ratio = 1.0 }",
            ),
            "controllers[0] (PD).gains.bandwidth = 0: must be a number > 0",
        ),
        scenario_case(
            "negative bandwidth",
            edit(
                "type = \"pd\"\nkp = [10.0, 10.0]\nkd = [5.0, 5.0]",
                "type = \"pd\"\ngains = { bandwidth = -8.0, damping_ratio = 1.0 }",
            ),
            "gains.bandwidth = -8",
        ),
        scenario_case(
            "gain rule without damping ratio",
            edit(
                "type = \"pd\"\nkp = [10.0, 10.0]\nkd = [5.0, 5.0]",
                "type = \"pd\"\ngains = { bandwidth = 8.0 }",
            ),
            "damping_ratio",
        ),
        scenario_case(
            "neither gains nor a rule",
            edit("type = \"pd\"\nkp = [10.0, 10.0]\nkd = [5.0, 5.0]", "type = \"pd\""),
            "give kp and kd",
        ),
        scenario_case(
            "gains disagreeing with their rule",
            edit(
                "type = \"pd\"\nkp = [10.0, 10.0]\nkd = [5.0, 5.0]",
                "type = \"pd\"\nkp = [10.0, 10.0]\nkd = [5.0, 5.0]\ngains = { bandwidth = 8.0, damping_ratio = 1.0 }",
            ),
            "disagree",
        ),
        scenario_case(
            "control period not a multiple",
            edit("control_period = 0.002", "control_period = 0.0025"),
            "plant.control_period = 0.0025",
        ),
        scenario_case(
            "negative delay",
            edit(
                "control_period = 0.002",
                "control_period = 0.002\n[plant.sampling]\ndelay = -0.001",
            ),
            "plant.sampling.delay = -0.001",
        ),
        scenario_case(
            "delay not a multiple of the timestep",
            edit(
                "control_period = 0.002",
                "control_period = 0.002\n[plant.sampling]\ndelay = 0.0015",
            ),
            "plant.sampling.delay = 0.0015",
        ),
        scenario_case(
            "delay below one physics step",
            edit(
                "control_period = 0.002",
                "control_period = 0.002\n[plant.sampling]\ndelay = 0.0004",
            ),
            "whole multiple of the timestep",
        ),
        scenario_case(
            "delay longer than the run",
            edit(
                "control_period = 0.002",
                "control_period = 0.002\n[plant.sampling]\ndelay = 2.0",
            ),
            "shorter than the run",
        ),
        scenario_case(
            "NaN delay",
            edit(
                "control_period = 0.002",
                "control_period = 0.002\n[plant.sampling]\ndelay = nan",
            ),
            "plant.sampling.delay = NaN",
        ),
        scenario_case(
            "zero counts per revolution",
            edit(
                "control_period = 0.002",
                "control_period = 0.002\n[plant.sampling]\nencoder_counts = 0",
            ),
            "plant.sampling.encoder_counts = 0",
        ),
        scenario_case(
            "negative counts per revolution",
            edit(
                "control_period = 0.002",
                "control_period = 0.002\n[plant.sampling]\nencoder_counts = -4096",
            ),
            "plant.sampling.encoder_counts = -4096",
        ),
        scenario_case(
            "infinite counts per revolution",
            edit(
                "control_period = 0.002",
                "control_period = 0.002\n[plant.sampling]\nencoder_counts = inf",
            ),
            "plant.sampling.encoder_counts = inf",
        ),
        scenario_case(
            "counts for the wrong number of joints",
            edit(
                "control_period = 0.002",
                "control_period = 0.002\n[plant.sampling]\nencoder_counts = [4096.0]",
            ),
            "has 1 entries but the arm has 2",
        ),
        scenario_case(
            "velocity cut-off above Nyquist",
            edit(
                "control_period = 0.002",
                "control_period = 0.002\n[plant.sampling]\nvelocity = \"filtered\"\nvelocity_cutoff_hz = 300.0",
            ),
            "below the Nyquist rate 250 Hz",
        ),
        scenario_case(
            "velocity cut-off at zero",
            edit(
                "control_period = 0.002",
                "control_period = 0.002\n[plant.sampling]\nvelocity = \"filtered\"\nvelocity_cutoff_hz = 0.0",
            ),
            "plant.sampling.velocity_cutoff_hz = 0",
        ),
        scenario_case(
            "filtered velocity without a cut-off",
            edit(
                "control_period = 0.002",
                "control_period = 0.002\n[plant.sampling]\nvelocity = \"filtered\"",
            ),
            "needs plant.sampling.velocity_cutoff_hz",
        ),
        scenario_case(
            "a cut-off for a measured velocity",
            edit(
                "control_period = 0.002",
                "control_period = 0.002\n[plant.sampling]\nvelocity_cutoff_hz = 50.0",
            ),
            "applies only to velocity",
        ),
        scenario_case(
            "velocity noise on a filtered velocity",
            edit(
                "control_period = 0.002",
                "control_period = 0.002\n[plant.sampling]\nvelocity = \"filtered\"\nvelocity_cutoff_hz = 50.0",
            ),
            "sensor_noise.qd_std",
        ),
        scenario_case(
            "unknown sampling key",
            edit(
                "control_period = 0.002",
                "control_period = 0.002\n[plant.sampling]\nlatency = 0.001",
            ),
            "latency",
        ),
        scenario_case(
            "negative timestep",
            edit("timestep = 0.001", "timestep = -0.001"),
            "plant.timestep = -0.001",
        ),
        scenario_case(
            "unknown integrator",
            edit("integrator = \"rk4\"", "integrator = \"rk5\""),
            "rk5",
        ),
        scenario_case(
            "NaN gain",
            edit(
                "kp = [10.0, 10.0]\nkd = [5.0, 5.0]\ns",
                "kp = [nan, 10.0]\nkd = [5.0, 5.0]\ns",
            ),
            "controllers[1] (PDR).kp, joint 1 = NaN",
        ),
        scenario_case(
            "negative gain",
            edit("kd = [5.0, 5.0]", "kd = [5.0, -5.0]"),
            "controllers[0] (PD).kd, joint 2 = -5",
        ),
        scenario_case(
            "zero kappa",
            edit("kappa = 0.5", "kappa = 0.0"),
            "kappa = 0",
        ),
        scenario_case(
            "gain vector too long",
            edit("kp = [10.0, 10.0]", "kp = [10.0, 10.0, 10.0]"),
            "kp has 3 entries but the arm has 2",
        ),
        scenario_case(
            "reference of the wrong length",
            edit("q = [0.2, -0.1]", "q = [0.2]"),
            "reference.points[1].q has 1 entries",
        ),
        scenario_case(
            "sensor noise of the wrong length",
            edit("qd_std = [0.001, 0.001]", "qd_std = [0.001]"),
            "sensor_noise.qd_std has 1 entries",
        ),
        scenario_case(
            "negative mass scale",
            edit("mass_scale = 1.3", "mass_scale = -1.3"),
            "mass_scale = -1.3",
        ),
        scenario_case(
            "unknown body",
            edit("body = \"link2\"", "body = \"forearm\""),
            "'forearm'",
        ),
        scenario_case(
            "unknown joint",
            edit("joint = \"joint1\"\ndamping", "joint = \"wrist\"\ndamping"),
            "'wrist'",
        ),
        scenario_case(
            "damping and damping_scale",
            edit("damping = 0.4", "damping = 0.4\ndamping_scale = 2.0"),
            "damping or damping_scale",
        ),
        scenario_case(
            "negative payload mass",
            edit("mass = 0.2", "mass = -0.2"),
            "payload.mass = -0.2",
        ),
        scenario_case(
            "payload offset of four numbers",
            edit("offset = [0.278, 0.0, 0.0]", "offset = [0.278, 0.0, 0.0, 99.0]"),
            "give 3 numbers; got 4 numbers",
        ),
        scenario_case(
            "payload inertia of six numbers",
            edit("mass = 0.2\n", "mass = 0.2\ninertia = [0.01, 0.01, 0.01, 5.0, 0.0, 0.0]\n"),
            "give 3 numbers; got 6 numbers",
        ),
        scenario_case(
            "unknown disturbance kind",
            edit("kind = \"sine\"", "kind = \"square\""),
            "square",
        ),
        scenario_case(
            "waypoints out of order",
            edit("time = 0.5", "time = 0.0"),
            "waypoint times must increase",
        ),
        scenario_case(
            "duplicate controller names",
            edit("name = \"PDR\"", "name = \"PD\""),
            "'PD' is used twice",
        ),
        scenario_case(
            "controller name with a slash",
            edit("name = \"PDR\"", "name = \"a/b\""),
            "'a/b'",
        ),
        scenario_case(
            "steady-state window longer than the run",
            edit("steady_state_window = 0.5", "steady_state_window = 5.0"),
            "metrics.steady_state_window = 5",
        ),
        scenario_case(
            "initial state of the wrong length",
            edit("[initial]\nq = [0.0, 0.0]", "[initial]\nq = [0.0]"),
            "initial.q has 1 entries",
        ),
        scenario_case(
            "no controllers",
            base().split("[[controllers]]").next().unwrap().replacen(
                "duration = 1.0",
                "duration = 1.0\ncontrollers = []",
                1,
            ),
            "no controller",
        ),
        scenario_case(
            "NUL in a body name",
            edit("body = \"link2\"", "body = \"li\\u0000nk2\""),
            "plant.perturbation.bodies[0].body",
        ),
        scenario_case(
            "nominal and plant of different arms",
            edit(
                &format!("{m}/two_link.urdf"),
                &root("tests/models/spatial4.urdf").display().to_string(),
            )
            .replace("dynamics = \"closed_form\"", "dynamics = \"chain\""),
            "has 4 joints but plant.model",
        ),
        scenario_case(
            "closed form on a spatial arm",
            edit(
                &format!("{m}/two_link.urdf"),
                &root("tests/models/spatial4.urdf").display().to_string(),
            ),
            "not the planar 2-link arm",
        ),
        Case {
            what: "gains file from another arm",
            files: vec![
                (
                    "g.toml",
                    gains.replace(
                        "joints = [\"joint1\", \"joint2\"]",
                        "joints = [\"a\", \"b\", \"c\"]",
                    ),
                ),
                ("s.toml", edit(&g, "g.toml")),
            ],
            args: args(&["run", "s.toml", "--out", "res"]),
            needle: "g.toml: the gains are for joints".into(),
        },
        scenario_case(
            "missing gains file",
            edit(&g, "nope_gains.toml"),
            "nope_gains.toml",
        ),
        Case {
            what: "malformed gains file",
            files: vec![
                ("g.toml", "kp = [1, 2".into()),
                ("s.toml", edit(&g, "g.toml")),
            ],
            args: args(&["run", "s.toml", "--out", "res"]),
            needle: "g.toml:".into(),
        },
        Case {
            what: "model that does not compile",
            files: vec![
                (
                    "arm.xml",
                    mjcf.replace(
                        "diaginertia=\"0.001 0.116 0.116\"",
                        "diaginertia=\"0.001 0.116 0.5\"",
                    ),
                ),
                ("s.toml", edit(&format!("{m}/two_link.xml"), "arm.xml")),
            ],
            args: args(&["run", "s.toml", "--out", "res"]),
            needle: "MuJoCo could not load arm.xml".into(),
        },
        Case {
            what: "malformed MJCF",
            files: vec![
                ("arm.xml", "<mujoco><worldbody>".into()),
                ("s.toml", edit(&format!("{m}/two_link.xml"), "arm.xml")),
            ],
            args: args(&["run", "s.toml", "--out", "res"]),
            needle: "arm.xml".into(),
        },
        Case {
            what: "negative mass in the nominal URDF",
            files: vec![
                (
                    "arm.urdf",
                    two_link.replace("<mass value=\"4.8152\"/>", "<mass value=\"-4.8152\"/>"),
                ),
                ("s.toml", edit(&format!("{m}/two_link.urdf"), "arm.urdf")),
            ],
            args: args(&["run", "s.toml", "--out", "res"]),
            needle: "link 'link1': mass -4.8152".into(),
        },
        Case {
            what: "unreadable scenario (a folder)",
            files: vec![("s.toml/keep", String::new())],
            args: args(&["run", "s.toml", "--out", "res"]),
            needle: "scenario s.toml is a folder, not a regular file".into(),
        },
        Case {
            what: "output path is a file",
            files: vec![("s.toml", base()), ("res", "not a folder".into())],
            args: args(&["run", "s.toml", "--out", "res"]),
            needle: "res exists and is not a folder".into(),
        },
        Case {
            what: "learn on a scenario without [learning]",
            files: vec![("s.toml", base())],
            args: args(&["learn", "s.toml", "--out", "res"]),
            needle: "no [learning] table".into(),
        },
        Case {
            what: "unknown subcommand",
            files: vec![],
            args: args(&["frobnicate"]),
            needle: "unrecognized subcommand 'frobnicate'".into(),
        },
        Case {
            what: "missing --out",
            files: vec![("s.toml", base())],
            args: args(&["run", "s.toml"]),
            needle: "--out".into(),
        },
        Case {
            what: "non-numeric state",
            files: vec![],
            args: vec![
                "model".into(),
                "--urdf".into(),
                root("models/two_link.urdf").display().to_string(),
                "--q".into(),
                "a,b".into(),
                "--qd".into(),
                "0,0".into(),
            ],
            needle: "invalid value 'a' for '--q".into(),
        },
        Case {
            what: "check without golden files",
            files: vec![("s.toml", base())],
            args: args(&["check", "s.toml", "--baseline", "golden"]),
            needle: "golden/base.json".into(),
        },
        Case {
            what: "the current folder as output",
            files: vec![("s.toml", base())],
            args: args(&["run", "s.toml", "--out", ".", "--force"]),
            needle: "output folder .: name a folder of its own".into(),
        },
        Case {
            what: "a parent folder as output",
            files: vec![("s.toml", base())],
            args: args(&["run", "s.toml", "--out", "..", "--force"]),
            needle: "output folder ..".into(),
        },
        scenario_case("a body perturbed twice", edit("[[plant.perturbation.joints]]", "[[plant.perturbation.bodies]]\nbody = \"link2\"\nmass_scale = 1.1\n[[plant.perturbation.joints]]"), "'link2' is declared twice"),
        scenario_case("a body that does not move", edit("body = \"link2\"", "body = \"base\""), "'base' is fixed to the world"),
        scenario_case("a run shorter than one control period", edit("duration = 1.0", "duration = 0.0004"), "shorter than one control period"),
        scenario_case("a steady-state window shorter than one control period", edit("steady_state_window = 0.5", "steady_state_window = 0.0005"), "at least one control period"),
        scenario_case("two links with one name", edit(&format!("{m}/two_link.urdf"), "arm.urdf"), "two links are named 'link2'")
            .with_file("arm.urdf", two_link.replace("<link name=\"tip\"/>", "<link name=\"tip\"/>\n  <link name=\"link2\"/>")),
        Case {
            what: "zero learning iterations",
            files: vec![("l.toml", learn_text())],
            args: args(&["learn", "l.toml", "--out", "res", "--iterations", "0"]),
            needle: "--iterations 0".into(),
        },
        Case {
            what: "a NaN dither separation",
            files: vec![("l.toml", learn_text().replace("divergence_penalty = 10.0", "divergence_penalty = 10.0\nmin_separation = nan"))],
            args: args(&["learn", "l.toml", "--out", "res"]),
            needle: "learning.es.min_separation = NaN".into(),
        },
        Case {
            what: "an absurd sample count",
            files: vec![("w.toml", sweep_text())],
            args: args(&["sweep", "w.toml", "--samples", "18446744073709551615", "--out", "res"]),
            needle: "--samples 18446744073709551615".into(),
        },
        Case {
            what: "a scenario name that escapes the baseline folder",
            files: vec![("s.toml", edit("name = \"base\"", "name = \"../escape\""))],
            args: args(&["check", "s.toml", "--baseline", "golden", "--update"]),
            needle: "cannot name a golden file".into(),
        },
        scenario_case("a reference that overflows", edit("[reference]\ntype = \"waypoints\"\npoints = [{ time = 0.0, q = [0.0, 0.0] }, { time = 0.5, q = [0.2, -0.1] }]", "[reference]\ntype = \"sine\"\namplitude = [1.0, 1.0]\nfrequency = [1e300, 1.0]"), "reference: position, velocity or acceleration is not finite"),
    ];
    v.extend(message_cases(&m, &mjcf));
    v.retain(|c| !c.needle.is_empty());
    v
}

/// Errors inside tagged tables name the entry, key and line; forms are listed; numbers are
/// short; joints are named as what they are; hints fit the format.
fn message_cases(m: &str, mjcf: &str) -> Vec<Case> {
    let pdr = "name = \"PDR\"";
    vec![
        located_case(
            "bound = 5 in the second controller",
            edit("bound = { d0 = 1.0, d1 = 0.5 }", "bound = 5"),
            "bound = 5",
            "controllers[1].bound: got 5; give \"derived\" or a table { d0, d1, d2 } (at `bound = 5`)",
        ),
        located_case(
            "kappa = \"x\" in the second controller",
            edit("kappa = 0.5", "kappa = \"x\""),
            "kappa = \"x\"",
            "controllers[1].kappa: invalid type: string \"x\", expected a number, or a list",
        ),
        located_case(
            "an unknown key in the third controller",
            edit("name = \"PDRF\"", "name = \"PDRF\"\nkapa = 1"),
            "kapa = 1",
            "controllers[2].kapa: unknown field `kapa`",
        ),
        {
            // The parser places this one itself, at the value (column 8).
            let text = edit("type = \"pdr\"", "type = \"pdx\"");
            let needle = at(&text, "type = \"pdx\"").replace(":1: ", ":8: ")
                + "controllers[1].type: unknown variant `pdx`, expected one of `pd`, `pdr`";
            scenario_case("an unknown controller type in the second controller", text, &needle)
        },
        located_case(
            "a missing key in the second controller names its header",
            edit("s = [5.0, 5.0]\nkappa = 0.5\nbound = { d0 = 1.0, d1", "kappa = 0.5\nbound = { d0 = 1.0, d1"),
            &format!("[[controllers]]\n{pdr}"),
            "controllers[1]: missing field `s`",
        ),
        located_case(
            "a wrong type in a disturbance term",
            edit("amplitude = 0.3", "amplitude = \"x\""),
            "amplitude = \"x\"",
            "plant.perturbation.disturbance[0].amplitude: invalid type: string \"x\", expected a number",
        ),
        located_case(
            "a waypoint of the reference with a wrong type",
            edit("type = \"waypoints\"", "type = \"waypoints\"\npoint = 1"),
            "point = 1",
            "reference.point: unknown field `point`",
        ),
        scenario_case(
            "gains = 5 lists the forms of gains",
            edit("type = \"pd\"\nkp = [10.0, 10.0]\nkd = [5.0, 5.0]", "type = \"pd\"\ngains = 5"),
            "controllers[0].gains: got 5; give a rule { bandwidth, damping_ratio, inertia_floor (optional) } (a gains file path (string) is for type = \"pdrf\")",
        ),
        scenario_case(
            "a reference offset that is neither pose nor keyframe",
            edit(
                "[reference]\ntype = \"waypoints\"\npoints = [{ time = 0.0, q = [0.0, 0.0] }, { time = 0.5, q = [0.2, -0.1] }]",
                "[reference]\ntype = \"sine\"\namplitude = [0.1, 0.1]\nfrequency = [1.0, 1.0]\noffset = 5",
            ),
            "reference.offset: got 5; give a list of joint values (numbers) or the name of a keyframe (string)",
        ),
        Case {
            what: "frequencies = \"aut\" lists the forms",
            files: vec![("l.toml", learn_text().replace("frequencies = [1.97, 1.19, 2.75, 0.39]", "frequencies = \"aut\""))],
            args: args(&["learn", "l.toml", "--out", "res"]),
            needle: "learning.es.frequencies: got \"aut\"; give a list of frequencies [rad/s], one per gain, or \"auto\"".into(),
        },
        scenario_case(
            "a kappa of -1234567 prints in exponent form",
            edit("kappa = 0.5", "kappa = -1234567.0"),
            "controllers[1] (PDR).kappa = -1.234567e6: must be a finite number > 0",
        ),
        scenario_case(
            "a ball joint is named as such",
            edit(&format!("{m}/two_link.xml"), "ball.xml"),
            "joint 'joint1' of ball.xml is a ball joint",
        )
        .with_file("ball.xml", mjcf.replace("<joint name=\"joint1\" damping=\"0.2\"/>", "<joint name=\"joint1\" type=\"ball\" damping=\"0.2\"/>")),
        Case {
            what: "a URDF plant's render-size hint fits a URDF",
            files: vec![("s.toml", edit(&format!("{m}/two_link.xml"), &format!("{m}/two_link.urdf")))],
            args: args(&["render", "s.toml", "--controller", "PD", "--out", "r", "--width", "5000"]),
            needle: "a URDF plant renders at most 4096x4096".into(),
        },
        Case {
            what: "model --states with --joints",
            files: vec![("states.json", "[{\"q\": [0.0, 0.0], \"qd\": [0.0, 0.0]}]".into())],
            args: args(&["model", "--nominal", &format!("{m}/two_link.urdf"), "--states", "states.json", "--joints", "joint1"]),
            needle: "--joints and --joint-map need the MuJoCo side".into(),
        },
    ]
}

fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = walk(dir);
    v.sort();
    v
}

fn walk(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let e = e.unwrap();
        let p = e.path();
        out.push(p.strip_prefix(dir).unwrap().display().to_string());
        if p.is_dir() {
            out.extend(
                walk(&p)
                    .into_iter()
                    .map(|s| format!("{}/{s}", e.file_name().to_string_lossy())),
            );
        }
    }
    out
}

fn check(c: &Case, r: &Run, before: &[String], after: &[String]) -> Result<(), String> {
    if r.code == 0 {
        return Err("exited 0".into());
    }
    if r.stderr.contains("panicked") {
        return Err(format!("panicked: {}", r.stderr));
    }
    let lines: Vec<&str> = r.stderr.lines().collect();
    if lines.len() != 1 || !lines[0].starts_with("error: ") {
        return Err(format!("not one error line: {:?}", r.stderr));
    }
    if !lines[0].contains(&c.needle) {
        return Err(format!("message lacks '{}': {}", c.needle, lines[0]));
    }
    if before != after {
        return Err(format!("left output behind: {before:?} -> {after:?}"));
    }
    Ok(())
}

#[test]
fn every_bad_input_fails_cleanly() {
    let cases = cases();
    let mut failures = Vec::new();
    for c in &cases {
        let dir = tempfile::tempdir().unwrap();
        for (name, text) in &c.files {
            let p = dir.path().join(name);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            if !name.ends_with("/keep") {
                std::fs::write(&p, text).unwrap();
            }
        }
        let before = entries(dir.path());
        let a: Vec<&str> = c.args.iter().map(String::as_str).collect();
        let r = run_in(dir.path(), &a);
        let after = entries(dir.path());
        if let Err(why) = check(c, &r, &before, &after) {
            failures.push(format!("{}: {why}", c.what));
        }
    }
    let passed = cases.len() - failures.len();
    println!("bad inputs tried: {}, passed: {passed}", cases.len());
    assert!(cases.len() >= 30);
    assert!(
        failures.is_empty(),
        "{} failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn the_base_scenario_of_the_suite_is_valid() {
    // Otherwise the cases would fail for the wrong reason.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), base()).unwrap();
    let r = run_in(dir.path(), &["run", "s.toml", "--out", "res"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
}

/// `[learning]` with the box as factors of the start gains (`min`, `max` set to the
/// arguments) instead of `[learning.es] min, max`.
fn learn_with_box(min: &str, max: &str) -> String {
    let t = learn_text();
    let es = t.find("\nmin = [").expect("paper_learn.toml has an es box");
    let end = t[es + 1..].find("\nmax = [").map(|i| es + 1 + i).unwrap();
    let end = end + 1 + t[end + 1..].find('\n').unwrap();
    let t = format!("{}{}", &t[..es], &t[end..]);
    t.replacen(
        "[learning]\n",
        &format!("[learning]\nmin = {min}\nmax = {max}\n"),
        1,
    )
}

/// `[learning.es] min`, `max` of paper_learn.toml set to the arguments.
fn learn_with_es_box(min: &str, max: &str) -> String {
    let t = learn_with_box("", "");
    let t = t.replacen("[learning]\nmin = \nmax = \n", "[learning]\n", 1);
    t.replacen(
        "[learning.es]\n",
        &format!("[learning.es]\nmin = {min}\nmax = {max}\n"),
        1,
    )
}

/// A `learn` case on `l.toml`.
fn learn_case(what: &'static str, text: String, needle: &str) -> Case {
    Case {
        what,
        files: vec![("l.toml", text)],
        args: args(&["learn", "l.toml", "--out", "res"]),
        needle: needle.into(),
    }
}

/// Wildcards and lists of bodies and joints, factor bounds of learning and the inertia
/// floor of a bandwidth rule (real arms without friction).
fn real_arms_cases() -> Vec<Case> {
    let rule = |floor: &str| {
        edit(
            "kp = [10.0, 10.0]\nkd = [5.0, 5.0]\n[[controllers]]\nname = \"PDR\"",
            &format!(
                "gains = {{ bandwidth = 5.0, damping_ratio = 1.0, inertia_floor = {floor} }}\n[[controllers]]\nname = \"PDR\""
            ),
        )
    };
    vec![
        scenario_case(
            "a wildcard body and an explicit one",
            edit("body = \"link2\"\nmass_scale = 1.3", "body = \"*\"\nmass_scale = 1.1\n[[plant.perturbation.bodies]]\nbody = \"link2\"\nmass_scale = 1.3"),
            "plant.perturbation.bodies[1]: body 'link2' is also covered by plant.perturbation.bodies[0]",
        ),
        scenario_case(
            "body and bodies together",
            edit("body = \"link2\"", "body = \"link2\"\nbodies = [\"link1\"]"),
            "plant.perturbation.bodies[0]: give body or bodies, not both",
        ),
        scenario_case(
            "an unknown body in a list",
            edit("body = \"link2\"", "bodies = [\"link2\", \"link9\"]"),
            "plant.perturbation.bodies[0].bodies[1] = 'link9': no such body",
        ),
        scenario_case(
            "a joint listed twice",
            edit("joint = \"joint1\"\ndamping = 0.4", "joints = [\"joint1\", \"joint1\"]\ndamping = 0.4"),
            "plant.perturbation.joints[0].joints[1] = 'joint1' is listed twice",
        ),
        scenario_case(
            "a perturbation entry naming nothing",
            edit("joint = \"joint1\"\ndamping = 0.4", "damping = 0.4"),
            "plant.perturbation.joints[0]: give joint",
        ),
        scenario_case(
            "an uncertainty wildcard and an explicit joint",
            edit(
                "[reference]",
                "[[uncertainty.joints]]\njoint = \"*\"\ndamping = [0.1, 0.5]\n[[uncertainty.joints]]\njoint = \"joint2\"\ndamping = [0.1, 0.9]\n[reference]",
            ),
            "uncertainty.joints[1]: joint 'joint2' is also covered by uncertainty.joints[0]",
        ),
        scenario_case("an inertia floor fraction of 0", rule("{ fraction = 0.0 }"), "gains.inertia_floor.fraction = 0"),
        scenario_case("an infinite inertia floor", rule("{ inertia = inf }"), "gains.inertia_floor.inertia = inf"),
        scenario_case(
            "an unknown inertia floor",
            rule("\"armature\""),
            "gains: inertia_floor: got \"armature\"; give { fraction = f } or { inertia = x }",
        ),
        scenario_case(
            "an inertia floor that is a bare number",
            rule("0.05"),
            "gains: inertia_floor: got 0.05; give { fraction = f } or { inertia = x }",
        ),
        scenario_case(
            "an inertia floor with both forms",
            rule("{ fraction = 0.05, inertia = 1 }"),
            "gains: inertia_floor: got a table with 2 keys; give { fraction = f } or { inertia = x }",
        ),
        scenario_case(
            "an inertia floor with a string value",
            rule("{ inertia = \"big\" }"),
            "gains: inertia_floor: got inertia = \"big\"; give { fraction = f } or { inertia = x }",
        ),
        scenario_case(
            "a pdrf controller whose gains are a number",
            edit(
                &format!("gains = \"{}\"", root("scenarios/paper_gains.toml").display()),
                "gains = 7",
            ),
            "controllers[2].gains: got 7; type = \"pdrf\" wants a gains file path (string) written by learn (a rule { bandwidth, damping_ratio } is for pd, pdr and computed_torque)",
        ),
        scenario_case(
            "an inertia floor on computed torque",
            edit(
                "[[controllers]]\nname = \"PD\"",
                "[[controllers]]\nname = \"CT\"\ntype = \"computed_torque\"\ngains = { bandwidth = 5.0, damping_ratio = 1.0, inertia_floor = { fraction = 0.1 } }\n[[controllers]]\nname = \"PD\"",
            ),
            "the floor is for pd and pdr",
        ),
        Case {
            what: "a learning bound that is not a factor",
            files: vec![("l.toml", learn_with_box("\"0.1x\"", "\"x10\""))],
            args: args(&["learn", "l.toml", "--out", "res"]),
            needle: "learning.min = \"0.1x\": a bound is a number or a factor of the start gain".into(),
        },
        Case {
            what: "a negative learning factor",
            files: vec![("l.toml", learn_with_box("\"x0.1\"", "[\"x10\", \"x-1\", 100.0, 50.0]"))],
            args: args(&["learn", "l.toml", "--out", "res"]),
            needle: "learning.max[1] = \"x-1\"".into(),
        },
        learn_case(
            "a learning bound that is true",
            learn_with_box("true", "\"x10\""),
            "learning.min: got true; give a list of numbers (one per gain), a factor \"xF\" of the start gains (\"x0.1\"), or a list mixing numbers and factors",
        ),
        learn_case(
            "a learning bound list holding true",
            learn_with_box("\"x0.1\"", "[\"x10\", true, 100.0, 50.0]"),
            "learning.max: got true in entry 2; give a list of numbers",
        ),
        learn_case(
            "a factor list with one entry per joint",
            learn_with_box("[\"x0.1\", \"x0.1\"]", "\"x10\""),
            "learning.min has 2 entries but there are 4 gains (kp and kd of 2 joints)",
        ),
        learn_case(
            "a factor that overflows",
            learn_with_box("\"x1e308\"", "\"x10\""),
            "learning.min, gain kp1 = \"x1e308\": the factor times the start gain 10 is not finite",
        ),
        learn_case(
            "a factor with a space",
            learn_with_box("\"x 0.1\"", "\"x10\""),
            "learning.min = \"x 0.1\": a bound is a number or a factor of the start gain such as \"x0.1\" (x immediately followed by a finite number > 0, no spaces)",
        ),
        learn_case(
            "a factor box far above the start gains",
            learn_with_box("\"x20\"", "\"x1e6\""),
            "learning: the start gain kp1 = 10 lies outside [min, max] = [200, 1e7]",
        ),
        learn_case(
            "a factor box in learning.es that leaves out the start gains",
            learn_with_es_box("\"x2\"", "[\"x10\", 100.0, \"x10\", \"x10\"]"),
            "learning.es: the start gain kp1 = 10 lies outside [min, max] = [20, 100]",
        ),
        learn_case(
            "a learning.es bound list holding true",
            learn_with_es_box("[\"x0.1\", 1.0, \"x0.1\", true]", "\"x10\""),
            "learning.es.min: got true in entry 4; give a list of numbers",
        ),
        Case {
            what: "a factor box that leaves out the start gains",
            files: vec![("l.toml", learn_with_box("\"x2\"", "\"x10\""))],
            args: args(&["learn", "l.toml", "--out", "res"]),
            needle: "lies outside [min, max]".into(),
        },
    ]
}

#[test]
fn real_arms_keys_fail_cleanly() {
    let cases = real_arms_cases();
    let mut failures = Vec::new();
    for c in &cases {
        let dir = tempfile::tempdir().unwrap();
        for (name, text) in &c.files {
            std::fs::write(dir.path().join(name), text).unwrap();
        }
        let before = entries(dir.path());
        let a: Vec<&str> = c.args.iter().map(String::as_str).collect();
        let r = run_in(dir.path(), &a);
        let after = entries(dir.path());
        if let Err(why) = check(c, &r, &before, &after) {
            failures.push(format!("{}: {why}", c.what));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn real_arms_wildcards_expand_in_the_resolved_scenario() {
    // `*` is every body of a controlled joint; a list names joints; the resolved scenario
    // records one entry per name, and it reruns.
    let text = edit("body = \"link2\"", "body = \"*\"").replacen(
        "joint = \"joint1\"\ndamping",
        "joints = [\"joint1\", \"joint2\"]\ndamping",
        1,
    );
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), text).unwrap();
    let r = run_in(dir.path(), &["run", "s.toml", "--out", "res"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let resolved = std::fs::read_to_string(dir.path().join("res/scenario.resolved.toml")).unwrap();
    let v: toml::Value = toml::from_str(&resolved).unwrap();
    let p = &v["plant"]["perturbation"];
    let names = |k: &str, f: &str| -> Vec<String> {
        p[k].as_array()
            .unwrap()
            .iter()
            .map(|e| e[f].as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(names("bodies", "body"), ["link1", "link2"]);
    assert_eq!(names("joints", "joint"), ["joint1", "joint2"]);
    assert!(p["bodies"]
        .as_array()
        .unwrap()
        .iter()
        .all(|b| b["mass_scale"].as_float() == Some(1.3)));
    assert!(p["joints"]
        .as_array()
        .unwrap()
        .iter()
        .all(|j| j["damping"].as_float() == Some(0.4)));
    assert!(!resolved.contains("\"*\""));
    std::fs::write(dir.path().join("again.toml"), &resolved).unwrap();
    let r = run_in(dir.path(), &["run", "again.toml", "--out", "res2"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
}

#[test]
fn real_arms_factor_bounds_are_recorded_as_numbers() {
    // Start gains Kp = (10, 10), Kd = (5, 5) (paper_learn.toml).
    let dir = tempfile::tempdir().unwrap();
    let text = learn_with_box("\"x0.1\"", "[\"x200\", 200.0, \"x50\", \"x10\"]");
    std::fs::write(dir.path().join("l.toml"), text).unwrap();
    let r = run_in(dir.path(), &["learn", "l.toml", "--out", "res"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    // Printed as the files write it.
    assert!(r.stdout.contains("stopped = budget"), "{}", r.stdout);
    assert!(r.stdout.contains("kp1 inside"), "{}", r.stdout);
    let resolved = std::fs::read_to_string(dir.path().join("res/scenario.resolved.toml")).unwrap();
    let v: toml::Value = toml::from_str(&resolved).unwrap();
    let nums = |k: &str| -> Vec<f64> {
        v["learning"][k]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_float().unwrap())
            .collect()
    };
    assert_eq!(nums("min"), [1.0, 0.5, 1.0, 0.5]);
    assert_eq!(nums("max"), [2000.0, 200.0, 500.0, 50.0]);
    let gains = std::fs::read_to_string(dir.path().join("res/gains.toml")).unwrap();
    let g: toml::Value = toml::from_str(&gains).unwrap();
    let maxes: Vec<f64> = g["position"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["max"].as_float().unwrap())
        .collect();
    assert_eq!(maxes, [2000.0, 200.0, 500.0, 50.0]);
}

#[test]
fn real_arms_factor_bounds_in_learning_es_are_recorded_as_numbers() {
    // Start gains Kp = (10, 10), Kd = (5, 5); `[learning.es]` takes the same forms as
    // `[learning]`, and the resolved scenario records the numbers there, and reruns.
    let dir = tempfile::tempdir().unwrap();
    let text = learn_with_es_box("\"x0.1\"", "[\"x200\", 200.0, \"x50\", \"x10\"]");
    std::fs::write(dir.path().join("l.toml"), text).unwrap();
    let r = run_in(dir.path(), &["learn", "l.toml", "--out", "res"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let resolved = std::fs::read_to_string(dir.path().join("res/scenario.resolved.toml")).unwrap();
    let v: toml::Value = toml::from_str(&resolved).unwrap();
    let nums = |k: &str| -> Vec<f64> {
        v["learning"]["es"][k]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_float().unwrap())
            .collect()
    };
    assert_eq!(nums("min"), [1.0, 0.5, 1.0, 0.5]);
    assert_eq!(nums("max"), [2000.0, 200.0, 500.0, 50.0]);
    assert!(v["learning"].get("min").is_none(), "{resolved}");
    std::fs::write(dir.path().join("again.toml"), &resolved).unwrap();
    let r = run_in(dir.path(), &["learn", "again.toml", "--out", "res2"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
}
