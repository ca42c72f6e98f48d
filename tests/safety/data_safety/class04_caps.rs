//! Data safety, class 4: counts the user gives are capped.

use super::harness::*;

pub fn cases() -> Vec<Case> {
    vec![
        Case::new(
            "sweep --threads 100000",
            &[
                "sweep",
                "w.toml",
                "--samples",
                "2",
                "--threads",
                "100000",
                "--out",
                "res",
            ],
        )
        .in_project()
        .fails(&[&["--threads"], LIMITED])
        .quick(10.0),
        Case::new(
            "sweep --samples 100000000000",
            &[
                "sweep",
                "w.toml",
                "--samples",
                "100000000000",
                "--out",
                "res",
            ],
        )
        .in_project()
        .fails(&[&["--samples"], LIMITED]),
        Case::new(
            "render --fps 1e9",
            &[
                "render",
                "s.toml",
                "--controller",
                "PD",
                "--out",
                "res",
                "--fps",
                "1e9",
            ],
        )
        .in_project()
        .fails(&[&["fps"], LIMITED]),
        Case::new(
            "render --width 100000 --height 100000",
            &[
                "render",
                "s.toml",
                "--controller",
                "PD",
                "--out",
                "res",
                "--width",
                "100000",
                "--height",
                "100000",
            ],
        )
        .in_project()
        .fails(&[&["width", "height", "size"], LIMITED]),
        Case::new(
            "render --fps 2000, above the control rate",
            &[
                "render",
                "s.toml",
                "--controller",
                "PD",
                "--out",
                "res",
                "--fps",
                "2000",
            ],
        )
        .in_project()
        .fails(&[&["fps"], LIMITED]),
        Case::new(
            "learn --iterations 1000000000000",
            &[
                "learn",
                "l.toml",
                "--out",
                "res",
                "--iterations",
                "1000000000000",
            ],
        )
        .in_project()
        .fails(&[&["--iterations"], LIMITED]),
        Case::new(
            "learning.iterations = 1000000000000 in the scenario",
            &["learn", "l.toml", "--out", "res"],
        )
        .in_project()
        .prep(|d| {
            put(
                d,
                "l.toml",
                rep(
                    &learn_text(),
                    "iterations = 2 ",
                    "iterations = 1000000000000 ",
                )
                .as_bytes(),
            )
        })
        .fails(&[&["iterations"], LIMITED]),
        Case::new(
            "bench --repeat 1000000000",
            &[
                "bench",
                "--scenarios",
                "sc",
                "--repeat",
                "1000000000",
                "--no-reproduce",
            ],
        )
        .in_project()
        .prep(|d| paper_folder(d, "sc"))
        .fails(&[&["--repeat"], LIMITED]),
    ]
}

#[test]
fn class04_counts_are_capped() {
    super::class(4);
}
