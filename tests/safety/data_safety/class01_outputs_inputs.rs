//! Data safety, class 1: an output that is, holds, or lies inside an input.

use std::path::Path;

use super::harness::*;

pub fn cases() -> Vec<Case> {
    let golden_prep = |d: &Path| golden(d);
    vec![
        Case::new(
            "run --out the folder that holds the scenario and the models",
            &["run", "proj/s.toml", "--out", "proj", "--force"],
        )
        .prep(|d| project(d, "proj"))
        .fails(&[&["s.toml", "inside", "contains", "input"]]),
        Case::new(
            "run --out the models folder",
            &["run", "s.toml", "--out", "models", "--force"],
        )
        .prep(|d| project(d, "models"))
        .prep(|d| put(d, "s.toml", nested("models/", &base()).as_bytes()))
        .fails(&[&["two_link", "inside", "contains", "input"]]),
        Case::new(
            "run --out the scenario file itself",
            &["run", "s.toml", "--out", "s.toml", "--force"],
        )
        .in_project()
        .fails(&[&["s.toml"]]),
        Case::new(
            "run through a symlinked folder --out the real folder",
            &["run", "lnk/s.toml", "--out", "proj", "--force"],
        )
        .prep(|d| project(d, "proj"))
        .prep(|d| symlink(d, "lnk", "proj"))
        .fails(&[&["s.toml", "inside", "contains", "input"]]),
        Case::new(
            "run --out a symlink to the folder of the inputs",
            &["run", "proj/s.toml", "--out", "lnk", "--force"],
        )
        .prep(|d| project(d, "proj"))
        .prep(|d| symlink(d, "lnk", "proj"))
        .fails(&[&["s.toml", "inside", "contains", "input", "lnk"]]),
        Case::new(
            "run --out the folder of the gains file",
            &["run", "s.toml", "--out", "g", "--force"],
        )
        .in_project()
        .prep(|d| rename(d, "gains.toml", "g.toml"))
        .prep(|d| put(d, "g/gains.toml", read(d, "g.toml")?.as_bytes()))
        .prep(|d| std::fs::remove_file(d.join("g.toml")).map_err(|e| e.to_string()))
        .prep(|d| {
            put(
                d,
                "s.toml",
                edit("\"gains.toml\"", "\"g/gains.toml\"").as_bytes(),
            )
        })
        .fails(&[&["gains.toml", "inside", "contains", "input"]]),
        Case::new(
            "learn --out the folder of its scenario",
            &["learn", "proj/l.toml", "--out", "proj", "--force"],
        )
        .prep(|d| project(d, "proj"))
        .fails(&[&["l.toml", "inside", "contains", "input"]]),
        Case::new(
            "sweep --out the folder of its scenario",
            &[
                "sweep",
                "proj/w.toml",
                "--samples",
                "2",
                "--out",
                "proj",
                "--force",
            ],
        )
        .prep(|d| project(d, "proj"))
        .fails(&[&["w.toml", "inside", "contains", "input"]]),
        Case::new(
            "render --out the folder of its scenario",
            &[
                "render",
                "proj/s.toml",
                "--controller",
                "PD",
                "--out",
                "proj",
                "--force",
                "--width",
                "64",
                "--height",
                "48",
            ],
        )
        .prep(|d| project(d, "proj"))
        .fails(&[&["s.toml", "inside", "contains", "input"]]),
        Case::new(
            "check --junit onto the golden file it compares with",
            &[
                "check",
                "s.toml",
                "--baseline",
                "golden",
                "--junit",
                "golden/base.json",
            ],
        )
        .in_project()
        .prep(golden_prep)
        .fails(&[&["base.json", "inside", "input"]]),
        Case::new(
            "check --junit onto the baseline folder",
            &[
                "check",
                "s.toml",
                "--baseline",
                "golden",
                "--junit",
                "golden",
            ],
        )
        .in_project()
        .prep(golden_prep)
        .fails(&[&["golden"]]),
        Case::new(
            "sweep-merge --out one of its shards",
            &["sweep-merge", "s0", "s1", "--out", "s0", "--force"],
        )
        .in_project()
        .prep(shards)
        .fails(&[&["s0", "inside", "contains", "input"]]),
        Case::new(
            "reproduce --out its scenarios folder",
            &[
                "reproduce",
                "--scenarios",
                "sc",
                "--out",
                "sc",
                "--force",
                "--no-video",
            ],
        )
        .in_project()
        .prep(|d| paper_folder(d, "sc"))
        .fails(&[&["paper_", "inside", "contains", "input"]]),
        Case::new(
            "reproduce --out the folder holding its scenarios folder and the models",
            &[
                "reproduce",
                "--scenarios",
                "proj/sc",
                "--out",
                "proj",
                "--force",
                "--no-video",
            ],
        )
        .prep(|d| project(d, "proj"))
        .prep(|d| paper_folder(d, "proj/sc"))
        .fails(&[&["paper_", "two_link", "inside", "contains", "input"]]),
        Case::new(
            "run --out a new folder inside the folder of the inputs (allowed)",
            &["run", "proj/s.toml", "--out", "proj/res"],
        )
        .prep(|d| project(d, "proj"))
        .succeeds()
        .outputs(&["proj/res"]),
        Case::new(
            "sweep-merge --out a new folder inside a shard (allowed)",
            &["sweep-merge", "s0", "s1", "--out", "s0/merged"],
        )
        .in_project()
        .prep(shards)
        .succeeds()
        .outputs(&["s0/merged"]),
    ]
}

#[test]
fn class01_outputs_never_hit_inputs() {
    super::class(1);
}
