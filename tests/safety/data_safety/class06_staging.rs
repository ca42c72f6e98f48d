//! Data safety, class 6: interrupted commands leave no staging; stale staging is handled.

use std::path::Path;

use super::harness::*;

pub fn cases() -> Vec<Case> {
    let long = edit("duration = 1.0", "duration = 30.0");
    let long2 = long.clone();
    let render_long = edit("duration = 1.0", "duration = 20.0");
    let render_long2 = render_long.clone();
    let render_args = [
        "render",
        "s.toml",
        "--controller",
        "PD",
        "--out",
        "res",
        "--width",
        "320",
        "--height",
        "240",
    ];
    let ended = |_: &Path, o: &Outcome| {
        if o.stderr.contains("panicked") {
            return Err(format!("panicked: {}", clip(&o.stderr)));
        }
        Ok(())
    };
    let long_name = "A".repeat(300);
    vec![
        Case::new("run stopped by SIGINT", &["run", "s.toml", "--out", "res"])
            .in_project()
            .prep(move |d| put(d, "s.toml", long.as_bytes()))
            .interrupt("INT", staging_exists, 300)
            .check(ended),
        Case::new("run stopped by SIGTERM", &["run", "s.toml", "--out", "res"])
            .in_project()
            .prep(move |d| put(d, "s.toml", long2.as_bytes()))
            .interrupt("TERM", staging_exists, 300)
            .check(ended),
        Case::new(
            "render stopped by SIGINT while writing frames",
            &render_args,
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", render_long.as_bytes()))
        .interrupt("INT", frames_written, 50)
        .check(ended),
        Case::new(
            "render stopped by SIGTERM while writing frames",
            &render_args,
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", render_long2.as_bytes()))
        .interrupt("TERM", frames_written, 50)
        .check(ended),
        Case::new(
            "learn stopped by SIGINT leaves only its checkpoint",
            &["learn", "l.toml", "--out", "res", "--iterations", "20000"],
        )
        .in_project()
        .interrupt("INT", |d| d.join("res.checkpoint.json").exists(), 50)
        .check(|d, o| {
            if o.code != Some(130) || !d.join("res.checkpoint.json").is_file() {
                return Err(format!("exit {:?}, {}", o.code, clip(&o.stderr)));
            }
            Ok(())
        })
        .outputs(&["res.checkpoint.json"]),
        Case::new(
            "sweep stopped by SIGTERM leaves only its checkpoint",
            &[
                "sweep",
                "w.toml",
                "--samples",
                "160",
                "--threads",
                "1",
                "--out",
                "res",
            ],
        )
        .in_project()
        .interrupt("TERM", staging_exists, 700)
        .check(|d, o| {
            if o.code != Some(130) || !d.join("res.checkpoint.json").is_file() {
                return Err(format!("exit {:?}, {}", o.code, clip(&o.stderr)));
            }
            Ok(())
        })
        .outputs(&["res.checkpoint.json"]),
        Case::new(
            "a run that fails while writing leaves no staging",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| {
            put(
                d,
                "s.toml",
                edit("name = \"PD\"", &format!("name = \"{long_name}\"")).as_bytes(),
            )
        })
        .check(|_, o| {
            if o.code == Some(0) || o.code.is_none() {
                return Err(format!("exit {:?}", o.code));
            }
            Ok(())
        }),
        Case::new(
            "staging of a dead process is removed or named",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(|d| put(d, &format!(".res.partial-{DEAD_PID}/metrics.json"), b"{}\n"))
        .check(|d, o| {
            if o.code != Some(0) {
                return Err(format!("exit {:?}: {}", o.code, clip(&o.stderr)));
            }
            let name = format!(".res.partial-{DEAD_PID}");
            let said = o.stdout.contains(&name) || o.stderr.contains(&name);
            if d.join(&name).exists() && !said {
                return Err(format!("{name} is neither removed nor named"));
            }
            Ok(())
        })
        .outputs(&["res", &format!(".res.partial-{DEAD_PID}")]),
        Case::new(
            "staging of a live process is left alone",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(|d| put(d, ".res.partial-1/metrics.json", b"{}\n"))
        .succeeds()
        .outputs(&["res"]),
    ]
}

#[test]
fn class06_no_staging_left_behind() {
    super::class(6);
}
