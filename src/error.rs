//! Typed errors of the library. The binary wraps them with `anyhow` context.

use std::path::PathBuf;

/// Everything that can go wrong in the library, each variant naming the file, key or value
/// at fault so that a user can fix the input without reading code.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("cannot read {}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    #[error("malformed URDF {}: {message}", path.display())]
    Urdf { path: PathBuf, message: String },

    #[error("MuJoCo could not load {}: {message}", path.display())]
    MujocoLoad { path: PathBuf, message: String },

    #[error("invalid model: {0}")]
    Model(String),

    #[error("invalid state: {0}")]
    State(String),

    #[error("invalid configuration: {0}")]
    Config(String),

    #[error("simulation diverged at t = {time:.4} s: {reason}")]
    Diverged { time: f64, reason: String },

    #[error("cannot write {}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Result alias of the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

/// Checks that `values` are all finite; `what` names them in the message.
pub(crate) fn ensure_finite(what: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(Error::State(format!(
            "{what}[{i}] is {} (every entry must be a finite number)",
            values[i]
        ))),
        None => Ok(()),
    }
}

/// Checks that a state vector has the arm's number of joints.
pub(crate) fn ensure_len(what: &str, values: &[f64], n: usize) -> Result<()> {
    if values.len() != n {
        return Err(Error::State(format!(
            "{what} has {} entries but the arm has {n} joints",
            values.len()
        )));
    }
    Ok(())
}
