//! Data safety, class 8: state files are validated.

use std::path::Path;

use super::harness::*;

pub fn cases() -> Vec<Case> {
    let tamper =
        |f: fn(&mut serde_json::Value)| move |d: &Path| edit_sealed(d, "res.checkpoint.json", f);
    let resume_sweep = [
        "sweep",
        "w.toml",
        "--samples",
        "8",
        "--threads",
        "1",
        "--out",
        "res",
        "--resume",
    ];
    vec![
        Case::new("learning checkpoint edited by hand (integrity hash)", &[])
            .in_project()
            .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
            .prep(|d| {
                edit_text(
                    d,
                    "res.checkpoint.json",
                    "\"iteration\":",
                    "\"iteration\":1",
                )
            })
            .args_from(resume_args("l.toml", "res", 0))
            .fails(&[
                &["res.checkpoint.json"],
                &["edited since the tool wrote it"],
            ]),
        Case::new("learning checkpoint without an integrity hash", &[])
            .in_project()
            .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
            .prep(|d| {
                edit_json(d, "res.checkpoint.json", |v| {
                    v.as_object_mut().unwrap().remove("integrity");
                })
            })
            .args_from(resume_args("l.toml", "res", 0))
            .fails(&[&["no integrity hash"], &["--force"]]),
        Case::new(
            "sweep checkpoint edited by hand (integrity hash)",
            &resume_sweep,
        )
        .in_project()
        .prep(sweep_full)
        .prep(|d| sweep_checkpoint(d, "full", "res", |rows| rows[..3].to_vec()))
        .prep(|d| edit_text(d, "res.checkpoint.json", "\"samples\":8", "\"samples\":9"))
        .fails(&[&["sweep checkpoint was edited since the tool wrote it"]]),
        Case::new(
            "learning checkpoint with best_gains = [-5, 1e300, 10, 5]",
            &[],
        )
        .in_project()
        .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
        .prep(tamper(|v| {
            v["state"]["best_gains"] = serde_json::json!([-5.0, 1e300, 10.0, 5.0])
        }))
        .args_from(resume_args("l.toml", "res", 0))
        .fails(&[&["best_gains"]]),
        Case::new("learning checkpoint with best_gains = [-5, 1e300]", &[])
            .in_project()
            .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
            .prep(tamper(|v| {
                v["state"]["best_gains"] = serde_json::json!([-5.0, 1e300])
            }))
            .args_from(resume_args("l.toml", "res", 0))
            .fails(&[&["best_gains"]]),
        Case::new("learning checkpoint with theta = [1e300, 0, 0, 0]", &[])
            .in_project()
            .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
            .prep(tamper(|v| {
                v["state"]["theta"] = serde_json::json!([1e300, 0.0, 0.0, 0.0])
            }))
            .args_from(resume_args("l.toml", "res", 0))
            .fails(&[&["theta"]]),
        Case::new("sweep checkpoint with a duplicated row", &resume_sweep)
            .in_project()
            .prep(sweep_full)
            .prep(|d| {
                sweep_checkpoint(d, "full", "res", |mut rows| {
                    let dup = rows[1].clone();
                    rows.insert(2, dup);
                    rows
                })
            })
            .fails(&[&["duplicat", "twice"]]),
        Case::new(
            "sweep checkpoint with a sample beyond --samples",
            &resume_sweep,
        )
        .in_project()
        .prep(sweep_full)
        .prep(|d| {
            sweep_checkpoint(d, "full", "res", |mut rows| {
                let extra = rows[1].replacen(&format!("{},", sample_of(&rows[1])), "777777,", 1);
                rows.push(extra);
                rows
            })
        })
        .fails(&[&["777777"]]),
        Case::new(
            "sweep-merge of a shard with a duplicated row",
            &["sweep-merge", "s0", "s1", "--out", "m"],
        )
        .in_project()
        .prep(shards)
        .prep(|d| {
            let csv = read(d, "s0/samples.csv")?;
            let lines: Vec<&str> = csv.lines().collect();
            let mut out: Vec<&str> = lines.clone();
            out.insert(2, lines[1]);
            put(d, "s0/samples.csv", (out.join("\n") + "\n").as_bytes())
        })
        .fails(&[&["duplicat", "twice"]]),
        Case::new(
            "gains file with best_cost = nan",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(|d| {
            let t = read(d, "gains.toml")?;
            let i = t.find("best_cost = ").ok_or("no best_cost")?;
            let end = i + t[i..].find('\n').unwrap_or(t.len() - i);
            put(
                d,
                "gains.toml",
                format!("{}best_cost = nan{}", &t[..i], &t[end..]).as_bytes(),
            )
        })
        .fails(&[&["best_cost"]]),
        Case::new(
            "gains file with a negative best kp",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(|d| {
            let t = read(d, "gains.toml")?;
            put(
                d,
                "gains.toml",
                rep(&t, "kp = [2000.0,", "kp = [-2000.0,").as_bytes(),
            )
        })
        .fails(&[&["best"]]),
    ]
}

#[test]
fn class08_state_files_are_validated() {
    super::class(8);
}
