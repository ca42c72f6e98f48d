//! Data safety, class 2: single-file outputs.

use super::harness::*;

pub fn cases() -> Vec<Case> {
    let with_pdrf_from_gdir = || {
        rep(
            &learn_text(),
            "[learning]",
            "[[controllers]]\nname = \"Fixed\"\ntype = \"pdrf\"\ngains = \"gdir/gains.toml\"\n\
             s = [5.0, 5.0]\nkappa = 0.5\nbound = { d0 = 1.0 }\n\n[learning]",
        )
    };
    vec![
        Case::new(
            "inventory --out the scenario",
            &["inventory", "s.toml", "--out", "s.toml"],
        )
        .in_project()
        .fails(&[&["s.toml"]]),
        Case::new(
            "inventory --out the model",
            &["inventory", "s.toml", "--out", "two_link.xml"],
        )
        .in_project()
        .fails(&[&["two_link.xml"]]),
        Case::new(
            "inventory --out an existing file without --force",
            &["inventory", "s.toml", "--out", "notes.json"],
        )
        .in_project()
        .file("notes.json", "{\"mine\": true}\n")
        .fails(&[&["notes.json"], &["exists", "--force"]]),
        Case::new(
            "inventory --out the scenario even with --force",
            &["inventory", "s.toml", "--out", "s.toml", "--force"],
        )
        .in_project()
        .fails(&[&["s.toml"]]),
        Case::new(
            "inventory --out a new file (allowed)",
            &["inventory", "s.toml", "--out", "inv.json"],
        )
        .in_project()
        .check(|d, o| {
            if o.code != Some(0) {
                return Err(format!("exit {:?}: {}", o.code, clip(&o.stderr)));
            }
            serde_json::from_str::<serde_json::Value>(&read(d, "inv.json")?)
                .map(|_| ())
                .map_err(|e| format!("inv.json is not JSON: {e}"))
        })
        .outputs(&["inv.json"]),
        Case::new(
            "check --junit over an existing file without --force",
            &[
                "check",
                "s.toml",
                "--baseline",
                "golden",
                "--junit",
                "report.xml",
            ],
        )
        .in_project()
        .prep(golden)
        .file("report.xml", "<mine/>\n")
        .fails(&[&["report.xml"], &["exists", "--force"]]),
        Case::new(
            "check --junit onto the scenario even with --force",
            &[
                "check",
                "s.toml",
                "--baseline",
                "golden",
                "--junit",
                "s.toml",
                "--force",
            ],
        )
        .in_project()
        .prep(golden)
        .fails(&[&["s.toml"]]),
        Case::new(
            "check --junit onto the nominal URDF",
            &[
                "check",
                "s.toml",
                "--baseline",
                "golden",
                "--junit",
                "two_link.urdf",
            ],
        )
        .in_project()
        .prep(golden)
        .fails(&[&["two_link.urdf"]]),
        Case::new(
            "check --update onto the scenario file (a scenario named like its golden file)",
            &[
                "check",
                "golden/base.json",
                "--baseline",
                "golden",
                "--update",
            ],
        )
        .in_project()
        .prep(|d| put(d, "golden/base.json", nested("../", &base()).as_bytes()))
        .fails(&[&["base.json"], &["inside", "input", "scenario"]]),
        Case::new(
            "learn --force writing gains.toml over a gains file it reads",
            &["learn", "l2.toml", "--out", "gdir", "--force"],
        )
        .in_project()
        .prep(move |d| put(d, "l2.toml", with_pdrf_from_gdir().as_bytes()))
        .prep(|d| {
            put(
                d,
                "gdir/gains.toml",
                repo_text("scenarios/paper_gains.toml").as_bytes(),
            )
        })
        .fails(&[&["gains.toml", "inside", "contains", "input"]]),
        Case::new(
            "learn --out a folder holding the user's gains.toml, without --force",
            &["learn", "l.toml", "--out", "res"],
        )
        .in_project()
        .file("res/gains.toml", "# mine\n")
        .fails(&[&["res"]]),
    ]
}

#[test]
fn class02_single_file_outputs() {
    super::class(2);
}
