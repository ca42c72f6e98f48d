//! Typed errors of the library. The binary wraps them with `anyhow` context.

use std::path::PathBuf;

pub use crate::util::core_error::{CoreError, DivergenceReason};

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

    /// A typed failed check of the core (a vector's length, a value's sign, an inertia).
    #[error(transparent)]
    Core(#[from] CoreError),

    #[error("invalid model: {0}")]
    Model(String),

    #[error("invalid state: {0}")]
    State(String),

    #[error("invalid configuration: {0}")]
    Config(String),

    #[error("simulation diverged at t = {time:.4} s: {reason}")]
    Diverged { time: f64, reason: DivergenceReason },

    #[error("{0}")]
    Usage(String),

    /// A controller of the user's (a process, a Python callback) failed during a run.
    #[error("controller {name}: {message}")]
    Controller { name: String, message: String },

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

    /// A TOML error as one line: file, line, column, the table and key at fault, the
    /// message and the offending line's text (long values and lines clipped).
    pub(crate) fn from_toml(path: &std::path::Path, text: &str, e: &toml::de::Error) -> Self {
        Self::from_toml_with_key(path, text, e, None)
    }

    /// [`Self::from_toml`] with the table and key at fault when the caller found them
    /// (`controllers[1].kappa`): an error inside an internally tagged table points at the
    /// header of the table's array, not at the key.
    pub(crate) fn from_toml_with_key(
        path: &std::path::Path,
        text: &str,
        e: &toml::de::Error,
        found: Option<&str>,
    ) -> Self {
        let (line, column, snippet, at) = match e.span() {
            Some(span) => {
                let before = &text[..floor_char(text, span.start)];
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
                let (table, line_key) = toml_location(text, span.start);
                let at = match (table, line_key, found) {
                    (Some(t), Some(k), _) => Some(format!("{t}.{k}")),
                    (None, Some(k), _) => Some(k),
                    (_, None, Some(f)) => Some(f.to_string()),
                    (t, None, None) => t,
                };
                (line, column, code, at)
            }
            None => (0, 0, String::new(), None),
        };
        let mut message = clip(e.message().replace('\n', " ").trim(), 160);
        if let Some(at) = at {
            message = format!("{}: {message}", clip(&at, 60));
        }
        if !snippet.is_empty() {
            message = format!("{message} (at `{}`)", clip(&snippet, 60));
        }
        Error::Parse {
            path: path.to_path_buf(),
            line,
            column,
            message,
        }
    }
}

/// `text` cut to at most `max` characters, the cut marked with the full length, for echoing
/// user input in messages (a 400 KB source line is not repeated whole).
pub fn clip(text: &str, max: usize) -> String {
    let n = text.chars().count();
    if n <= max {
        return text.to_string();
    }
    let head: String = text.chars().take(max.saturating_sub(1)).collect();
    format!("{head}… ({n} characters)")
}

/// The largest char boundary of `text` at or below `i`.
fn floor_char(text: &str, i: usize) -> usize {
    let mut i = i.min(text.len());
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// The name of a table header line (`[a.b]` or `[[a.b]]`) and whether it is an array of
/// tables; `None` for any other line.
pub(crate) fn toml_header(line: &str) -> Option<(String, bool)> {
    let t = line.split('#').next().unwrap_or("").trim();
    let (inner, array) = if let Some(r) = t.strip_prefix("[[") {
        (r.strip_suffix("]]")?, true)
    } else {
        (t.strip_prefix('[')?.strip_suffix(']')?, false)
    };
    let ok = !inner.is_empty()
        && inner
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.\" ".contains(c));
    ok.then(|| (inner.replace([' ', '"'], ""), array))
}

/// Where byte `offset` of a TOML text lies: the table it is in (`controllers[1]`, counting
/// arrays of tables from 0 as in the messages of the tool's checks) and the key of its line
/// when the line is `key = value`.
pub(crate) fn toml_location(text: &str, offset: usize) -> (Option<String>, Option<String>) {
    let upto = &text[..floor_char(text, offset)];
    let line_start = upto.rfind('\n').map(|i| i + 1).unwrap_or(0);
    let line_end = text[line_start..]
        .find('\n')
        .map(|i| line_start + i)
        .unwrap_or(text.len());
    let mut counts: std::collections::BTreeMap<String, usize> = Default::default();
    let mut table = None;
    for l in text[..line_end].lines() {
        if let Some((name, array)) = toml_header(l) {
            if array {
                let n = counts.entry(name.clone()).or_insert(0);
                table = Some(format!("{name}[{n}]"));
                *n += 1;
            } else {
                table = Some(name);
            }
        }
    }
    let line = &text[line_start..line_end];
    let key = match line.split_once('=') {
        Some((k, _)) if toml_header(line).is_none() && !k.trim().is_empty() => {
            Some(k.trim().trim_matches('"').to_string())
        }
        _ => None,
    };
    (table, key)
}

impl Error {
    /// A plain message, for problems that are not about one file or key (a command's
    /// arguments, an interrupted or inconsistent run).
    pub fn msg(m: impl Into<String>) -> Self {
        Error::Usage(m.into())
    }
}

impl Error {
    /// A configuration error (an `Error::Config`, or an `Error::Core` reported as one) with
    /// its message rewritten by `f` (a key or a file put before it), as an `Error::Config`;
    /// any other error as it is.
    pub fn map_config(self, f: impl FnOnce(String) -> String) -> Self {
        match self {
            Error::Config(m) => Error::Config(f(m)),
            Error::Core(c) if c.layer() == crate::util::core_error::Layer::Config => {
                Error::Config(f(c.message()))
            }
            other => other,
        }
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
        return Err($crate::util::error::Error::Usage(format!($($t)*)))
    };
}
