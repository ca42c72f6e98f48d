//! Property-based fuzzing of the model loaders: mutated MJCF and URDF files must load or
//! fail with an error, never panic (nor abort the process). Every document that loads is
//! also used: the nominal dynamics at rest, MuJoCo's dynamics at rest, and a few steps of
//! the plant. In-process through the library API, with a fixed seed (the same documents on
//! every run).

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::common::mutate::{attribute_numbers, Mutator};
use crate::common::{fuzz_cases, root};
use cobot_track::dynamics::{Dynamics, SerialChain, UrdfModel};
use cobot_track::sim::{MujocoReference, Plant, PlantConfig};
use nalgebra::DVector;

static CASES: AtomicUsize = AtomicUsize::new(0);
static LOADED: AtomicUsize = AtomicUsize::new(0);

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

/// The edits of a model text: numbers inside attribute values, lines, bytes, attributes.
const MUTATOR: Mutator = Mutator {
    nasty: &NASTY,
    numbers_below: 400,
    lines_below: 200,
    bytes_below: 6000,
    bytes: &['<', '>', '"', '/', '=', ' ', '0', '-', '.', '\n', '&', '\0'],
    attributes: &ATTRIBUTES,
    numbers: attribute_numbers,
    final_newline: false,
};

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
    MUTATOR.for_each_mutant(&text, cases, |t| {
        exercise(dir.path(), name, t);
    });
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
