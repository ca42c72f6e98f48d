//! `[plant.sampling]` end to end: the defaults reproduce the ideal loop bit for bit, a delay
//! of one control period changes the run, PDRF diverges at a 10 ms period while PD and PDR
//! survive, and the hardware-like variant runs on the paper scenarios.

use crate::common::root;
use cobot_track::config::scenario::ScenarioConfig;
use cobot_track::study::margins::hardware_like;

fn paper(file: &str) -> (ScenarioConfig, std::path::PathBuf) {
    ScenarioConfig::load(&root(&format!("scenarios/{file}"))).unwrap()
}

fn run(
    cfg: &ScenarioConfig,
    dir: &std::path::Path,
    name: &str,
) -> cobot_track::scenario::ControllerRun {
    let mut sc = cfg.clone().build(dir).unwrap();
    let k = sc.controller_index(name).unwrap();
    sc.run_controller(k).unwrap()
}

#[test]
fn an_explicit_ideal_sampling_table_is_the_default_bit_for_bit_and_a_delay_changes_the_run() {
    let (cfg, dir) = paper("paper_step.toml");
    let base = run(&cfg, &dir, "PDR");
    let mut zero = cfg.clone();
    zero.plant.sampling.delay = Some(0.0);
    let same = run(&zero, &dir, "PDR");
    assert_eq!(base.log.q, same.log.q);
    assert_eq!(base.log.tau, same.log.tau);
    let mut late = cfg.clone();
    late.plant.sampling.delay = cfg.plant.control_period;
    let d = run(&late, &dir, "PDR");
    assert!(d.diverged.is_none());
    assert_ne!(base.log.q, d.log.q);
    // The first period applies zero torque; afterwards each torque is the previous command.
    let n = d.log.n;
    assert!(d.log.tau[..n].iter().all(|&t| t == 0.0));
    assert_eq!(d.log.tau[n..2 * n], d.log.tau_cmd[..n]);
}

#[test]
fn pdrf_diverges_at_a_10_ms_period_while_pd_and_pdr_survive() {
    for file in ["paper_step.toml", "paper_sine.toml"] {
        let (mut cfg, dir) = paper(file);
        cfg.plant.control_period = Some(0.01);
        let f = run(&cfg, &dir, "PDRF");
        let d = f.diverged.expect("PDRF should diverge at 10 ms");
        assert!(d.time < 0.2, "{file}: diverged only at {}", d.time);
        assert!(d.reason.contains("joint 2"), "{file}: {}", d.reason);
        for name in ["PD", "PDR"] {
            assert!(run(&cfg, &dir, name).diverged.is_none(), "{file}: {name}");
        }
    }
}

#[test]
fn the_cli_reports_pdrf_at_10_ms_as_diverged_and_exits_non_zero() {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root("scenarios/paper_step.toml"))
        .unwrap()
        .replace("control_period = 0.001 ", "control_period = 0.01 ")
        .replace("../models/", &format!("{}/", root("models").display()))
        .replace(
            "\"paper_gains.toml\"",
            &format!("\"{}\"", root("scenarios/paper_gains.toml").display()),
        );
    std::fs::write(tmp.path().join("s.toml"), text).unwrap();
    let r = crate::common::run_in(tmp.path(), &["run", "s.toml", "--out", "res"]);
    assert_ne!(r.code, 0, "{}", r.stdout);
    assert!(
        r.stdout.contains("PDRF") && r.stdout.contains("DIVERGED"),
        "{}",
        r.stdout
    );
    assert!(r.stderr.contains("diverged: PDRF"), "{}", r.stderr);
}

#[test]
fn the_hardware_like_variant_runs_on_the_paper_scenarios() {
    for file in ["paper_step.toml", "paper_sine.toml"] {
        let (cfg, dir) = paper(file);
        let hw = hardware_like(&cfg);
        assert_eq!(hw.plant.sampling.delay, Some(0.001));
        let ideal = run(&cfg, &dir, "PDR");
        let r = run(&hw, &dir, "PDR");
        assert!(r.diverged.is_none(), "{file}");
        assert_ne!(ideal.log.q, r.log.q, "{file}: the variant changed nothing");
        assert!(r.metrics.iter().all(|m| m.ss_max_abs_deg.is_finite()));
    }
}
