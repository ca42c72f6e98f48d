//! Unit tests of the guards (the sealing tests sit beside the code, in `fingerprint.rs`).

use super::*;
use std::time::{Duration, Instant};

use super::marker::this_process;
use super::marker::{staging_pid, StagingMarker};
use super::output_dir::{content_hash, read_manifest, TOOL_NAME};
use super::staging::registry;
use super::test_lock as lock;

/// The staging paths registered now.
fn registered_staging() -> Vec<PathBuf> {
    registry().clone()
}

/// Removes [`stale_staging`] of `dir` (each checked again just before); returns what was
/// removed.
fn remove_stale_staging(dir: &Path) -> Vec<PathBuf> {
    stale_staging(dir)
        .into_iter()
        .filter(|p| remove_abandoned(p))
        .collect()
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

fn mkfifo(p: &Path) {
    let st = std::process::Command::new("mkfifo")
        .arg(p)
        .status()
        .unwrap();
    assert!(st.success());
}

#[test]
fn inputs_must_be_regular_files_of_bounded_size() {
    let d = tmp();
    let f = d.path().join("s.toml");
    std::fs::write(&f, "name = \"x\"\n").unwrap();
    assert_eq!(
        read_input_text(&f, "scenario", 100).unwrap(),
        "name = \"x\"\n"
    );
    // A folder, a FIFO (no blocking), a device, a symlink to a folder.
    let sub = d.path().join("sub");
    std::fs::create_dir(&sub).unwrap();
    let fifo = d.path().join("pipe");
    mkfifo(&fifo);
    let link = d.path().join("link");
    std::os::unix::fs::symlink(&sub, &link).unwrap();
    let t0 = Instant::now();
    for (p, kind) in [
        (&sub, "a folder"),
        (&fifo, "a FIFO"),
        (&PathBuf::from("/dev/zero"), "a device"),
        (&link, "a folder"),
    ] {
        let e = read_input(p, "model", 1 << 20).unwrap_err();
        let m = e.to_string();
        assert!(matches!(e, GuardError::NotRegular { .. }), "{m}");
        assert!(
            m.contains(kind) && m.contains(&p.display().to_string()),
            "{m}"
        );
        assert!(m.starts_with("model "), "{m}");
    }
    assert!(t0.elapsed() < Duration::from_secs(2));
    // Over the cap, by metadata (a sparse file takes no disk).
    let big = d.path().join("big");
    std::fs::File::create(&big)
        .unwrap()
        .set_len(MAX_SCENARIO_BYTES + 1)
        .unwrap();
    let e = read_input(&big, "scenario", MAX_SCENARIO_BYTES).unwrap_err();
    assert!(e.to_string().contains("4 MiB limit"), "{e}");
    assert!(check_input(&big, "scenario", MAX_SCENARIO_BYTES).is_err());
    assert_eq!(check_input(&f, "scenario", 100).unwrap(), 11);
    // Missing, and not UTF-8.
    let e = read_input(&d.path().join("nope"), "gains file", 10).unwrap_err();
    assert!(matches!(e, GuardError::Read { .. }));
    assert!(e.to_string().contains("nope"));
    std::fs::write(&f, [0xff, 0xfe]).unwrap();
    assert!(matches!(
        read_input_text(&f, "scenario", 10),
        Err(GuardError::NotText { .. })
    ));
    // Into the crate's error: reading stays an Io error, the rest a one-line message.
    let e: crate::Error = read_input(&sub, "model", 10).unwrap_err().into();
    assert!(e.to_string().contains("is a folder"), "{e}");
}

#[test]
fn outputs_may_not_be_hold_or_lie_inside_inputs() {
    let d = tmp();
    let proj = d.path().join("proj");
    std::fs::create_dir(&proj).unwrap();
    let s = proj.join("s.toml");
    std::fs::write(&s, "x").unwrap();
    let models = d.path().join("models");
    std::fs::create_dir(&models).unwrap();
    let inputs: [&Path; 2] = [&s, &models];
    let rel = |out: &Path| match check_output_vs_inputs(out, &inputs) {
        Ok(()) => None,
        Err(GuardError::OutputHitsInput { relation, .. }) => Some(relation),
        Err(e) => panic!("{e}"),
    };
    assert_eq!(rel(&s), Some(Relation::Same));
    assert_eq!(rel(&proj), Some(Relation::Holds));
    assert_eq!(rel(d.path()), Some(Relation::Holds));
    assert_eq!(rel(&s.join("res")), Some(Relation::InsideFile));
    assert_eq!(rel(&models), Some(Relation::Same));
    // A new folder inside an input folder, or beside the inputs, is fine.
    assert_eq!(rel(&models.join("res")), None);
    assert_eq!(rel(&proj.join("res")), None);
    assert_eq!(rel(&d.path().join("res")), None);
    // Through symbolic links, and with `..` in a path that does not exist yet.
    let link = d.path().join("lnk");
    std::os::unix::fs::symlink(&proj, &link).unwrap();
    assert_eq!(rel(&link), Some(Relation::Holds));
    assert_eq!(rel(&link.join("s.toml")), Some(Relation::Same));
    assert_eq!(rel(&d.path().join("new/../proj")), Some(Relation::Holds));
    assert_eq!(rel(&d.path().join("new/../other")), None);
    let via_link: [&Path; 1] = [&link.join("s.toml")];
    assert!(check_output_vs_inputs(&proj, &via_link).is_err());
    // The message names both paths.
    let m = check_output_vs_inputs(&proj, &inputs)
        .unwrap_err()
        .to_string();
    assert!(
        m.contains(&proj.display().to_string()) && m.contains("s.toml"),
        "{m}"
    );
    assert!(m.contains("holds"), "{m}");
    // The working directory as an input refuses `.` and its parents.
    let cwd = std::env::current_dir().unwrap();
    let here: [&Path; 1] = [&cwd];
    assert!(check_output_vs_inputs(Path::new("."), &here).is_err());
    assert!(check_output_vs_inputs(Path::new(".."), &here).is_err());
    assert!(check_output_vs_inputs(Path::new("res-new"), &here).is_ok());
}

#[test]
fn force_replaces_only_empty_folders_and_folders_the_tool_wrote() {
    let d = tmp();
    let res = d.path().join("res");
    assert!(!may_replace_dir(&res).unwrap());
    std::fs::create_dir(&res).unwrap();
    assert!(may_replace_dir(&res).unwrap());
    std::fs::write(res.join("notes.txt"), "mine").unwrap();
    let e = may_replace_dir(&res).unwrap_err().to_string();
    assert!(
        e.contains("notes.txt") && e.contains("not written by"),
        "{e}"
    );
    // A folder the tool wrote.
    std::fs::remove_file(res.join("notes.txt")).unwrap();
    std::fs::create_dir_all(res.join("figures")).unwrap();
    std::fs::write(res.join("metrics.json"), "{}").unwrap();
    std::fs::write(res.join("figures/a.png"), "png").unwrap();
    write_manifest(&res, "run").unwrap();
    let m = read_manifest(&res).unwrap().unwrap();
    assert_eq!(m.entries, ["figures", "figures/a.png", "metrics.json"]);
    assert_eq!((m.tool.as_str(), m.command.as_str()), (TOOL_NAME, "run"));
    assert!(may_replace_dir(&res).unwrap());
    // ... to which the user added a file is the user's again.
    std::fs::write(res.join("figures/mine.txt"), "x").unwrap();
    let e = may_replace_dir(&res).unwrap_err().to_string();
    assert!(e.contains("figures/mine.txt"), "{e}");
    // A file, and a manifest that is not ours.
    let f = d.path().join("f.txt");
    std::fs::write(&f, "x").unwrap();
    assert!(may_replace_dir(&f)
        .unwrap_err()
        .to_string()
        .contains("not a folder"));
    let other = d.path().join("other");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join(MANIFEST_NAME), "{\"tool\": \"x\"}").unwrap();
    assert!(may_replace_dir(&other).is_err());
    // Content hashes: an edit is refused by name, a removal is not; an old manifest
    // without hashes is refused.
    std::fs::remove_file(res.join("figures/mine.txt")).unwrap();
    std::fs::write(res.join("metrics.json"), "{ }").unwrap();
    let e = may_replace_dir(&res).unwrap_err().to_string();
    assert!(e.contains("metrics.json was changed"), "{e}");
    std::fs::remove_file(res.join("metrics.json")).unwrap();
    assert!(may_replace_dir(&res).unwrap());
    let mut m = read_manifest(&res).unwrap().unwrap();
    assert_eq!(
        m.hashes.as_ref().unwrap()["figures/a.png"],
        content_hash(&res.join("figures/a.png")).unwrap()
    );
    m.hashes = None;
    std::fs::write(res.join(MANIFEST_NAME), serde_json::to_string(&m).unwrap()).unwrap();
    let e = may_replace_dir(&res).unwrap_err();
    assert!(matches!(e, GuardError::OldManifest { .. }), "{e}");
}

#[test]
fn single_files_are_atomic_and_never_replace_inputs() {
    let _l = lock();
    let d = tmp();
    let s = d.path().join("s.toml");
    std::fs::write(&s, "scenario").unwrap();
    let inputs: [&Path; 1] = [&s];
    let out = d.path().join("inv.json");
    write_file_atomic(&out, b"1", false, &inputs).unwrap();
    assert_eq!(std::fs::read(&out).unwrap(), b"1");
    crate::util::opt::spell_as_flags_in_tests();
    let e = write_file_atomic(&out, b"2", false, &inputs).unwrap_err();
    assert!(matches!(e, GuardError::Exists { .. }), "{e}");
    assert!(e.to_string().contains("--force"));
    write_file_atomic(&out, b"2", true, &inputs).unwrap();
    assert_eq!(std::fs::read(&out).unwrap(), b"2");
    // An input, directly or through a symlink, even with --force.
    let link = d.path().join("link.json");
    std::os::unix::fs::symlink(&s, &link).unwrap();
    for p in [&s, &link] {
        let e = write_file_atomic(p, b"x", true, &inputs).unwrap_err();
        assert!(matches!(e, GuardError::OutputHitsInput { .. }), "{e}");
    }
    assert_eq!(std::fs::read(&s).unwrap(), b"scenario");
    // A folder, and a missing parent; no temporary file is left.
    assert!(write_file_atomic(d.path(), b"x", true, &[]).is_err());
    assert!(write_file_atomic(&d.path().join("no/x.json"), b"x", true, &[]).is_err());
    // A long name works: the temporary name is short.
    let long = d.path().join("n".repeat(250));
    write_file_atomic(&long, b"x", false, &[]).unwrap();
    let mut names: Vec<String> = std::fs::read_dir(d.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["inv.json", "link.json", &"n".repeat(250), "s.toml"]);
    assert!(!registered_staging().iter().any(|p| p.starts_with(d.path())));
}

#[test]
fn staging_is_registered_cleaned_and_found_when_stale() {
    let _l = lock();
    let d = tmp();
    let a = d.path().join(".res.partial-1");
    let b = d.path().join(".x.json.partial-2");
    std::fs::create_dir_all(a.join("frames")).unwrap();
    std::fs::write(&b, "x").unwrap();
    let ga = StagingGuard::register(&a);
    {
        let _gb = StagingGuard::register(&b);
        assert!(registered_staging().iter().any(|p| p == &b));
    }
    assert!(!registered_staging().iter().any(|p| p == &b));
    assert_eq!(ga.path(), a.as_path());
    assert!(cleanup_staging() >= 1);
    assert!(stopping());
    reset_stopping();
    assert!(
        !a.exists() && b.exists(),
        "only registered paths are removed"
    );
    drop(ga);

    // Stale: only folders whose marker proves their process gone, whatever the name.
    let me = this_process().expect("Linux has /proc").clone();
    let mark = |name: &str, m: &StagingMarker| {
        let p = d.path().join(name);
        std::fs::create_dir_all(&p).unwrap();
        let text = serde_json::to_string(m).unwrap();
        std::fs::write(p.join(STAGING_MARKER_NAME), text).unwrap();
    };
    let dead = StagingMarker {
        pid: 4_194_999,
        ..me.clone()
    };
    mark(".res.partial-4194999", &dead);
    mark(".cobot-track-4194998-3.tmp", &dead);
    mark(".res.partial-7", &me);
    mark(
        ".res.partial-8",
        &StagingMarker {
            pid_ns: "pid:[1]".into(),
            ..dead.clone()
        },
    );
    std::fs::create_dir_all(d.path().join(".res.partial-4194997")).unwrap();
    std::fs::create_dir_all(d.path().join("res")).unwrap();
    let stale: Vec<String> = stale_staging(d.path())
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        stale,
        [".cobot-track-4194998-3.tmp", ".res.partial-4194999"]
    );
    assert_eq!(remove_stale_staging(d.path()).len(), 2);
    assert!(stale_staging(d.path()).is_empty());
    assert_eq!(
        staging_state(&d.path().join(".res.partial-7")),
        StagingState::Live
    );
    assert!(matches!(
        staging_state(&d.path().join(".res.partial-4194997")),
        StagingState::Unproved(_)
    ));
    // A folder the tool creates carries the marker of this process.
    let fresh = d.path().join(".new.partial-1");
    create_staging_dir(&fresh).unwrap();
    let m = read_staging_marker(&fresh).unwrap();
    assert_eq!((m.pid, &m.run_id), (me.pid, &me.run_id));
    assert_eq!(staging_state(&fresh), StagingState::Live);
    assert_eq!(staging_pid(".x.partial-12"), Some(12));
    assert_eq!(staging_pid("plain"), None);
}

#[test]
fn staging_names_fit_a_long_target() {
    let t = Path::new("/tmp").join("o".repeat(254));
    let s = staging_path_for(&t);
    let name = s.file_name().unwrap().to_string_lossy().into_owned();
    assert!(name.len() <= 255, "{}", name.len());
    assert_eq!(staging_pid(&name), Some(std::process::id()));
    assert_eq!(s.parent(), Some(Path::new("/tmp")));
    let short = staging_path_for(Path::new("out/res"));
    assert_eq!(
        short,
        PathBuf::from(format!("out/.res.partial-{}", std::process::id()))
    );
    // Cutting never splits a character.
    let t = Path::new("é".repeat(127).as_str()).to_path_buf();
    assert!(staging_path_for(&t).to_str().is_some());
}

#[test]
fn counts_and_rates_are_capped_with_the_flag_and_limit_named() {
    assert_eq!(cap_count("--threads", 8, MAX_THREADS).unwrap(), 8);
    let e = cap_count("--threads", 100_000, MAX_THREADS)
        .unwrap_err()
        .to_string();
    assert_eq!(e, "--threads 100000: at most 1024");
    assert_eq!(cap_positive_f64("--fps", 25.0, MAX_FPS).unwrap(), 25.0);
    for v in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e9] {
        let e = cap_positive_f64("--fps", v, MAX_FPS)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("--fps ") && e.contains("at most 1000"), "{e}");
    }
}

#[test]
fn fingerprints_follow_contents_not_paths() {
    let d = tmp();
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    std::fs::create_dir_all(&a).unwrap();
    std::fs::create_dir_all(&b).unwrap();
    for dir in [&a, &b] {
        std::fs::write(dir.join("s.toml"), "scenario").unwrap();
        std::fs::write(dir.join("m.xml"), "<mujoco/>").unwrap();
    }
    let fp = |dir: &Path| fingerprint_files(&[&dir.join("s.toml"), &dir.join("m.xml")]).unwrap();
    assert_eq!(fp(&a), fp(&b));
    assert_eq!(fp(&a).len(), 16);
    std::fs::write(b.join("m.xml"), "<mujoco />").unwrap();
    assert_ne!(fp(&a), fp(&b));
    // Order and boundaries count: "ab"+"c" differs from "a"+"bc".
    std::fs::write(a.join("x"), "ab").unwrap();
    std::fs::write(a.join("y"), "c").unwrap();
    std::fs::write(b.join("x"), "a").unwrap();
    std::fs::write(b.join("y"), "bc").unwrap();
    let two = |dir: &Path| fingerprint_files(&[&dir.join("x"), &dir.join("y")]).unwrap();
    assert_ne!(two(&a), two(&b));
    assert!(fingerprint_files(&[&a.join("missing")]).is_err());
    // FNV-1a test vector.
    let mut h = Fnv64::new();
    h.write(b"a");
    assert_eq!(h.finish(), 0xaf63_dc4c_8601_ec8c);
}

#[test]
fn messages_are_clipped() {
    assert_eq!(clip("short", 10), "short");
    let c = clip(&"x".repeat(400_000), 80);
    assert!(
        c.chars().count() < 110 && c.contains("400000 characters"),
        "{c}"
    );
}
