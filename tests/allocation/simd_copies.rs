//! The per-step recursions run an AVX2 copy where the CPU has it and a baseline copy
//! elsewhere (docs/speed.md): whole runs of the 6- and 7-DOF arms give the same bytes with
//! either, every controller's log and the metrics. `COBOT_TRACK_NO_AVX2=1` forces the baseline.
#![cfg(feature = "mujoco")]

use crate::common::root;

fn run_with(scenario: &str, out: &std::path::Path, baseline: bool) {
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_cobot-track"));
    cmd.args(["run", &root(scenario).to_string_lossy(), "--out"])
        .arg(out)
        .env_remove("COBOT_TRACK_NO_AVX2");
    if baseline {
        cmd.env("COBOT_TRACK_NO_AVX2", "1");
    }
    let r = cmd.output().expect("the binary runs");
    assert!(
        r.status.success(),
        "{scenario}: {}",
        String::from_utf8_lossy(&r.stderr)
    );
}

/// The copy `cobot-track instructions` reports running, with `COBOT_TRACK_NO_AVX2` set to
/// `value` (or unset).
fn copy_reported(value: Option<&str>) -> String {
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_cobot-track"));
    cmd.args([
        "instructions",
        &root("tests/scenarios/arm7_sine.toml").to_string_lossy(),
    ])
    .env_remove("COBOT_TRACK_NO_AVX2");
    if let Some(v) = value {
        cmd.env("COBOT_TRACK_NO_AVX2", v);
    }
    let r = cmd.output().expect("the binary runs");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    v["simd_copy"].as_str().unwrap().to_string()
}

#[test]
fn the_variable_picks_the_copy() {
    #[cfg(target_arch = "x86_64")]
    let has_avx2 = std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    let has_avx2 = false;
    let wide = if has_avx2 {
        "avx2"
    } else {
        eprintln!("no AVX2 on this CPU: both runs below use the baseline copy");
        "baseline"
    };
    assert_eq!(copy_reported(None), wide);
    assert_eq!(copy_reported(Some("")), wide);
    assert_eq!(copy_reported(Some("0")), wide);
    assert_eq!(copy_reported(Some("1")), "baseline");
    assert_eq!(copy_reported(Some("yes")), "baseline");
}

#[test]
fn both_copies_write_the_same_bytes_on_the_tree_arms() {
    for sc in [
        "scenarios/cobot_sine.toml",
        "tests/scenarios/arm7_sine.toml",
    ] {
        let tmp = tempfile::tempdir().unwrap();
        let (wide, base) = (tmp.path().join("wide"), tmp.path().join("base"));
        run_with(sc, &wide, false);
        run_with(sc, &base, true);
        let mut compared = 0;
        for e in std::fs::read_dir(&wide).unwrap() {
            let name = e.unwrap().file_name();
            let n = name.to_string_lossy();
            if !(n.ends_with(".csv") || n == "metrics.json") {
                continue;
            }
            let (a, b) = (
                std::fs::read(wide.join(&name)).unwrap(),
                std::fs::read(base.join(&name)).unwrap(),
            );
            assert!(
                a == b,
                "{sc}: {n} differs between the AVX2 and baseline copies"
            );
            compared += 1;
        }
        // metrics.json and one log per controller (PD, PDR, CT at least).
        assert!(compared >= 4, "{sc}: only {compared} files compared");
    }
}
