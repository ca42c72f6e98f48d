//! External controllers (`type = "external"`, protocol cobot-track/1): the C and Python
//! examples reproduce the built-in PD bit for bit, and every way a process can fail ends the
//! run with one clear error naming it, with the process reaped and no output left behind.

use std::path::{Path, PathBuf};
use std::process::Command;

use cobot_track::present::tables::metrics_document;
use cobot_track::scenario::Scenario;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Builds examples/external/pd.c with the system compiler into `dir`.
fn build_c(dir: &Path) -> PathBuf {
    let exe = dir.join("pd_controller");
    let st = Command::new("cc")
        .args(["-O2", "-ffp-contract=off", "-o"])
        .arg(&exe)
        .arg(repo().join("examples/external/pd.c"))
        .status()
        .expect("the system C compiler (cc) runs");
    assert!(st.success(), "cc failed on examples/external/pd.c");
    exe
}

/// A scenario file in `dir`: `base`'s settings (a scenario of the repo) with `controllers`
/// (TOML `[[controllers]]` entries) instead of its own, and the duration cut to `duration`.
fn scenario(dir: &Path, base: &str, duration: f64, controllers: &str) -> PathBuf {
    let text = std::fs::read_to_string(repo().join("scenarios").join(base)).unwrap();
    let models = repo().join("models");
    let head: String = text
        .split("[[controllers]]")
        .next()
        .unwrap()
        .replace("\"../models/", &format!("\"{}/", models.display()))
        .lines()
        .map(|l| {
            if l.starts_with("duration") {
                format!("duration = {duration}")
            } else if l.starts_with("steady_state_window") {
                format!("steady_state_window = {}", duration / 2.0)
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let path = dir.join("scenario.toml");
    std::fs::write(&path, format!("{head}\n{controllers}")).unwrap();
    path
}

fn list(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x}"))
        .collect::<Vec<_>>()
        .join(",")
}

/// The PD gains the bandwidth rule of cobot_sine gives (the resolved scenario's numbers).
fn rule_gains(dir: &Path) -> (Vec<f64>, Vec<f64>) {
    let path = scenario(
        dir,
        "cobot_sine.toml",
        0.1,
        "[[controllers]]\nname = \"PD\"\ntype = \"pd\"\ngains = { bandwidth = 8.0, damping_ratio = 1.0 }\n",
    );
    let sc = Scenario::from_file(&path).unwrap();
    match &sc.config.controllers[0] {
        cobot_track::control::ControllerConfig::Pd { kp, kd, .. } => (kp.clone(), kd.clone()),
        _ => unreachable!(),
    }
}

fn same_run(path: &Path, names: &[&str]) {
    let mut sc = Scenario::from_file(path).unwrap();
    let runs = sc.run_all().unwrap();
    let doc = metrics_document(&sc, &runs);
    let base = &runs[0];
    assert!(base.log.len() > 100);
    for (r, name) in runs.iter().zip(names).skip(1) {
        assert_eq!(&r.name, name);
        assert!(r.diverged.is_none());
        for (a, b) in [
            (&base.log.q, &r.log.q),
            (&base.log.qd, &r.log.qd),
            (&base.log.tau_cmd, &r.log.tau_cmd),
            (&base.log.tau, &r.log.tau),
            (&base.log.q_ref, &r.log.q_ref),
        ] {
            assert_eq!(a.len(), b.len());
            let bits = |v: &Vec<f64>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(a), bits(b), "{name} differs from {}", base.name);
        }
        let m = |k: &str| doc["controllers"][k]["joints"].to_string();
        assert_eq!(m(&base.name), m(name));
    }
}

#[test]
fn the_c_and_python_examples_reproduce_the_builtin_pd_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let c = build_c(dir.path());
    let py = repo().join("examples/external/pd.py");
    // The paper arm with the paper's PD gains.
    let ctrls = format!(
        "[[controllers]]\nname = \"PD\"\ntype = \"pd\"\nkp = [10.0, 10.0]\nkd = [5.0, 5.0]\n\
         [[controllers]]\nname = \"PD_C\"\ntype = \"external\"\ncommand = [\"{}\", \"10,10\", \"5,5\"]\n\
         [[controllers]]\nname = \"PD_PY\"\ntype = \"external\"\ncommand = [\"python3\", \"{}\", \"10,10\", \"5,5\"]\n",
        c.display(),
        py.display()
    );
    let path = scenario(dir.path(), "paper_sine.toml", 2.0, &ctrls);
    same_run(&path, &["PD", "PD_C", "PD_PY"]);

    // The 6-DOF cobot with torque limits, with the gains its bandwidth rule gives.
    let (kp, kd) = rule_gains(dir.path());
    let ctrls = format!(
        "[[controllers]]\nname = \"PD\"\ntype = \"pd\"\nkp = [{}]\nkd = [{}]\n\
         [[controllers]]\nname = \"PD_C\"\ntype = \"external\"\ncommand = [\"{}\", \"{}\", \"{}\"]\n\
         [[controllers]]\nname = \"PD_PY\"\ntype = \"external\"\ncommand = [\"python3\", \"{}\", \"{}\", \"{}\"]\n",
        list(&kp),
        list(&kd),
        c.display(),
        list(&kp),
        list(&kd),
        py.display(),
        list(&kp),
        list(&kd),
    );
    let path = scenario(dir.path(), "cobot_sine.toml", 1.0, &ctrls);
    same_run(&path, &["PD", "PD_C", "PD_PY"]);
}

/// The error a one-controller scenario with this external `command` ends with.
fn failure(dir: &Path, command: &str, extra: &str) -> String {
    let ctrls = format!(
        "[[controllers]]\nname = \"EXT\"\ntype = \"external\"\ncommand = {command}\n{extra}"
    );
    let path = scenario(dir, "paper_sine.toml", 0.05, &ctrls);
    let mut sc = match Scenario::from_file(&path) {
        Ok(sc) => sc,
        Err(e) => return e.to_string(),
    };
    let e = sc.run_all().expect_err("the run fails");
    e.to_string()
}

/// A shell script as an external controller, written to `dir`.
fn sh(dir: &Path, name: &str, body: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).unwrap();
    format!("[\"sh\", \"{}\"]", p.display())
}

#[test]
fn every_failing_process_ends_the_run_with_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let hello = r#"read l; echo '{"ok": true}'"#;
    let cases: Vec<(String, &str, &str)> = vec![
        (
            "[\"no-such-program-xyz\"]".into(),
            "",
            "cannot start `no-such-program-xyz`",
        ),
        ("[]".into(), "", "must name a program"),
        (
            sh(d, "hang.sh", "sleep 30"),
            "start_timeout = 0.3",
            "did not answer the handshake within 0.3 s",
        ),
        (
            sh(d, "hang2.sh", &format!("{hello}; sleep 30")),
            "timeout = 0.3",
            "did not answer within 0.3 s at t = 0 s",
        ),
        (
            sh(d, "die.sh", "exit 3"),
            "",
            "exited before answering the handshake (exited with status 3)",
        ),
        (
            sh(d, "die2.sh", &format!("{hello}; echo boom >&2; exit 4")),
            "",
            "exited early, at t = 0 s (exited with status 4); its stderr ended with: boom",
        ),
        (
            sh(d, "garbage.sh", "read l; echo hello"),
            "",
            "answered the handshake with \"hello\"",
        ),
        (
            sh(
                d,
                "refuse.sh",
                r#"read l; echo '{"ok": false, "error": "no such arm"}'"#,
            ),
            "",
            "refused the handshake: no such arm",
        ),
        (
            sh(
                d,
                "short.sh",
                &format!("{hello}; head -c 88 >/dev/null; printf 'abcdefgh'; sleep 30"),
            ),
            "timeout = 0.3",
            "it sent 8 of the 16 bytes",
        ),
        (
            sh(
                d,
                "long.sh",
                &format!(
                    "{hello}; head -c 88 >/dev/null; printf 'abcdefghabcdefghabcdefgh'; sleep 30"
                ),
            ),
            "",
            "a frame of the wrong size",
        ),
        (
            // Two f64 NaN (0x7ff8000000000000, little-endian).
            sh(
                d,
                "nan.sh",
                &format!(
                    r"{hello}; head -c 88 >/dev/null; printf '\000\000\000\000\000\000\370\177\000\000\000\000\000\000\370\177'; sleep 30"
                ),
            ),
            "",
            "sent a torque that is not finite at t = 0 s: joint 1 = NaN",
        ),
        (
            "[\"sh\", \"-c\", \"read l\"]".into(),
            "timeout = -1",
            "timeout = -1: must be a time > 0 s",
        ),
    ];
    for (command, extra, needle) in cases {
        let t0 = std::time::Instant::now();
        let e = failure(d, &command, extra);
        assert!(e.contains(needle), "{command}: {e}");
        assert!(
            t0.elapsed().as_secs() < 10,
            "{command} took {:?}",
            t0.elapsed()
        );
    }
}

#[test]
fn a_failing_external_controller_leaves_no_output_folder() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cmd = sh(d, "die.sh", r#"read l; echo '{"ok": true}'; exit 5"#);
    let ctrls = format!("[[controllers]]\nname = \"EXT\"\ntype = \"external\"\ncommand = {cmd}\n");
    let path = scenario(d, "paper_sine.toml", 0.05, &ctrls);
    let out = d.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_cobot-track"))
        .arg("run")
        .arg(&path)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("controller EXT") && err.contains("exited with status 5"),
        "{err}"
    );
    assert!(!out.exists(), "a half-written output folder was left");
    let left: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert!(
        left.iter().all(|n| !n.to_string_lossy().contains("out")),
        "{left:?}"
    );
}

#[test]
fn a_relative_program_path_in_a_scenario_loaded_by_a_relative_path_starts() {
    // The scenario is named relative to the current folder (as on a command line) and its
    // program relative to the scenario's folder, both with spaces: the program is found once.
    let root = tempfile::tempdir_in(repo().join("target")).unwrap();
    let sub = root.path().join("my scenarios");
    let bin = root.path().join("my ctrl");
    std::fs::create_dir_all(&sub).unwrap();
    std::fs::create_dir_all(&bin).unwrap();
    let c = build_c(&bin);
    std::fs::rename(&c, bin.join("pd controller")).unwrap();
    let ctrls = "[[controllers]]\nname = \"PD\"\ntype = \"pd\"\nkp = [10.0, 10.0]\nkd = [5.0, 5.0]\n\
         [[controllers]]\nname = \"PD_C\"\ntype = \"external\"\ncommand = [\"../my ctrl/pd controller\", \"10,10\", \"5,5\"]\n";
    let path = scenario(&sub, "paper_sine.toml", 0.2, ctrls);
    let cwd = std::env::current_dir().unwrap();
    let rel = path
        .strip_prefix(&cwd)
        .expect("the test runs in the crate's folder");
    assert!(rel.is_relative());
    same_run(rel, &["PD", "PD_C"]);
}

#[test]
fn an_interrupted_cli_run_leaves_no_controller_process_behind() {
    // A controller that answers every frame but would outlive its closed stdin: SIGINT to
    // the tool mid-run (it ends by `_exit` after its cleanup) must not leave it running.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pidfile = d.join("pid");
    let script = format!(
        "import json, os, struct, sys, time\n\
         open({:?}, 'w').write(str(os.getpid()))\n\
         n = json.loads(sys.stdin.buffer.readline())['n']\n\
         sys.stdout.buffer.write(b'{{\"ok\": true}}\\n'); sys.stdout.flush()\n\
         while sys.stdin.buffer.read(8 * (1 + 5 * n)):\n\
         \x20   sys.stdout.buffer.write(struct.pack('<%dd' % n, *[0.0] * n)); sys.stdout.flush()\n\
         time.sleep(60)\n",
        pidfile.display().to_string()
    );
    std::fs::write(d.join("c.py"), script).unwrap();
    let ctrls =
        "[[controllers]]\nname = \"EXT\"\ntype = \"external\"\ncommand = [\"python3\", \"c.py\"]\n";
    let path = scenario(d, "paper_sine.toml", 1000.0, ctrls);
    let mut tool = Command::new(env!("CARGO_BIN_EXE_cobot-track"))
        .arg("run")
        .arg(&path)
        .arg("--out")
        .arg(d.join("out"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while !pidfile.exists() || std::fs::read_to_string(&pidfile).unwrap().is_empty() {
        assert!(t0.elapsed().as_secs() < 60, "the controller never started");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    std::thread::sleep(std::time::Duration::from_millis(500));
    let pid: i32 = std::fs::read_to_string(&pidfile)
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    // SAFETY: signals to processes this test started.
    unsafe { libc::kill(tool.id() as i32, libc::SIGINT) };
    let st = tool.wait().unwrap();
    assert_eq!(st.code(), Some(130));
    let t1 = std::time::Instant::now();
    // Gone (or a zombie of init's, about to be reaped): /proc/PID/stat says so.
    loop {
        let state = std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .ok()
            .and_then(|s| s.rsplit(')').next().map(|r| r.trim().chars().next()))
            .flatten();
        if matches!(state, None | Some('Z') | Some('X')) {
            break;
        }
        assert!(
            t1.elapsed().as_secs() < 5,
            "the controller (pid {pid}) outlived the tool"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    assert!(!d.join("out").exists());
}
