//! Property-based fuzzing of the model loaders: mutated MJCF and URDF files must load or
//! fail with an error, never panic (nor abort the process). Every document that loads is
//! also used: the nominal dynamics at rest, MuJoCo's dynamics at rest, and a few steps of
//! the plant. In-process through the library API, with a fixed seed (the same documents on
//! every run).
#![cfg(feature = "mujoco")]

mod common;

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use cobot_track::dynamics::{Dynamics, SerialChain, UrdfModel};
use cobot_track::sim::{MujocoReference, Plant, PlantConfig};
use common::{fuzz_cases, root};
use nalgebra::DVector;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

static CASES: AtomicUsize = AtomicUsize::new(0);
static LOADED: AtomicUsize = AtomicUsize::new(0);

/// One edit of a model text.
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
    /// Rename the n-th attribute.
    Attribute(usize, &'static str),
    /// Swap two lines.
    Swap(usize, usize),
    /// Cut the text at a position.
    Truncate(usize),
}

const NASTY: [&str; 16] = [
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e308",
    "-1e308",
    "1e-320",
    "99999999999",
    "1e9",
    "",
    "x",
    "0 0",
    "1 2 3 4 5 6 7",
    "-0",
    "1e-300",
];
const ATTRIBUTES: [&str; 10] = [
    "name",
    "type",
    "joint",
    "mass",
    "pos",
    "axis",
    "link",
    "xyz",
    "diaginertia",
    "bogus",
];

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (0usize..400, prop::sample::select(NASTY.to_vec()))
            .prop_map(|(i, v)| Mutation::Number(i, v)),
        (0usize..200).prop_map(Mutation::DeleteLine),
        (0usize..200).prop_map(Mutation::DuplicateLine),
        (
            0usize..6000,
            prop::sample::select(vec![
                '<', '>', '"', '/', '=', ' ', '0', '-', '.', '\n', '&', '\0'
            ])
        )
            .prop_map(|(i, c)| Mutation::Byte(i, c)),
        (0usize..200, prop::sample::select(ATTRIBUTES.to_vec()))
            .prop_map(|(i, a)| Mutation::Attribute(i, a)),
        (0usize..200, 0usize..200).prop_map(|(a, b)| Mutation::Swap(a, b)),
        (0usize..6000).prop_map(Mutation::Truncate),
    ]
}

/// The byte ranges of the numbers in `text` (inside attribute values).
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = (b[i].is_ascii_digit() || b[i] == b'-')
            && i > 0
            && (b[i - 1] == b'"' || b[i - 1] == b' ');
        if starts {
            let j = (i + 1..b.len())
                .find(|&j| !(b[j].is_ascii_digit() || b".eE-+".contains(&b[j])))
                .unwrap_or(b.len());
            out.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

fn char_floor(s: &str, mut i: usize) -> usize {
    i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn apply(text: &str, m: &Mutation) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    if lines.is_empty() {
        return text.to_string();
    }
    let n = lines.len();
    match m {
        Mutation::Number(i, v) => {
            let nums = numbers(text);
            if nums.is_empty() {
                return text.to_string();
            }
            let (a, b) = nums[i % nums.len()];
            return format!("{}{v}{}", &text[..a], &text[b..]);
        }
        Mutation::DeleteLine(i) => {
            lines.remove(i % n);
        }
        Mutation::DuplicateLine(i) => {
            let l = lines[i % n].clone();
            lines.insert(i % n, l);
        }
        Mutation::Byte(i, c) => {
            let mut s = text.to_string();
            let pos = char_floor(&s, i % s.len().max(1));
            let len = s[pos..].chars().next().map_or(0, char::len_utf8);
            s.replace_range(pos..pos + len, &c.to_string());
            return s;
        }
        Mutation::Attribute(i, a) => {
            let at: Vec<(usize, usize)> = lines
                .iter()
                .enumerate()
                .flat_map(|(k, l)| l.match_indices("=\"").map(move |(j, _)| (k, j)))
                .collect();
            if !at.is_empty() {
                let (k, j) = at[i % at.len()];
                let l = &lines[k];
                let start = l[..j].rfind(' ').map(|s| s + 1).unwrap_or(0);
                lines[k] = format!("{}{a}{}", &l[..start], &l[j..]);
            }
        }
        Mutation::Swap(a, b) => lines.swap(a % n, b % n),
        Mutation::Truncate(i) => {
            let cut = char_floor(text, i % text.len().max(1));
            return text[..cut].to_string();
        }
    }
    lines.join("\n")
}

/// Loads `text` as a model file `name` in `dir` the ways the tool does; only errors may
/// come out. Returns whether it loaded anywhere.
fn exercise(dir: &Path, name: &str, text: &str) -> bool {
    CASES.fetch_add(1, Ordering::Relaxed);
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    let mut loaded = false;
    if name.ends_with(".urdf") {
        if let Ok(chain) = UrdfModel::from_urdf_str(text, &path) {
            loaded = true;
            let sc = SerialChain::new(chain);
            let q = DVector::zeros(sc.dof());
            let _ = sc.mass_matrix(&q);
            let _ = sc.bias(&q, &q);
        }
    }
    if let Ok(m) = MujocoReference::load(&path) {
        loaded = true;
        let n = m.joints().len();
        let _ = m.dynamics(&vec![0.0; n], &vec![0.0; n]);
    }
    let cfg = PlantConfig {
        model: path.clone(),
        seed: 0,
        timestep: None,
        integrator: None,
        control_period: None,
        sampling: Default::default(),
        perturbation: Default::default(),
    };
    if let Ok(mut plant) = cfg.build(dir) {
        loaded = true;
        let n = plant.dof();
        let mut applied = vec![0.0; n];
        for _ in 0..5 {
            if plant.apply(&vec![0.1; n], &mut applied).is_err() {
                break;
            }
        }
    }
    if loaded {
        LOADED.fetch_add(1, Ordering::Relaxed);
    }
    loaded
}

fn fuzz(name: &str, source: &str, cases: u32) {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root(source)).unwrap();
    assert!(exercise(dir.path(), name, &text), "{source} must load");
    let mut runner = TestRunner::new_with_rng(
        Config {
            cases,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::deterministic_rng(RngAlgorithm::ChaCha),
    );
    runner
        .run(&prop::collection::vec(mutation(), 1..4), |muts| {
            let mut t = text.clone();
            for m in &muts {
                t = apply(&t, m);
            }
            exercise(dir.path(), name, &t);
            Ok(())
        })
        .unwrap();
}

#[test]
fn model_loaders_never_panic() {
    let t0 = std::time::Instant::now();
    fuzz("arm.xml", "models/two_link.xml", fuzz_cases(2000));
    fuzz("arm.urdf", "models/two_link.urdf", fuzz_cases(2000));
    println!(
        "fuzz models: {} documents, {} accepted, 0 panics ({:.1} s)",
        CASES.load(Ordering::Relaxed),
        LOADED.load(Ordering::Relaxed),
        t0.elapsed().as_secs_f64()
    );
}
