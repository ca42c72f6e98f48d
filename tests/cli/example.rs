//! The library example builds with the tests (`cargo test` builds examples) and runs.

use std::path::PathBuf;
use std::process::Command;

fn example(name: &str) -> PathBuf {
    // target/<profile>/deps/example-<hash> -> target/<profile>/examples/<name>
    let exe = std::env::current_exe().unwrap();
    exe.parent()
        .unwrap()
        .parent()
        .unwrap()
        .join("examples")
        .join(name)
}

#[test]
fn the_run_scenario_example_prints_a_metric_per_controller() {
    let bin = example("run_scenario");
    assert!(bin.exists(), "{} was not built", bin.display());
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/ci/ci_sine.toml");
    let out = Command::new(&bin).arg(scenario).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines.len() >= 2, "{text}");
    for l in &lines {
        let v: f64 = l
            .split("= ")
            .nth(1)
            .and_then(|s| s.split_whitespace().next())
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("no number in {l:?}"));
        assert!(v.is_finite() && v >= 0.0, "{l}");
    }
}
