//! Guards on everything the tool reads and writes, so that nothing of the user's is lost:
//!
//! - inputs are read only when they are regular files of bounded size ([`read_input`],
//!   [`check_input`]), so `/dev/zero`, a FIFO or a folder give one clear line instead of
//!   eating memory, blocking forever or confusing a parser;
//! - an output path is compared with every input after resolving symbolic links
//!   ([`check_output_vs_inputs`]): it may not be an input, hold one, or lie inside an input
//!   file; a new folder inside an input folder stays allowed;
//! - folders the tool writes carry a manifest ([`write_manifest`]), and `--force` may
//!   replace only an empty folder or one whose every entry the manifest lists
//!   ([`may_replace_dir`]);
//! - single files are written atomically, never over an existing file without `--force`,
//!   never over an input ([`write_file_atomic`]);
//! - staging paths are registered while they exist ([`StagingGuard`]), so a signal handler
//!   can remove them ([`cleanup_staging`]); staging left by dead processes is found by
//!   [`stale_staging`];
//! - counts the user gives are capped ([`cap_count`], [`cap_positive_f64`]);
//! - checkpoints are tied to the content of their inputs ([`fingerprint_files`]), not to
//!   their paths.
//!
//! This module builds on [`crate::util::output`]: its [`crate::util::output::Staging`] folder stays the
//! way results are put in place; the functions here supply the checks it lacks.

mod atomic;
mod fingerprint;
mod input;
mod limits;
mod marker;
mod output_dir;
mod staging;
#[cfg(test)]
mod tests;

use crate::util::opt::Opt;
use std::path::{Path, PathBuf};

pub(crate) use atomic::write_file_atomic;
pub(crate) use fingerprint::{fingerprint_files, unseal, Fnv64};
pub use fingerprint::{seal, INTEGRITY_KEY};
pub use input::resolve;
pub(crate) use input::{check_input, check_output_vs_inputs, read_input, read_input_text};
pub use limits::{
    cap_count, MAX_BODIES, MAX_FPS, MAX_FRAMES, MAX_GEOMS, MAX_IMAGE_SIDE, MAX_ITERATIONS,
    MAX_JOINTS, MAX_MODEL_BYTES, MAX_MODEL_TOTAL_BYTES, MAX_NAME_LEN, MAX_REPEAT, MAX_SAMPLES,
    MAX_SCENARIO_BYTES, MAX_SMALL_STATE_BYTES, MAX_STATE_BYTES, MAX_THREADS,
};
pub(crate) use limits::{cap_positive_f64, cap_threads};
#[cfg(test)]
pub(crate) use marker::stale_staging;
pub(crate) use marker::{
    create_staging_dir, read_staging_marker, remove_abandoned, staging_entries, staging_path_for,
    staging_state, touch_staging_marker, StagingState, STAGING_MARKER_NAME,
};
pub use output_dir::MANIFEST_NAME;
pub(crate) use output_dir::{may_replace_dir, write_manifest};
pub use staging::stopping;
#[cfg(test)]
pub(crate) use staging::{cleanup_staging, reset_stopping, test_lock};
pub(crate) use staging::{critical, exit_after_cleanup, StagingGuard};

/// How an output path meets an input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Relation {
    /// The output is the input.
    Same,
    /// The output is a folder that holds the input.
    Holds,
    /// The output would lie inside an input file.
    InsideFile,
}

/// What the guards refuse. Every message is one line that names the path and says why.
#[derive(Debug, thiserror::Error)]
pub enum GuardError {
    #[error("cannot read {what} {}", path.display())]
    Read {
        what: String,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    #[error("{what} {} is {kind}, not a regular file", path.display())]
    NotRegular {
        what: String,
        path: PathBuf,
        kind: &'static str,
    },

    #[error("{what} {} is larger than the {} limit{}", path.display(), human(*max),
        size.map(|s| format!(" ({s} bytes)")).unwrap_or_default())]
    TooLarge {
        what: String,
        path: PathBuf,
        /// The size when known (a device may grow without end).
        size: Option<u64>,
        max: u64,
    },

    #[error("{what} {} is not UTF-8 text", path.display())]
    NotText { what: String, path: PathBuf },

    #[error("{}", relation_message(out, input, *relation))]
    OutputHitsInput {
        out: PathBuf,
        input: PathBuf,
        relation: Relation,
    },

    #[error("{} exists (pass {} to replace it)", path.display(), Opt::Force)]
    Exists { path: PathBuf },

    #[error("{} exists and is not {expected}", path.display())]
    WrongKind {
        path: PathBuf,
        expected: &'static str,
    },

    #[error("output folder {} was not written by cobot-track: {reason}; remove it or choose another folder", path.display())]
    NotOurs { path: PathBuf, reason: String },

    #[error("output folder {} was written by cobot-track but holds work of yours: {reason}; it is not replaced, even with {}: move those files away or choose another folder", path.display(), Opt::Force)]
    UserEdits { path: PathBuf, reason: String },

    #[error("output folder {} was written by an older cobot-track whose manifest has no content hashes, so edits to its files cannot be ruled out: move it away or delete it yourself, then run again", path.display())]
    OldManifest { path: PathBuf },

    #[error("{flag} {value}: at most {max}")]
    Count {
        flag: String,
        value: String,
        max: String,
    },

    #[error("{flag} {value}: must be a finite number > 0 and at most {max}")]
    Rate { flag: String, value: f64, max: f64 },

    #[error("cannot write {}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl From<GuardError> for crate::util::error::Error {
    fn from(e: GuardError) -> Self {
        match e {
            GuardError::Read { path, source, .. } => crate::util::error::Error::Io { path, source },
            GuardError::Write { path, source } => crate::util::error::Error::Write { path, source },
            other => crate::util::error::Error::Usage(other.to_string()),
        }
    }
}

fn relation_message(out: &Path, input: &Path, r: Relation) -> String {
    match r {
        Relation::Same => format!(
            "output {} is the input {}; choose another output",
            out.display(),
            input.display()
        ),
        Relation::Holds => format!(
            "output {} holds the input {}; writing there would delete it",
            out.display(),
            input.display()
        ),
        Relation::InsideFile => format!(
            "output {} lies inside the input file {}",
            out.display(),
            input.display()
        ),
    }
}

/// A size in the unit that reads best.
fn human(bytes: u64) -> String {
    if bytes >= 1 << 30 && bytes.is_multiple_of(1 << 30) {
        format!("{} GiB", bytes >> 30)
    } else if bytes >= 1 << 20 && bytes.is_multiple_of(1 << 20) {
        format!("{} MiB", bytes >> 20)
    } else if bytes >= 1 << 10 && bytes.is_multiple_of(1 << 10) {
        format!("{} KiB", bytes >> 10)
    } else {
        format!("{bytes} bytes")
    }
}

pub use crate::util::error::clip;
