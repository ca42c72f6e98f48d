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

    #[error("{}:{line}:{column}: {message}", path.display())]
    Parse {
        path: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },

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

    /// A TOML error as one line: file, line, column, message and the offending line's text.
    pub fn from_toml(path: &std::path::Path, text: &str, e: &toml::de::Error) -> Self {
        let (line, column, snippet) = match e.span() {
            Some(span) => {
                let before = &text[..span.start.min(text.len())];
                let line = before.matches('\n').count() + 1;
                let start = before.rfind('\n').map(|i| i + 1).unwrap_or(0);
                let column = before[start..].chars().count() + 1;
                let end = text[start..]
                    .find('\n')
                    .map(|i| start + i)
                    .unwrap_or(text.len());
                let code = text[start..end]
                    .split('#')
                    .next()
                    .unwrap_or("")
                    .trim()
                    .to_string();
                (line, column, code)
            }
            None => (0, 0, String::new()),
        };
        let mut message = e.message().replace('\n', " ").trim().to_string();
        if !snippet.is_empty() {
            message = format!("{message} (at `{snippet}`)");
        }
        Error::Parse {
            path: path.to_path_buf(),
            line,
            column,
            message,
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
