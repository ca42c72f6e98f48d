//! Data safety: a sweep step survives SIGTERM to its process group, and a second run into an
//! output another run is writing is refused.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use super::harness::*;
use crate::common::root;

/// Runs `deploy/slurm/sweep.sbatch` as Slurm would run array task 0 of 1 (without Slurm),
/// in its own process group, from `dir`.
fn sbatch_step(dir: &Path, samples: &str) -> Child {
    use std::os::unix::process::CommandExt;
    Command::new("bash")
        .arg(root("deploy/slurm/sweep.sbatch"))
        .current_dir(dir)
        .env("COBOT_TRACK_BIN", env!("CARGO_BIN_EXE_cobot-track"))
        .env("SCENARIO", "w.toml")
        .env("SAMPLES", samples)
        .env("SHARDS", "1")
        .env("THREADS", "1")
        .env("OUT", "shards")
        .env("SLURM_ARRAY_TASK_ID", "0")
        .env("SLURM_JOB_ID", "1")
        .env_remove("SLURM_RESTART_COUNT")
        .process_group(0)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("bash runs the job script")
}

fn step_output(c: Child) -> (Option<i32>, String) {
    let o = c.wait_with_output().expect("the step ends");
    let text =
        String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr);
    (o.status.code(), text)
}

/// Issue 20: SIGTERM to the whole process group of a running sweep.sbatch step reaches
/// cobot-track once; it writes its checkpoint, and the resumed shard is bit-identical to an
/// uninterrupted one.
#[test]
fn sweep_step_survives_sigterm_to_its_process_group() {
    let samples = "60";
    let full = tempfile::tempdir().unwrap();
    let cut = tempfile::tempdir().unwrap();
    for d in [full.path(), cut.path()] {
        project(d, "").unwrap();
    }
    let (code, text) = step_output(sbatch_step(full.path(), samples));
    assert_eq!(code, Some(0), "{text}");

    let child = sbatch_step(cut.path(), samples);
    let pgid = child.id();
    let t0 = Instant::now();
    while has_entry(&cut.path().join("shards"), ".0.partial").is_none() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the step never started"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(700));
    let st = Command::new("kill")
        .args(["-TERM", "--", &format!("-{pgid}")])
        .status()
        .unwrap();
    assert!(st.success());
    let (code, text) = step_output(child);
    assert_eq!(code, Some(130), "{text}");
    assert!(text.contains("checkpoint written"), "{text}");
    // Exactly one signal reached the tool: it never reports a repeat.
    assert!(!text.contains("already stopping"), "{text}");
    let shards = cut.path().join("shards");
    assert!(shards.join("0.checkpoint.json").is_file(), "{text}");
    assert!(!shards.join("0/shard.json").exists());

    let (code, text) = step_output(sbatch_step(cut.path(), samples));
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("continuing from"), "{text}");
    for f in ["samples.csv", "shard.json"] {
        let a = std::fs::read(full.path().join("shards/0").join(f)).unwrap();
        let b = std::fs::read(shards.join("0").join(f)).unwrap();
        assert!(a == b, "{f} differs after the resume");
    }
    assert!(!shards.join("0.checkpoint.json").exists());
}

#[test]
fn a_second_run_into_an_output_another_run_is_writing_is_refused() {
    // Two writers of one output would share its checkpoint and race to move their results
    // into place: the second is refused while the first's staging is live.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("learned");
    let learn = root("scenarios/paper_learn.toml");
    let args = |o: &Path| {
        vec![
            "learn".to_string(),
            learn.display().to_string(),
            "--out".into(),
            o.display().to_string(),
            "--iterations".into(),
            "150".into(),
        ]
    };
    let mut first = Command::new(env!("CARGO_BIN_EXE_cobot-track"))
        .args(args(&out))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    let staging = || {
        std::fs::read_dir(tmp.path()).unwrap().flatten().any(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(".learned.partial-")
        })
    };
    while !staging() && started.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(staging(), "the first run made no staging folder");
    let second = crate::common::run_in(
        tmp.path(),
        &args(&out).iter().map(String::as_str).collect::<Vec<_>>(),
    );
    let first_done = first.wait().unwrap();
    assert_ne!(second.code, 0, "{}", second.stdout);
    assert!(
        second.stderr.contains("another run (process")
            && second.stderr.contains("is writing it now"),
        "{}",
        second.stderr
    );
    // The first run is untouched by the refusal and finishes its output.
    assert!(first_done.success());
    assert!(out.join("gains.toml").is_file());
}
