//! Property-based fuzzing of the scenario loader and validator: mutated valid scenarios and
//! random documents must load or fail with an error, never panic (nor abort the process).

use std::sync::atomic::{AtomicUsize, Ordering};

use crate::common::{fuzz_cases, root};
use cobot_track::learning::Learner;
use cobot_track::scenario::ScenarioConfig;
use proptest::prelude::*;

static CASES: AtomicUsize = AtomicUsize::new(0);
static BUILT: AtomicUsize = AtomicUsize::new(0);

fn sources() -> Vec<String> {
    [
        "paper_sine.toml",
        "paper_step.toml",
        "paper_learn.toml",
        "ci/ci_step.toml",
    ]
    .iter()
    .map(|f| std::fs::read_to_string(root("scenarios").join(f)).unwrap())
    .collect()
}

/// One edit of a scenario text.
#[derive(Debug, Clone)]
enum Mutation {
    /// Replace the n-th number with a nasty value.
    Number(usize, &'static str),
    /// Delete the n-th line.
    DeleteLine(usize),
    /// Duplicate the n-th line.
    DuplicateLine(usize),
    /// Replace the byte at a position with a character.
    Byte(usize, char),
    /// Rename the key of the n-th `key = value` line.
    Rename(usize, &'static str),
    /// Swap two lines.
    Swap(usize, usize),
}

const NASTY: [&str; 18] = [
    "nan",
    "inf",
    "-inf",
    "-1.0",
    "0.0",
    "0",
    "1e308",
    "-1e308",
    "1e-320",
    "1e-300",
    "99999999999",
    "\"x\"",
    "[]",
    "[1.0]",
    "[1.0, 2.0, 3.0]",
    "true",
    "{}",
    "1e9",
];
const KEYS: [&str; 8] = [
    "name", "kind", "type", "joint", "body", "model", "foo", "gains",
];

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (0usize..400, prop::sample::select(NASTY.to_vec()))
            .prop_map(|(i, v)| Mutation::Number(i, v)),
        (0usize..200).prop_map(Mutation::DeleteLine),
        (0usize..200).prop_map(Mutation::DuplicateLine),
        (
            0usize..8000,
            prop::sample::select(vec![
                '[', ']', '=', '"', '\n', '#', '0', '-', '.', '{', '\0'
            ])
        )
            .prop_map(|(i, c)| Mutation::Byte(i, c)),
        (0usize..200, prop::sample::select(KEYS.to_vec()))
            .prop_map(|(i, k)| Mutation::Rename(i, k)),
        (0usize..200, 0usize..200).prop_map(|(a, b)| Mutation::Swap(a, b)),
    ]
}

fn apply(text: &str, m: &Mutation) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let n = lines.len().max(1);
    match m {
        Mutation::Number(i, v) => {
            // Positions of numbers: tokens starting with a digit after '=' or '[' or ','.
            let mut count = 0;
            for l in lines.iter_mut() {
                if l.trim_start().starts_with('#') {
                    continue;
                }
                let mut out = String::new();
                let mut replaced = false;
                for (k, tok) in l.split(' ').enumerate() {
                    if k > 0 {
                        out.push(' ');
                    }
                    let t = tok.trim_matches(|c| c == ',' || c == '[' || c == ']');
                    if !replaced && !t.is_empty() && t.parse::<f64>().is_ok() {
                        if count == *i % 60 {
                            out.push_str(&tok.replace(t, v));
                            replaced = true;
                            count += 1;
                            continue;
                        }
                        count += 1;
                    }
                    out.push_str(tok);
                }
                *l = out;
            }
        }
        Mutation::DeleteLine(i) => {
            lines.remove(i % n);
        }
        Mutation::DuplicateLine(i) => {
            let l = lines[i % n].clone();
            lines.insert(i % n, l);
        }
        Mutation::Byte(i, c) => {
            let mut s = lines.join("\n");
            let mut pos = i % s.len().max(1);
            while !s.is_char_boundary(pos) {
                pos -= 1;
            }
            s.replace_range(
                pos..(pos + s[pos..].chars().next().map_or(0, char::len_utf8)),
                &c.to_string(),
            );
            return s;
        }
        Mutation::Rename(i, k) => {
            let kv: Vec<usize> = (0..lines.len())
                .filter(|&j| lines[j].contains(" = ") && !lines[j].starts_with('#'))
                .collect();
            if !kv.is_empty() {
                let j = kv[i % kv.len()];
                let rest = lines[j]
                    .split_once(" = ")
                    .map(|(_, r)| r.to_string())
                    .unwrap_or_default();
                lines[j] = format!("{k} = {rest}");
            }
        }
        Mutation::Swap(a, b) => lines.swap(a % n, b % n),
    }
    lines.join("\n")
}

/// Loads and builds as `run` and `learn` would; only errors may come out.
fn exercise(text: &str) {
    CASES.fetch_add(1, Ordering::Relaxed);
    let dir = root("scenarios");
    let parsed: Result<ScenarioConfig, _> = toml::from_str(text);
    let Ok(cfg) = parsed else { return };
    if let Ok(mut sc) = cfg.build(&dir) {
        BUILT.fetch_add(1, Ordering::Relaxed);
        // A few control steps of every controller: the run itself must not panic either.
        sc.options.duration = sc.options.duration.min(0.01);
        let _ = sc.run_all();
        if sc.config.learning.is_some() {
            if let Ok(mut l) = Learner::new(sc) {
                let _ = l.step();
            }
        }
    }
}

#[test]
fn scenario_loader_never_panics() {
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
    // A fixed seed: the same documents on every run, so a failure can be replayed.
    let rng = || TestRng::deterministic_rng(RngAlgorithm::ChaCha);
    let srcs = sources();
    let mut runner = TestRunner::new_with_rng(
        Config {
            cases: fuzz_cases(3000),
            failure_persistence: None,
            ..Config::default()
        },
        rng(),
    );
    let strategy = (0usize..srcs.len(), prop::collection::vec(mutation(), 1..4));
    runner
        .run(&strategy, |(src, muts)| {
            let mut text = srcs[src].clone();
            for m in &muts {
                text = apply(&text, m);
            }
            exercise(&text);
            Ok(())
        })
        .unwrap();
    let mutated = CASES.load(Ordering::Relaxed);
    let mut runner = TestRunner::new_with_rng(
        Config {
            cases: fuzz_cases(2000),
            failure_persistence: None,
            ..Config::default()
        },
        rng(),
    );
    runner
        .run(&"[a-z_\\[\\]=\" .0-9\\n{}#,-]{0,300}", |doc| {
            exercise(&doc);
            Ok(())
        })
        .unwrap();
    let total = CASES.load(Ordering::Relaxed);
    println!(
        "fuzz: {total} scenario documents ({mutated} mutated valid scenarios, {} random documents), {} built, 0 panics",
        total - mutated,
        BUILT.load(Ordering::Relaxed)
    );
}
