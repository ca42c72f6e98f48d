//! The library's errors as Python exceptions of the `cobot_track.Error` hierarchy (defined
//! in cobot_track/errors.py), each with the tool's message, as the command line prints it.

use cobot_track::util::core_error::Layer;
use cobot_track::util::opt::Opt;
use cobot_track::Error;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

/// The full message: the error and its causes, joined as the command line shows them.
pub fn message(e: &Error) -> String {
    let mut out = e.to_string();
    let mut src = std::error::Error::source(e);
    while let Some(s) = src {
        let m = s.to_string();
        if !out.contains(&m) {
            out.push_str(": ");
            out.push_str(&m);
        }
        src = s.source();
    }
    out
}

/// The innermost error of a chain of contexts.
fn innermost(e: &Error) -> &Error {
    match e {
        Error::Context { source, .. } => innermost(source),
        other => other,
    }
}

/// The name of the exception class a library error becomes.
fn class_of(e: &Error) -> &'static str {
    match innermost(e) {
        Error::Io { .. } | Error::Write { .. } => "IoError",
        Error::Urdf { .. } | Error::MujocoLoad { .. } | Error::Model(_) => "ModelError",
        Error::State(_) => "StateError",
        Error::Core(c) => match c.layer() {
            Layer::Model => "ModelError",
            Layer::State => "StateError",
            Layer::Config => "ConfigError",
        },
        Error::Controller { .. } => "ControllerError",
        Error::Diverged { .. } => "DivergedError",
        _ => "ConfigError",
    }
}

/// Raises `class` of cobot_track.errors with `msg`.
pub fn raise(py: Python<'_>, class: &str, msg: String) -> PyErr {
    let made = py
        .import("cobot_track.errors")
        .and_then(|m| m.getattr(class))
        .and_then(|c| c.call1(PyTuple::new(py, [msg.clone()])?));
    match made {
        Ok(v) => PyErr::from_value(v),
        Err(e) => e,
    }
}

/// A library error as a Python exception.
pub fn to_py(py: Python<'_>, e: Error) -> PyErr {
    raise(py, class_of(&e), for_python(message(&e)))
}

/// The library's hints name command-line flags; from Python, the arguments that do the same.
/// How the library's messages name an option from Python: `force=True`, the argument of
/// `save` and the other writers; the options only the command line has (a golden file's
/// `--update`, `--threads`) keep their flag, since that is where they are given.
pub fn spell_option(o: Opt) -> String {
    match o {
        Opt::Force => "force=True".into(),
        o => format!("--{}", o.name().replace('_', "-")),
    }
}

pub fn for_python(msg: String) -> String {
    msg.replace("pass --force", "pass force=True").replace(
        "(create it with --update)",
        "(e.g. a saved run folder's metrics.json, copied there)",
    )
}

/// `Result<T, Error>` to `PyResult<T>`.
pub trait IntoPy<T> {
    fn py(self, py: Python<'_>) -> PyResult<T>;
}

impl<T> IntoPy<T> for cobot_track::Result<T> {
    fn py(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| to_py(py, e))
    }
}
