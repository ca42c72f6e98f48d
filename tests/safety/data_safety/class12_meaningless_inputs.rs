//! Data safety, class 12: physically meaningless inputs.

use super::harness::*;

pub fn cases() -> Vec<Case> {
    let noise = edit(
        "kind = \"sine\"\njoint = \"joint1\"\namplitude = 0.3\nfrequency = 3.0",
        "kind = \"noise\"\njoint = \"joint1\"\nstd = 0.3\ncutoff_hz = 100000.0",
    );
    let name_case = |len: usize| {
        let t = rep(
            &edit("duration = 1.0", "duration = 20.0"),
            "name = \"PD\"",
            &format!("name = \"{}\"", "A".repeat(len)),
        );
        Case::new(
            &format!("a controller name of {len} characters is refused before simulating"),
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", t.as_bytes()))
        .fails(&[&["controllers[0]"]])
        .quick(3.0)
    };
    vec![
        Case::new(
            "noise cutoff far above the control rate",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", noise.as_bytes()))
        .check(|_, o| {
            if o.code == Some(0) {
                let all = format!("{}{}", o.stdout, o.stderr).to_lowercase();
                if all.contains("warn") && all.contains("cutoff") {
                    return Ok(());
                }
                return Err("accepted silently".into());
            }
            let err = o
                .stderr
                .lines()
                .find(|l| l.starts_with("error: "))
                .unwrap_or("");
            if err.contains("cutoff_hz") {
                Ok(())
            } else {
                Err(format!(
                    "refused without naming cutoff_hz: {}",
                    clip(&o.stderr)
                ))
            }
        })
        .outputs(&["res"]),
        name_case(300),
        name_case(252),
    ]
    .into_iter()
    .chain(real_arms_class12())
    .collect()
}

/// Wildcards and lists of bodies and joints, factor bounds and inertia floors: an absurd
/// list, an absurd factor or floor is refused before anything is written; a wildcard run
/// writes its folder only.
fn real_arms_class12() -> Vec<Case> {
    let many = format!("bodies = [{}]", vec!["\"link1\""; 100_000].join(", "));
    let many = edit("body = \"link2\"", &many);
    let wild = edit("body = \"link2\"", "body = \"*\"");
    let floor = rep(
        &edit(
            "kp = [10.0, 10.0]\nkd = [5.0, 5.0]\n[[controllers]]\nname = \"PDR\"",
            "gains = { bandwidth = 5.0, damping_ratio = 1.0, inertia_floor = { inertia = 1e300 } }\n[[controllers]]\nname = \"PDR\"",
        ),
        "duration = 1.0",
        "duration = 20.0",
    );
    let learn = rep(
        &learn_text(),
        "[learning]\n",
        "[learning]\nmin = \"x1e400\"\nmax = \"x10\"\n",
    );
    let learn = rep(&learn, "\nmin = [1.0, 0.5, 1.0, 0.5]", "");
    let learn = rep(&learn, "\nmax = [2000.0, 200.0, 500.0, 50.0]", "");
    vec![
        Case::new(
            "a list of 100000 bodies is refused at the first repeat",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", many.as_bytes()))
        .fails(&[&["bodies[0].bodies[1]"], &["listed twice"]])
        .quick(3.0),
        Case::new(
            "an inertia floor of 1e300 is refused before simulating",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", floor.as_bytes()))
        .fails(&[&["inertia_floor.inertia = 1e300"]])
        .quick(3.0),
        Case::new(
            "a learning factor beyond the numbers is refused",
            &["learn", "l.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "l.toml", learn.as_bytes()))
        .fails(&[&["learning.min = \"x1e400\""]])
        .quick(3.0),
        Case::new(
            "a wildcard body writes the run's folder only",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", wild.as_bytes()))
        .succeeds()
        .outputs(&["res"]),
    ]
}

#[test]
fn class12_meaningless_inputs() {
    super::class(12);
}
