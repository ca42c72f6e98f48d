//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod counting;
pub mod mutate;
pub mod tree;

use std::path::PathBuf;

/// Path of a file relative to the crate root.
pub fn root(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// Relative difference `|a - b| / max(1, |a|, |b|)`, the measure the tolerances refer to.
pub fn rel_diff(a: f64, b: f64) -> f64 {
    (a - b).abs() / 1f64.max(a.abs()).max(b.abs())
}

/// Output of one run of the binary.
pub struct Run {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

/// Runs the `cobot-track` binary with `args` in `dir`.
pub fn run_in(dir: &std::path::Path, args: &[&str]) -> Run {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cobot-track"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the binary runs");
    Run {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// Runs the binary from the crate root.
pub fn run(args: &[&str]) -> Run {
    run_in(&root(""), args)
}

/// Asserts a clean failure: non-zero exit, one `error:` line naming `needle`, no panic.
pub fn assert_clean_failure(r: &Run, needle: &str) {
    assert_ne!(r.code, 0, "expected failure; stdout: {}", r.stdout);
    assert!(!r.stderr.contains("panicked"), "panic: {}", r.stderr);
    assert!(r.stderr.starts_with("error: "), "stderr: {}", r.stderr);
    assert!(
        r.stderr.contains(needle),
        "expected '{needle}' in: {}",
        r.stderr
    );
}

/// Whether the slow tier runs (`.ci/run` sets `COBOT_TRACK_SLOW_TIER=1`): the fuzz suites
/// then try their full counts, the fast tier a fifth of them.
pub fn slow_tier() -> bool {
    std::env::var_os("COBOT_TRACK_SLOW_TIER").is_some_and(|v| v == "1")
}

/// A fuzz count: `full` in the slow tier, a fifth of it (at least 1) in the fast tier.
pub fn fuzz_cases(full: u32) -> u32 {
    if slow_tier() {
        full
    } else {
        (full / 5).max(1)
    }
}
