//! Data safety, class 3: --force over a folder of the user's own files.

use std::path::Path;

use super::harness::*;

pub fn cases() -> Vec<Case> {
    let user = |d: &Path| user_folder(d, "res");
    vec![
        Case::new(
            "run --force over the user's folder",
            &["run", "s.toml", "--out", "res", "--force"],
        )
        .in_project()
        .prep(user)
        .fails(&[&["res"]]),
        Case::new(
            "run --force over a folder holding only a hidden file",
            &["run", "s.toml", "--out", "res", "--force"],
        )
        .in_project()
        .file("res/.keep", "")
        .fails(&[&["res"]]),
        Case::new(
            "learn --force over the user's folder",
            &["learn", "l.toml", "--out", "res", "--force"],
        )
        .in_project()
        .prep(user)
        .fails(&[&["res"]]),
        Case::new(
            "sweep --force over the user's folder",
            &[
                "sweep",
                "w.toml",
                "--samples",
                "2",
                "--out",
                "res",
                "--force",
            ],
        )
        .in_project()
        .prep(user)
        .fails(&[&["res"]]),
        Case::new(
            "render --force over the user's folder",
            &[
                "render",
                "s.toml",
                "--controller",
                "PD",
                "--out",
                "res",
                "--force",
                "--width",
                "64",
                "--height",
                "48",
            ],
        )
        .in_project()
        .prep(user)
        .fails(&[&["res"]]),
        Case::new(
            "reproduce --force over the user's folder",
            &[
                "reproduce",
                "--scenarios",
                "sc",
                "--out",
                "res",
                "--force",
                "--no-video",
            ],
        )
        .in_project()
        .prep(|d| paper_folder(d, "sc"))
        .prep(user)
        .fails(&[&["res"]]),
        Case::new(
            "sweep-merge --force over the user's folder",
            &["sweep-merge", "s0", "s1", "--out", "res", "--force"],
        )
        .in_project()
        .prep(shards)
        .prep(user)
        .fails(&[&["res"]]),
        Case::new(
            "run --force over the folder an earlier run wrote (allowed)",
            &["run", "s.toml", "--out", "res", "--force"],
        )
        .in_project()
        .prep(|d| tool_ok(d, &["run", "s.toml", "--out", "res"]))
        .succeeds()
        .outputs(&["res"]),
        Case::new(
            "learn --force over the folder an earlier learn wrote (allowed)",
            &["learn", "l.toml", "--out", "res", "--force"],
        )
        .in_project()
        .prep(|d| tool_ok(d, &["learn", "l.toml", "--out", "res"]))
        .succeeds()
        .outputs(&["res"]),
        Case::new(
            "run --force into an empty folder (allowed)",
            &["run", "s.toml", "--out", "res", "--force"],
        )
        .in_project()
        .prep(|d| mkdir(d, "res"))
        .succeeds()
        .outputs(&["res"]),
    ]
}

#[test]
fn class03_force_replaces_only_the_tools_folders() {
    super::class(3);
}
