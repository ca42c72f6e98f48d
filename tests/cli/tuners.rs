//! The tuner schemes of `[learning]` (docs/tuners.md): CMA-ES and Bayesian optimisation on
//! the MuJoCo plant, their checkpoints, the scheme chosen when none is named, bad settings,
//! and `study tuners`.

use crate::common::{assert_clean_failure, root, run, run_in};
use crate::learner::{learner_from, straight_and_resumed, Resumed};
use cobot_track::config::learning::{recommended_scheme, CmaesConfig, LearnScheme};
use cobot_track::scenario::ScenarioConfig;

/// The paper's learning scenario, 0.5 s episodes, learned by `scheme` in the same box.
fn short(scheme: LearnScheme, iterations: u64) -> (ScenarioConfig, std::path::PathBuf) {
    let (mut cfg, dir) = ScenarioConfig::load(&root("scenarios/paper_learn.toml")).unwrap();
    cfg.duration = 0.5;
    cfg.metrics.steady_state_window = None;
    let l = cfg.learning.as_mut().unwrap();
    l.iterations = iterations;
    l.scheme = Some(scheme);
    if matches!(scheme, LearnScheme::Cmaes | LearnScheme::Bo) {
        l.min = Some(std::mem::take(&mut l.es.min).into());
        l.max = Some(std::mem::take(&mut l.es.max).into());
        l.es = Default::default();
    }
    (cfg, dir)
}

#[test]
fn cmaes_and_bo_resumed_from_a_checkpoint_end_like_an_uninterrupted_run() {
    for scheme in [LearnScheme::Cmaes, LearnScheme::Bo] {
        let (cfg, dir) = short(scheme, 20);
        let Resumed {
            straight, resumed, ..
        } = straight_and_resumed(&cfg, &dir, 11, 20);
        assert_eq!(straight.csv(), resumed.csv(), "{scheme:?}");
        assert_eq!(straight.tuner().state(), resumed.tuner().state());
        let g = straight.gains_file();
        // Episode 1 scores the start gains; learning found cheaper ones.
        assert_eq!(straight.rows()[0].gains, vec![10.0, 5.0, 10.0, 5.0]);
        assert!(g.best_cost < 0.5 * g.first_cost, "{scheme:?}: {g:?}");
        assert_eq!(straight.report().tuner.scheme, scheme.name());
    }
}

#[test]
fn a_checkpoint_of_another_scheme_is_refused() {
    let (es_cfg, dir) = short(LearnScheme::Es, 6);
    let (cma_cfg, _) = short(LearnScheme::Cmaes, 12);
    let (bo_cfg, _) = short(LearnScheme::Bo, 12);
    let mut es = learner_from(&es_cfg, &dir);
    let mut cma = learner_from(&cma_cfg, &dir);
    for _ in 0..3 {
        es.step().unwrap();
        cma.step().unwrap();
    }
    let cases = [
        (&bo_cfg, cma.checkpoint(), "scheme = \"cmaes\""),
        (&cma_cfg, es.checkpoint(), "scheme = \"es\""),
        (&es_cfg, cma.checkpoint(), "scheme = \"cmaes\""),
    ];
    for (cfg, cp, needle) in cases {
        let mut l = learner_from(cfg, &dir);
        let e = l.restore(cp).unwrap_err().to_string();
        assert!(e.contains(needle), "{e}");
        assert!(
            e.contains("another tuner's state cannot be continued"),
            "{e}"
        );
    }
    // Without the scheme field (an older writer), the search state still names it.
    let mut cp = cma.checkpoint();
    cp.scheme = None;
    let e = learner_from(&bo_cfg, &dir).restore(cp).unwrap_err();
    assert!(e.to_string().contains("\"cmaes\""), "{e}");
}

#[test]
fn without_a_named_scheme_learning_uses_the_recommended_one() {
    let (mut cfg, dir) = short(LearnScheme::Cmaes, 20);
    cfg.learning.as_mut().unwrap().scheme = None;
    let l = learner_from(&cfg, &dir);
    assert_eq!(l.scheme(), recommended_scheme(4));
    // The scenario's [learning.es] sinusoid (no scheme named) stays extremum seeking ...
    let (mut es, _) = short(LearnScheme::Es, 20);
    es.learning.as_mut().unwrap().scheme = None;
    assert_eq!(learner_from(&es, &dir).scheme(), LearnScheme::Es);
    // ... and the bundled paper scenario names it.
    let (paper, _) = ScenarioConfig::load(&root("scenarios/paper_learn.toml")).unwrap();
    assert_eq!(paper.learning.unwrap().scheme, Some(LearnScheme::Es));
}

#[test]
fn the_default_box_is_a_tenth_to_ten_times_the_start_gains() {
    let (mut cfg, dir) = short(LearnScheme::Cmaes, 20);
    let l = cfg.learning.as_mut().unwrap();
    l.min = None;
    l.max = None;
    let learner = learner_from(&cfg, &dir);
    let (lo, hi) = learner.gain_box();
    assert_eq!(lo, &[1.0, 0.5, 1.0, 0.5]);
    assert_eq!(hi, &[100.0, 50.0, 100.0, 50.0]);
}

/// The paper's learning scenario as text with absolute model paths, 4 episodes of 0.3 s,
/// with `[learning]` lines edited.
fn learn_text(edit: impl Fn(String) -> String) -> String {
    let t = std::fs::read_to_string(root("scenarios/paper_learn.toml"))
        .unwrap()
        .replace("../models/", &format!("{}/", root("models").display()))
        .replace("iterations = 500 ", "iterations = 4 ")
        .replace("duration = 4.0 ", "duration = 0.3 ")
        .replace("steady_state_window = 1.0", "steady_state_window = 0.1");
    edit(t)
}

/// The paper scenario learned by CMA-ES: the ES table replaced by a box and `extra`.
fn cmaes_text(extra: &str) -> String {
    learn_text(|t| {
        let head = &t[..t.find("[learning.es]").unwrap()];
        head.replace("scheme = \"es\"", "scheme = \"cmaes\"")
            + "min = [1.0, 0.5, 1.0, 0.5]\nmax = [2000.0, 200.0, 500.0, 50.0]\n"
            + extra
    })
}

#[test]
fn bad_tuner_settings_end_with_a_clear_message() {
    let cases: Vec<(String, &str)> = vec![
        (
            learn_text(|t| t.replace("scheme = \"es\"", "scheme = \"annealing\"")),
            "unknown variant `annealing`",
        ),
        (
            cmaes_text("[learning.cmaes]\npopulation = 9\n"),
            "learning.cmaes.population = 9: larger than a budget of 4 iterations",
        ),
        (
            cmaes_text("[learning.cmaes]\nsigma0 = 0.0\n"),
            "learning.cmaes.sigma0 = 0: must be a finite number > 0",
        ),
        (
            cmaes_text("[learning.cmaes]\nsigma0 = -0.5\n"),
            "learning.cmaes.sigma0 = -0.5",
        ),
        (
            cmaes_text("[learning.cmaes]\nsigma0 = nan\n"),
            "learning.cmaes.sigma0 = NaN",
        ),
        (
            cmaes_text("[learning.cmaes]\nsigma0 = inf\n"),
            "learning.cmaes.sigma0 = inf",
        ),
        (
            cmaes_text("").replace(
                "max = [2000.0, 200.0, 500.0, 50.0]",
                "max = [2000.0, 0.5, 500.0, 50.0]",
            ),
            "the box of kd1 is empty or a point (min = 0.5 >= max = 0.5)",
        ),
        (
            learn_text(|t| t.replace("max = [2000.0, 200.0,", "max = [0.5, 200.0,")),
            "learning.es: the box of kp1 is empty or a point (min = 1 >= max = 0.5)",
        ),
        (
            cmaes_text("[learning.bo]\ninitial = 3\n"),
            "learning.bo: only with scheme = \"bo\"",
        ),
        (
            learn_text(|t| t.replace("scheme = \"es\"", "scheme = \"bo\"")),
            "learning.es.amplitudes: only with scheme = \"es\" or \"spsa\"",
        ),
        (
            cmaes_text("[learning.es]\nmin = [1.0, 0.5, 1.0, 0.5]\nmax = [9.0, 9.0, 9.0, 9.0]\n"),
            "the box is given twice",
        ),
    ];
    for (text, needle) in cases {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("l.toml"), &text).unwrap();
        let r = run_in(dir.path(), &["learn", "l.toml", "--out", "res"]);
        assert_clean_failure(&r, needle);
        assert!(
            !dir.path().join("res").exists(),
            "{needle}: nothing written"
        );
    }
}

#[test]
fn a_cmaes_learning_resumes_from_its_checkpoint_and_refuses_another_schemes() {
    let dir = tempfile::tempdir().unwrap();
    let text = cmaes_text("").replace("iterations = 4 ", "iterations = 12 ");
    std::fs::write(dir.path().join("c.toml"), &text).unwrap();
    let r = run_in(dir.path(), &["learn", "c.toml", "--out", "res"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("CMA-ES on 4 gains"), "{}", r.stdout);
    let full = std::fs::read_to_string(dir.path().join("res/learning.csv")).unwrap();
    // The learner's own checkpoint of 2 episodes, continued by the command line.
    let (cfg, cdir) = ScenarioConfig::load(&dir.path().join("c.toml")).unwrap();
    let mut l = learner_from(&cfg, &cdir);
    l.step().unwrap();
    l.step().unwrap();
    let cp = dir.path().join("half.checkpoint.json");
    cobot_track::learning::write_checkpoint(&cp, &l.checkpoint()).unwrap();
    let r = run_in(
        dir.path(),
        &["learn", "c.toml", "--out", "half", "--resume"],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let resumed = std::fs::read_to_string(dir.path().join("half/learning.csv")).unwrap();
    assert_eq!(full, resumed);
    // The same checkpoint against the scenario turned to Bayesian optimisation.
    let cp2 = dir.path().join("other.checkpoint.json");
    cobot_track::learning::write_checkpoint(&cp2, &l.checkpoint()).unwrap();
    let bo = text.replace("scheme = \"cmaes\"", "scheme = \"bo\"");
    std::fs::write(dir.path().join("c.toml"), bo).unwrap();
    let r = run_in(
        dir.path(),
        &["learn", "c.toml", "--out", "other", "--resume"],
    );
    assert_clean_failure(&r, "the checkpoint was written by scheme = \"cmaes\"");
}

#[test]
fn cmaes_settings_keep_their_defaults_when_absent() {
    let c: CmaesConfig = toml::from_str("").unwrap();
    assert_eq!(c, CmaesConfig::default());
    assert_eq!(c.sigma0, 0.25);
    assert!(toml::from_str::<CmaesConfig>("lambda = 4").is_err());
}

#[test]
fn study_tuners_renders_merged_rows_and_refuses_bad_files() {
    let dir = tempfile::tempdir().unwrap();
    let row = |arm: &str, scheme: &str, e5: &str| {
        format!(
            r#"{{"arm": "{arm}", "scheme": "{scheme}", "seeds": 10, "episodes_to_20pct": 10,
              "episodes_to_5pct": {e5}, "final_cost": 0.01, "final_cost_rel": 0.004,
              "curve": {{"median": [1.0, 0.5, 0.01], "q1": [1.0, 0.4, 0.01], "q3": [1.0, 0.6, 0.02]}}}}"#
        )
    };
    let own = format!(
        "[{}, {}]",
        row("arm7", "cmaes", "40"),
        row("arm7", "es", "null")
    );
    let peers = format!("[{}]", row("arm7", "py-cmaes", "60"));
    std::fs::write(dir.path().join("own.json"), own).unwrap();
    std::fs::write(dir.path().join("peers.json"), peers).unwrap();
    let r = run_in(
        dir.path(),
        &[
            "study",
            "tuners",
            "--from",
            "own.json",
            "peers.json",
            "--out",
            "all",
        ],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let md = std::fs::read_to_string(dir.path().join("all/tuners.md")).unwrap();
    assert!(md.contains("| arm7 | - | cmaes | 10 | 10 | 40 |"), "{md}");
    assert!(md.contains("| arm7 | - | es | 10 | 10 | never |"), "{md}");
    assert!(
        md.contains("arm7: fastest to 5 % of the start cost: cmaes (40 episodes"),
        "{md}"
    );
    let rows: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("all/tuners.json")).unwrap())
            .unwrap();
    assert_eq!(rows.as_array().unwrap().len(), 3);
    assert!(dir.path().join("all/figures/tuners.png").is_file());
    std::fs::write(dir.path().join("bad.json"), "{\"arm\": 1}").unwrap();
    let r = run_in(
        dir.path(),
        &["study", "tuners", "--from", "bad.json", "--out", "x"],
    );
    assert_clean_failure(&r, "bad.json: not a list of tuner rows");
    // Rows are checked like any file read back: counts, costs and curves.
    for (bad, want) in [
        (
            row("arm7", "bo", "-3"),
            "row 1 (arm7 bo): episodes_to_5pct = -3",
        ),
        (
            row("arm7", "bo", "5").replace("\"final_cost\": 0.01", "\"final_cost\": -1"),
            "final_cost = -1: must be a finite number >= 0",
        ),
        (
            row("arm7", "bo", "5").replace("\"q3\": [1.0, 0.6, 0.02]", "\"q3\": [1.0]"),
            "curve: median, q1 and q3 must be lists of one length",
        ),
    ] {
        std::fs::write(dir.path().join("bad.json"), format!("[{bad}]")).unwrap();
        let r = run_in(
            dir.path(),
            &["study", "tuners", "--from", "bad.json", "--out", "x"],
        );
        assert_clean_failure(&r, want);
        assert!(!dir.path().join("x").exists());
    }
    let r = run(&["study", "tuners", "--schemes", "es,annealing", "--out", "x"]);
    assert_clean_failure(
        &r,
        "unknown scheme 'annealing': must be one of es, spsa, cmaes, bo",
    );
    let r = run(&["study", "tuners", "--threads", "0", "--out", "x"]);
    assert_clean_failure(&r, "--threads 0: at least one worker thread");
    let r = run(&["study", "tuners", "--arms", "ur10", "--out", "x"]);
    assert_clean_failure(&r, "--arms: unknown arm 'ur10'");
}

#[test]
#[ignore = "slow tier: run by .ci/run"]
fn study_tuners_quick_runs_every_scheme_on_every_arm() {
    let dir = tempfile::tempdir().unwrap();
    let scenarios = root("scenarios");
    let r = run_in(
        dir.path(),
        &[
            "study",
            "tuners",
            "--quick",
            "--scenarios",
            scenarios.to_str().unwrap(),
            "--out",
            "q",
        ],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let text = std::fs::read_to_string(dir.path().join("q/tuners.json")).unwrap();
    let rows: Vec<serde_json::Value> = serde_json::from_str(&text).unwrap();
    assert_eq!(rows.len(), 12);
    for arm in ["paper-2link", "ur5e-class", "arm7"] {
        for scheme in ["es", "spsa", "cmaes", "bo"] {
            let r = rows
                .iter()
                .find(|r| r["arm"] == arm && r["scheme"] == scheme)
                .unwrap_or_else(|| panic!("{arm} {scheme}"));
            assert_eq!(r["seeds"], 1);
            assert_eq!(r["budget"], 20);
            assert!(r["final_cost"].as_f64().unwrap() > 0.0);
            assert!(r["final_cost_rel"].as_f64().unwrap() <= 1.0 + 1e-9);
            for k in ["episodes_to_20pct", "episodes_to_5pct"] {
                assert!(r[k].is_null() || r[k].as_f64().unwrap() <= 20.0);
            }
            assert_eq!(r["curve"]["median"].as_array().unwrap().len(), 20);
        }
    }
}

#[test]
#[ignore = "slow tier: run by .ci/run"]
fn the_pypi_peer_checks_pass() {
    // Builds bench/.venv-tuners from PyPI on first use (network), then compares the tool's
    // CMA-ES with PyPI's cmaes and its Bayesian optimisation with gp_minimize and optuna's
    // TPE (4 dimensions, 3 seeds), and runs the peers' script on its self-test problem.
    let bin = env!("CARGO_BIN_EXE_cobot-track");
    let out = std::process::Command::new("python3")
        .arg(root("bench/tuner_check.py"))
        .args(["--quick", "--binary", bin])
        .output()
        .expect("python3 runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("all checks passed"), "{stdout}");
    let peers = std::process::Command::new(root("bench/.venv-tuners/bin/python"))
        .arg(root("bench/tuner_peers.py"))
        .args(["--selftest", "--quick", "--out"])
        .arg(std::env::temp_dir().join("cobot-track-peers-selftest.json"))
        .output()
        .expect("the venv's python runs");
    assert!(
        peers.status.success(),
        "{}",
        String::from_utf8_lossy(&peers.stderr)
    );
}

#[test]
fn the_gains_of_pd_and_computed_torque_are_learned_too() {
    // The tuned vector is any built-in feedback law's Kp, Kd: PDR's controller table
    // turned into a PD and a computed-torque one, learned by CMA-ES from the same start.
    let pdr_only = "s = [5.0, 5.0]\nkappa = 0.5\nbound = { d0 = 1.0, d1 = 0.5 }\n";
    for kind in ["pd", "computed_torque"] {
        let dir = tempfile::tempdir().unwrap();
        let text = cmaes_text("")
            .replace("iterations = 4 ", "iterations = 10 ")
            .replace("type = \"pdr\"", &format!("type = \"{kind}\""))
            .replace(pdr_only, "");
        assert!(
            !text.contains("kappa ="),
            "{kind}: the PDR-only keys are gone"
        );
        std::fs::write(dir.path().join("c.toml"), &text).unwrap();
        let r = run_in(dir.path(), &["learn", "c.toml", "--out", "res"]);
        assert_eq!(r.code, 0, "{kind}: {}", r.stderr);
        let csv = std::fs::read_to_string(dir.path().join("res/learning.csv")).unwrap();
        let costs: Vec<f64> = csv
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
            .collect();
        assert_eq!(costs.len(), 10, "{kind}");
        let best = costs.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(best < costs[0], "{kind}: {costs:?}");
    }
    // An external controller has no gains the tool can set.
    let ext = cmaes_text("").replace(
        "type = \"pdr\"",
        "type = \"external\"\ncommand = [\"true\"]",
    );
    let dir = tempfile::tempdir().unwrap();
    let ext = ext
        .replace(pdr_only, "")
        .replace("kp = [10.0, 10.0]\nkd = [5.0, 5.0]\n", "");
    std::fs::write(dir.path().join("c.toml"), ext).unwrap();
    let r = run_in(dir.path(), &["learn", "c.toml", "--out", "res"]);
    assert_clean_failure(&r, "gains are learned for a controller of type");
}

#[test]
fn an_edited_search_state_in_a_checkpoint_is_refused() {
    use cobot_track::tune::SearchState;
    for scheme in [LearnScheme::Cmaes, LearnScheme::Bo] {
        let (cfg, dir) = short(scheme, 20);
        let mut l = learner_from(&cfg, &dir);
        for _ in 0..8 {
            l.step().unwrap();
        }
        let cp = l.checkpoint();
        type Edit = fn(&mut SearchState);
        let edits: Vec<(&str, Edit)> = match scheme {
            LearnScheme::Cmaes => vec![
                ("a cost of -1", |s| {
                    if let SearchState::Cmaes(c) = s {
                        c.told.push(-1.0)
                    }
                }),
                ("outside the box", |s| {
                    if let SearchState::Cmaes(c) = s {
                        c.population[0][0] = 1.7
                    }
                }),
                ("not symmetric positive definite", |s| {
                    if let SearchState::Cmaes(c) = s {
                        c.cov[0] = -1.0
                    }
                }),
            ],
            _ => vec![("a cost of -1", |s| {
                if let SearchState::Bo(b) = s {
                    b.costs[1] = -1.0
                }
            })],
        };
        for (want, edit) in edits {
            let mut bad = cp.clone();
            edit(bad.state.search.as_mut().unwrap());
            let mut fresh = learner_from(&cfg, &dir);
            let e = fresh.restore(bad).unwrap_err().to_string();
            assert!(e.contains(want), "{scheme:?}: {e}");
        }
        learner_from(&cfg, &dir).restore(cp).unwrap();
    }
}

#[test]
fn the_budget_of_cmaes_and_bo_is_the_runs_iterations() {
    // `--iterations` is the budget the population and the initial design must fit.
    let dir = tempfile::tempdir().unwrap();
    let text = cmaes_text("[learning.cmaes]\npopulation = 19\n")
        .replace("iterations = 4 ", "iterations = 30 ");
    std::fs::write(dir.path().join("c.toml"), &text).unwrap();
    let r = run_in(
        dir.path(),
        &["learn", "c.toml", "--out", "a", "--iterations", "3"],
    );
    assert_clean_failure(&r, "larger than a budget of 3 iterations");
    let text = text
        .replace("population = 19", "population = 25")
        .replace("iterations = 30 ", "iterations = 20 ");
    std::fs::write(dir.path().join("c.toml"), &text).unwrap();
    let r = run_in(
        dir.path(),
        &["learn", "c.toml", "--out", "b", "--iterations", "30"],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let r = run_in(
        dir.path(),
        &[
            "study",
            "tuners",
            "--quick",
            "--schemes",
            "bo,bo",
            "--out",
            "t",
        ],
    );
    assert_clean_failure(&r, "--schemes: bo is named twice");
    assert!(!dir.path().join("t").exists());
}
