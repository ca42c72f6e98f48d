//! Data safety, class 16: --force never replaces an edited or added file (issue 20).

use std::path::Path;

use super::harness::*;

/// A folder `res` the tool wrote (`run s.toml --out res`), then `change` applied to it.
fn written_then(change: impl Fn(&Path) -> Result<(), String> + 'static) -> Case {
    Case::new("", &["run", "s.toml", "--out", "res", "--force"])
        .in_project()
        .prep(|d| tool_ok(d, &["run", "s.toml", "--out", "res"]))
        .prep(change)
}

fn named(mut c: Case, what: &str) -> Case {
    c.what = what.to_string();
    c
}

pub fn cases() -> Vec<Case> {
    vec![
        named(
            written_then(|d| put(d, "res/metrics.json", b"{\"edited\": true}\n")),
            "--force refuses a folder with an edited file, naming it",
        )
        .fails(&[&["metrics.json"], &["changed"]]),
        named(
            written_then(|d| {
                let t = read(d, "res/report.md")? + "my notes\n";
                put(d, "res/report.md", t.as_bytes())
            }),
            "--force refuses a folder with an appended-to file",
        )
        .fails(&[&["report.md"]]),
        named(
            written_then(|d| {
                let p = d.join("res/figures/lyapunov.png");
                let mut b = std::fs::read(&p).map_err(|e| e.to_string())?;
                b[100] ^= 1;
                std::fs::write(&p, b).map_err(|e| e.to_string())
            }),
            "--force refuses a folder with one bit flipped in a figure",
        )
        .fails(&[&["figures/lyapunov.png"]]),
        named(
            written_then(|d| put(d, "res/figures/mine.svg", b"<svg/>")),
            "--force refuses a folder with an added file, naming it",
        )
        .fails(&[&["figures/mine.svg"], &["added"]]),
        named(
            written_then(|d| {
                std::fs::remove_file(d.join("res/metrics.json")).map_err(|e| e.to_string())?;
                symlink(d, "res/metrics.json", "../s.toml")
            }),
            "--force refuses a folder where a file became a symbolic link",
        )
        .fails(&[&["metrics.json"]]),
        named(
            written_then(|d| {
                std::fs::remove_file(d.join("res/report.md")).map_err(|e| e.to_string())
            }),
            "--force replaces a folder from which a file was removed",
        )
        .check(|d, o| {
            if o.code != Some(0) || !d.join("res/report.md").is_file() {
                return Err(format!("exit {:?}: {}", o.code, clip(&o.stderr)));
            }
            Ok(())
        })
        .outputs(&["res"]),
        named(
            written_then(|d| {
                edit_json(d, "res/.cobot-track-output", |v| {
                    v.as_object_mut().map(|m| m.remove("hashes"));
                })
            }),
            "--force refuses a folder of an older version (a manifest without hashes)",
        )
        .fails(&[&["older"], &["move it away", "delete it"]]),
        named(
            written_then(|d| {
                edit_json(d, "res/.cobot-track-output", |v| {
                    v["hashes"]["metrics.json"] = "fnv1a64:0000000000000000".into();
                })
            }),
            "--force refuses a folder whose manifest hash was edited",
        )
        .fails(&[&["metrics.json"]]),
        named(
            written_then(|d| put(d, "res/metrics.json", b"{\"edited\": true}\n")),
            "without --force an edited tool folder is refused too",
        )
        .args_from(|_| strings(&["run", "s.toml", "--out", "res"]))
        .fails(&[&["metrics.json"]]),
    ]
}

#[test]
fn class16_force_checks_content_hashes() {
    super::class(16);
}
