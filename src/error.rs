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

    #[error("{0}")]
    Usage(String),

    #[error("JSON or TOML: {0}")]
    Format(String),

    #[error("{what}")]
    Context {
        what: String,
        #[source]
        source: Box<Error>,
    },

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

impl Error {
    /// A plain message, for problems that are not about one file or key (a command's
    /// arguments, an interrupted or inconsistent run).
    pub fn msg(m: impl Into<String>) -> Self {
        Error::Usage(m.into())
    }
}

impl From<serde_json::Error> for Error {
    fn from(e: serde_json::Error) -> Self {
        Error::Format(e.to_string())
    }
}

impl From<toml::ser::Error> for Error {
    fn from(e: toml::ser::Error) -> Self {
        Error::Format(e.to_string())
    }
}

/// Adds what was being done to an error, like `anyhow::Context`, keeping it typed.
pub trait Context<T> {
    fn context(self, what: impl Into<String>) -> Result<T>;
    fn with_context<S: Into<String>>(self, what: impl FnOnce() -> S) -> Result<T>;
}

impl<T, E: Into<Error>> Context<T> for std::result::Result<T, E> {
    fn context(self, what: impl Into<String>) -> Result<T> {
        self.map_err(|e| Error::Context {
            what: what.into(),
            source: Box::new(e.into()),
        })
    }

    fn with_context<S: Into<String>>(self, what: impl FnOnce() -> S) -> Result<T> {
        self.map_err(|e| Error::Context {
            what: what().into(),
            source: Box::new(e.into()),
        })
    }
}

impl<T> Context<T> for Option<T> {
    fn context(self, what: impl Into<String>) -> Result<T> {
        self.ok_or_else(|| Error::Usage(what.into()))
    }

    fn with_context<S: Into<String>>(self, what: impl FnOnce() -> S) -> Result<T> {
        self.ok_or_else(|| Error::Usage(what().into()))
    }
}

/// Returns early with [`Error::Usage`] built from a format string.
#[macro_export]
macro_rules! bail {
    ($($t:tt)*) => {
        return Err($crate::error::Error::Usage(format!($($t)*)))
    };
}
