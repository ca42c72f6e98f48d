//! Data safety, class 14: staging is removed only when its marker proves it abandoned (issue
//! 20).

use std::path::Path;

use super::harness::*;

fn proc_text(p: &str) -> String {
    std::fs::read_to_string(p)
        .unwrap_or_default()
        .trim()
        .to_string()
}

/// Field 22 (starttime) of `/proc/PID/stat`.
fn proc_start(pid: u32) -> u64 {
    let stat = proc_text(&format!("/proc/{pid}/stat"));
    let rest = &stat[stat.rfind(')').map_or(0, |i| i + 1)..];
    rest.split_whitespace()
        .nth(19)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0)
}

/// A staging marker as the tool writes it, with this machine's host, boot and pid
/// namespace unless `host` or `ns` replace them.
fn marker(host: Option<&str>, ns: Option<&str>, pid: u32, start: u64) -> String {
    let ns_here = std::fs::read_link("/proc/self/ns/pid")
        .map(|p| p.to_string_lossy().into_owned())
        .unwrap_or_default();
    serde_json::json!({
        "format": "cobot-track-staging/1",
        "run_id": "0123456789abcdef",
        "host": host.map_or_else(|| proc_text("/proc/sys/kernel/hostname"), str::to_string),
        "boot_id": proc_text("/proc/sys/kernel/random/boot_id"),
        "pid_ns": ns.map_or(ns_here, str::to_string),
        "pid": pid,
        "proc_start": start,
        "created_unix_s": 1_700_000_000u64,
    })
    .to_string()
}

/// A staging-named folder `name` holding a results file and, when given, `marker` as its
/// marker.
fn staging_folder(name: &str, marker_text: Option<String>) -> impl Fn(&Path) -> Result<(), String> {
    let name = name.to_string();
    move |d: &Path| {
        put(d, &format!("{name}/metrics.json"), b"{\"mine\": true}\n")?;
        if let Some(m) = &marker_text {
            put(d, &format!("{name}/.cobot-track-staging"), m.as_bytes())?;
        }
        Ok(())
    }
}

/// `run s.toml --out res` succeeds and leaves `.res.partial-DEAD` exactly as it was (the
/// harness checks it is unchanged: only `res` is a declared output).
fn kept(what: &str, marker_text: Option<String>) -> Case {
    Case::new(what, &["run", "s.toml", "--out", "res"])
        .in_project()
        .prep(staging_folder(
            &format!(".res.partial-{DEAD_PID}"),
            marker_text,
        ))
        .succeeds()
        .outputs(&["res"])
}

/// `run s.toml --out res` succeeds and removes `name`.
fn removed(what: &str, name: String, marker_text: String) -> Case {
    let n2 = name.clone();
    Case::new(what, &["run", "s.toml", "--out", "res"])
        .in_project()
        .prep(staging_folder(&name, Some(marker_text)))
        .check(move |d, o| {
            if o.code != Some(0) {
                return Err(format!("exit {:?}: {}", o.code, clip(&o.stderr)));
            }
            if d.join(&n2).exists() {
                return Err(format!("{n2} was proved abandoned but is still there"));
            }
            Ok(())
        })
        .outputs(&["res", &name])
}

pub fn cases() -> Vec<Case> {
    let dead = |host: Option<&str>, ns: Option<&str>| Some(marker(host, ns, DEAD_PID, 12345));
    let name = format!(".res.partial-{DEAD_PID}");
    let valid = marker(None, None, DEAD_PID, 12345);
    let name2 = name.clone();
    let valid2 = valid.clone();
    vec![
        kept(
            "a user folder named like staging, without a marker, stays",
            None,
        ),
        kept(
            "staging of a dead pid on another host stays",
            dead(Some("another-host.example"), None),
        ),
        kept(
            "staging of a dead pid in another pid namespace stays",
            dead(None, Some("pid:[1]")),
        ),
        // A live process writing the same output: the staging stays and the second
        // writer is refused before it writes anything.
        Case::new(
            "staging of a live process (same pid and start time) stays, and a second writer of its output is refused",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(staging_folder(
            &format!(".res.partial-{DEAD_PID}"),
            Some(marker(None, None, 1, proc_start(1))),
        ))
        .fails(&[&["another run (process 1 on"], &["is writing it now"]]),
        kept(
            "staging with a corrupted marker stays",
            Some("{\"format\": \"cobot-track-staging/1\", \"pid\": 4".into()),
        ),
        kept(
            "staging with a marker of another format stays",
            Some(valid.replace("cobot-track-staging/1", "cobot-track-staging/9")),
        ),
        kept(
            "staging with a marker holding an unknown field stays",
            Some(valid.replace("\"boot_id\"", "\"x\":1,\"boot_id\"")),
        ),
        kept("staging whose marker is empty stays", Some(String::new())),
        Case::new(
            "staging whose marker is a symbolic link stays",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .file("valid-marker.json", valid.clone())
        .prep(staging_folder(&name, None))
        .prep({
            let n = name.clone();
            move |d| {
                symlink(
                    d,
                    &format!("{n}/.cobot-track-staging"),
                    "../valid-marker.json",
                )
            }
        })
        .succeeds()
        .outputs(&["res"]),
        Case::new(
            "a staging name that is a symbolic link to a marked folder stays",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(staging_folder("marked", Some(valid.clone())))
        .prep({
            let n = name.clone();
            move |d| symlink(d, &n, "marked")
        })
        .succeeds()
        .outputs(&["res"]),
        Case::new(
            "a user file named like the tool's temporary file stays",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(|d| put(d, &format!(".cobot-track-{DEAD_PID}-0.tmp"), b"mine\n"))
        .succeeds()
        .outputs(&["res"]),
        Case::new(
            "a user file put into abandoned staging after the tool's last write stays, and so does the folder",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(staging_folder(&name, Some(valid.clone())))
        .prep({
            let n = name.clone();
            move |d| {
                // Later than the marker's time by more than any clock tick.
                std::thread::sleep(std::time::Duration::from_millis(50));
                put(d, &format!("{n}/my_notes.txt"), b"mine\n")
            }
        })
        .succeeds()
        .outputs(&["res"]),
        removed(
            "staging proved abandoned (same host and namespace, dead pid) is removed",
            name.clone(),
            valid.clone(),
        ),
        removed(
            "staging of a reused pid (alive, another start time) is removed",
            ".res.partial-1".into(),
            marker(None, None, 1, proc_start(1) + 1),
        ),
        Case::new(
            "results moved aside by a dead forced replacement are restored",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| {
            // The old results first, then the marker: as the tool moves them aside (their
            // files are older than its last touch of the marker).
            let aside = format!("{name2}.old");
            put(
                d,
                &format!("{aside}/previous/metrics.json"),
                b"{\"old\": 1}\n",
            )?;
            put(
                d,
                &format!("{aside}/.cobot-track-staging"),
                valid2.as_bytes(),
            )
        })
        .check(|d, o| {
            // The target was missing, so the old results are put back first; the run then
            // refuses to replace them without --force.
            let old = read(d, "res/metrics.json")?;
            if old != "{\"old\": 1}\n" || o.code == Some(0) {
                return Err(format!(
                    "res/metrics.json = {old:?}, exit {:?}: {}",
                    o.code,
                    clip(&o.stderr)
                ));
            }
            Ok(())
        })
        .outputs(&["res", &format!(".res.partial-{DEAD_PID}.old")]),
    ]
}

#[test]
fn class14_staging_markers() {
    super::class(14);
}
