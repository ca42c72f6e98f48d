//! Data safety, class 7: resuming after an input changed.

use super::harness::*;

pub fn cases() -> Vec<Case> {
    let first_half = |rows: Vec<String>| {
        let mut v = vec![rows[0].clone()];
        v.extend(rows[1..].iter().filter(|l| sample_of(l) < 4).cloned());
        v
    };
    let changed = &["two_link.xml", "changed", "model"];
    let shard0 = [
        "sweep",
        "w.toml",
        "--samples",
        "4",
        "--shard",
        "0/2",
        "--out",
        "s0",
        "--threads",
        "1",
        "--keep-current",
    ];
    vec![
        Case::new(
            "sweep --keep-current keeps a shard of this very sweep",
            &shard0,
        )
        .in_project()
        .prep(shards)
        .check(|_, o| {
            if o.code == Some(0) && o.stdout.contains("complete for this sweep; kept") {
                Ok(())
            } else {
                Err(format!("code {:?}: {}{}", o.code, o.stdout, o.stderr))
            }
        }),
        Case::new(
            "sweep --keep-current recomputes a shard of a changed sweep, saying so",
            &shard0,
        )
        .in_project()
        .prep(shards)
        .prep(|d| change_model(d, "two_link.xml"))
        .check(|_, o| {
            let said = o.stderr.contains("shard 0/2 in s0 is stale")
                && o.stderr.contains("two_link.xml")
                && o.stderr.contains("recomputing");
            if o.code == Some(0) && said {
                Ok(())
            } else {
                Err(format!("code {:?}: {}", o.code, o.stderr))
            }
        })
        .outputs(&["s0"]),
        Case::new(
            "sweep-merge of a stale and a fresh shard names the change",
            &["sweep-merge", "s0", "s1", "--out", "m"],
        )
        .in_project()
        .prep(shards)
        .prep(|d| change_model(d, "two_link.xml"))
        .prep(|d| {
            tool_ok(
                d,
                &[
                    "sweep",
                    "w.toml",
                    "--samples",
                    "4",
                    "--shard",
                    "1/2",
                    "--out",
                    "s1",
                    "--threads",
                    "1",
                    "--force",
                ],
            )
        })
        .fails(&[&["s1 belongs to another sweep than s0"], &["two_link.xml"]]),
        Case::new("learn --resume after the model file changed", &[])
            .in_project()
            .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
            .prep(|d| change_model(d, "two_link.xml"))
            .args_from(resume_args("l.toml", "res", 2))
            .fails(&[changed]),
        Case::new("learn --resume after the nominal URDF changed", &[])
            .in_project()
            .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
            .prep(|d| {
                let t = read(d, "two_link.urdf")?;
                put(
                    d,
                    "two_link.urdf",
                    rep(&t, "<mass value=\"0.7134\"/>", "<mass value=\"0.9\"/>").as_bytes(),
                )
            })
            .args_from(resume_args("l.toml", "res", 2))
            .fails(&[&["two_link.urdf", "changed", "model"]]),
        Case::new("learn --resume --iterations below the checkpoint's", &[])
            .in_project()
            .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
            .args_from(|_| {
                strings(&[
                    "learn",
                    "l.toml",
                    "--out",
                    "res",
                    "--resume",
                    "--iterations",
                    "1",
                ])
            })
            .fails(&[&["--iterations"]]),
        Case::new(
            "learn --resume after moving the whole folder (allowed)",
            &[],
        )
        .prep(|d| project(d, "a"))
        .prep(|d| learn_checkpoint(d, "a/l.toml", "a/res").map(|_| ()))
        .prep(|d| rename(d, "a", "b"))
        .args_from(resume_args("b/l.toml", "b/res", 2))
        .succeeds()
        .outputs(&["b/res", "b/res.checkpoint.json"]),
        Case::new(
            "sweep --resume after the model file changed",
            &[
                "sweep",
                "w.toml",
                "--samples",
                "8",
                "--threads",
                "1",
                "--out",
                "res",
                "--resume",
            ],
        )
        .in_project()
        .prep(sweep_full)
        .prep(move |d| sweep_checkpoint(d, "full", "res", first_half))
        .prep(|d| change_model(d, "two_link.xml"))
        .fails(&[changed]),
        Case::new(
            "sweep --resume after moving the whole folder (allowed)",
            &[
                "sweep",
                "b/w.toml",
                "--samples",
                "8",
                "--threads",
                "1",
                "--out",
                "b/res",
                "--resume",
            ],
        )
        .prep(|d| project(d, "a"))
        .prep(|d| {
            tool_ok(
                d,
                &[
                    "sweep",
                    "a/w.toml",
                    "--samples",
                    "8",
                    "--threads",
                    "1",
                    "--out",
                    "a/full",
                ],
            )
        })
        .prep(move |d| sweep_checkpoint(d, "a/full", "a/res", first_half))
        .prep(|d| rename(d, "a", "b"))
        .succeeds()
        .outputs(&["b/res", "b/res.checkpoint.json"]),
    ]
}

#[test]
fn class07_resume_checks_the_inputs() {
    super::class(7);
}
