//! `cobot_track._core`: the native module of the Python package `cobot_track`
//! (docs/python.md). It wraps the library's scenarios, nominal models, plants and
//! learning problem; Python controllers run inside the library's closed loop, so their
//! runs are those of `cobot-track run` to the bit.

mod controller;
mod errors;
mod model;
mod plant;
mod scenario;
mod tune;

use std::path::PathBuf;

use pyo3::prelude::*;

use scenario::{PyScenario, Source};

/// Loads a scenario file; relative paths in it resolve beside it, as on the command line.
#[pyfunction]
fn load(py: Python<'_>, path: PathBuf) -> PyResult<PyScenario> {
    PyScenario::open(py, Source::File(path))
}

/// Loads a scenario from TOML text; relative paths in it resolve against `base_dir`
/// (default: the current folder).
#[pyfunction]
#[pyo3(signature = (text, base_dir=None))]
fn loads(py: Python<'_>, text: String, base_dir: Option<PathBuf>) -> PyResult<PyScenario> {
    let dir = match base_dir {
        Some(d) => d,
        None => std::env::current_dir()
            .map_err(|e| errors::raise(py, "IoError", format!("the current folder: {e}")))?,
    };
    PyScenario::open(py, Source::Text { text, dir })
}

/// The version of MuJoCo the module is linked to (e.g. "3.17.0").
#[pyfunction]
fn mujoco_version() -> String {
    cobot_track::sim::mujoco_version()
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // The library's hints name options in the package's terms (`errors::spell_option`).
    cobot_track::util::opt::spell_options_with(errors::spell_option);
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(loads, m)?)?;
    m.add_function(wrap_pyfunction!(mujoco_version, m)?)?;
    scenario::register(m)?;
    m.add_class::<model::Model>()?;
    m.add_class::<plant::PyPlant>()?;
    m.add_class::<tune::TuningProblem>()?;
    m.add("PROTOCOL", cobot_track::control::external::PROTOCOL)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
