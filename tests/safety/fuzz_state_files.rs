//! Property-based fuzzing of the state files the tool reads back: learning checkpoints,
//! gains files, golden files, tolerance files and a sweep's samples.csv. Mutated valid
//! documents must be accepted or refused with an error, never panic; every document that is
//! accepted is then used the way the tool uses it (a checkpoint is restored and learning
//! goes on, a golden file and tolerances are compared, samples are summarised). In-process
//! through the library API, with a fixed seed (the same documents on every run).

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::common::mutate::{value_numbers, Mutator};
use crate::common::{fuzz_cases, root};
use cobot_track::config::learning::GainsFile;
use cobot_track::learning::{parse_checkpoint, Learner};
use cobot_track::scenario::ScenarioConfig;
use cobot_track::study::golden::{check_golden, compare, junit, table, Tolerances};
use cobot_track::sweep::{self, RowsSpec, SampleRow, Shard, SweepConfig};

static CASES: AtomicUsize = AtomicUsize::new(0);
static ACCEPTED: AtomicUsize = AtomicUsize::new(0);

const NASTY: [&str; 18] = [
    "nan",
    "NaN",
    "inf",
    "-inf",
    "-1.0",
    "0.0",
    "0",
    "-0",
    "1e308",
    "-1e308",
    "1e-320",
    "99999999999999999999",
    "4294967296",
    "\"x\"",
    "[]",
    "null",
    "true",
    "{}",
];

/// The edits of a state file: numbers of JSON, TOML or CSV, lines, bytes.
const MUTATOR: Mutator = Mutator {
    nasty: &NASTY,
    numbers_below: 4000,
    lines_below: 400,
    bytes_below: 40000,
    bytes: &['[', ']', '{', '}', '=', '"', ',', ':', '\n', '#', '-', '9'],
    attributes: &[],
    numbers: value_numbers,
    final_newline: true,
};

/// Runs `cases` mutated versions of `text` through `exercise` (which says whether the
/// document was accepted).
fn fuzz(text: &str, cases: u32, mut exercise: impl FnMut(&str) -> bool) {
    assert!(exercise(text), "the unmutated document must be accepted");
    MUTATOR.for_each_mutant(text, cases, |t| {
        CASES.fetch_add(1, Ordering::Relaxed);
        if exercise(t) {
            ACCEPTED.fetch_add(1, Ordering::Relaxed);
        }
    });
}

/// The paper's learning scenario with 0.3 s iterations.
fn learner() -> Learner {
    let (mut cfg, dir) = ScenarioConfig::load(&root("scenarios/paper_learn.toml")).unwrap();
    cfg.duration = 0.3;
    cfg.metrics.steady_state_window = None;
    Learner::new(cfg.build(&dir).unwrap()).unwrap()
}

fn checkpoints() {
    let mut l = learner();
    for _ in 0..6 {
        l.step().unwrap();
    }
    let text = serde_json::to_string_pretty(&l.checkpoint()).unwrap();
    let probe = learner();
    let path = Path::new("res.checkpoint.json");
    let mut resumed = 0;
    fuzz(&text, fuzz_cases(1000), |t| {
        let Ok(cp) = parse_checkpoint(path, t) else {
            return false;
        };
        if probe.check_checkpoint(&cp).is_err() {
            return false;
        }
        // A few of the accepted ones go all the way: restored, and learning goes on.
        if resumed < 20 {
            resumed += 1;
            let mut fresh = learner();
            if fresh.restore(cp).is_ok() && fresh.step().is_ok() {
                let g = fresh.gains_file();
                assert!(g.final_gains.to_flat().iter().all(|v| v.is_finite()));
            }
        }
        true
    });
}

fn gains_files() {
    let text = std::fs::read_to_string(root("scenarios/paper_gains.toml")).unwrap();
    let joints = ["joint1".to_string(), "joint2".to_string()];
    let path = Path::new("gains.toml");
    fuzz(&text, fuzz_cases(800), |t| {
        match GainsFile::parse(path, t, &joints) {
            Ok(g) => {
                let all = g.final_gains.to_flat().into_iter().chain(g.best.to_flat());
                for v in all.chain([g.first_cost, g.last_cost, g.best_cost]) {
                    assert!(v.is_finite() && v >= 0.0, "accepted {v}");
                }
                true
            }
            Err(_) => false,
        }
    });
}

fn golden_files() {
    let path = root("scenarios/ci/golden/ci_step.json");
    let text = std::fs::read_to_string(&path).unwrap();
    let now: serde_json::Value = serde_json::from_str(&text).unwrap();
    let tol = Tolerances::default();
    fuzz(&text, fuzz_cases(800), |t| {
        let Ok(doc) = serde_json::from_str::<serde_json::Value>(t) else {
            return false;
        };
        if check_golden(&path, &doc, "ci_step").is_err() {
            return false;
        }
        let rows = compare("ci_step", &doc, &now, &tol);
        let _ = (table(&rows), junit(&rows));
        // A value passes only when it is within its tolerance: never by NaN or a missing side.
        for r in rows.iter().filter(|r| r.passed) {
            match (r.golden, r.now) {
                (Some(a), Some(b)) => assert!((a - b).abs() <= r.allowed, "{r:?}"),
                (None, None) => {}
                _ => panic!("one-sided value passed: {r:?}"),
            }
        }
        true
    });
}

fn tolerance_files() {
    let text = toml::to_string(&Tolerances::default()).unwrap();
    let golden: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root("scenarios/ci/golden/ci_sine.json")).unwrap(),
    )
    .unwrap();
    let path = Path::new("tolerances.toml");
    fuzz(&text, fuzz_cases(600), |t| {
        match Tolerances::parse(path, t) {
            Ok(tol) => {
                let rows = compare("ci_sine", &golden, &golden, &tol);
                assert!(
                    rows.iter().all(|r| r.passed),
                    "a file equal to itself fails"
                );
                true
            }
            Err(_) => false,
        }
    });
}

fn sample_files() {
    let (cfg, _) = ScenarioConfig::load(&root("scenarios/paper_sweep.toml")).unwrap();
    let sw: SweepConfig = cfg.sweep.unwrap();
    let rows: Vec<SampleRow> = (0..6)
        .flat_map(|i| {
            let values = sw.draw(i);
            ["PD", "PDR"].map(|c| SampleRow {
                sample: i,
                controller: c.into(),
                values: values.clone(),
                diverged: i == 4,
                diverged_at_s: (i == 4).then_some(0.125),
                ss_max_abs_deg: vec![0.5 + i as f64, 0.25],
                rmse_deg: vec![1.0 / 3.0, 2.0],
                effort: 10.0,
            })
        })
        .collect();
    let text = sweep::to_csv(&sw, 2, &rows);
    let spec = RowsSpec {
        sweep: &sw,
        samples: 6,
        shard: Shard { index: 0, count: 1 },
        controllers: None,
        complete: true,
    };
    fuzz(&text, fuzz_cases(800), |t| {
        let Ok(rows) = sweep::from_csv_checked(t, &sw, 2) else {
            return false;
        };
        if sweep::check_rows(&rows, &spec).is_err() {
            return false;
        }
        let _ = sweep::summary(&rows);
        true
    });
}

#[test]
fn state_file_readers_never_panic() {
    let t0 = std::time::Instant::now();
    checkpoints();
    gains_files();
    golden_files();
    tolerance_files();
    sample_files();
    println!(
        "fuzz state files: {} documents, {} accepted, 0 panics ({:.1} s)",
        CASES.load(Ordering::Relaxed),
        ACCEPTED.load(Ordering::Relaxed),
        t0.elapsed().as_secs_f64()
    );
}
