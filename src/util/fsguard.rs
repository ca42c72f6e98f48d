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

use std::io::{Read, Write};
use std::path::{Component, Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;

use serde::{Deserialize, Serialize};

/// Most bytes of a scenario file: 4 MiB. Hand-written TOML is a few KiB; a waypoint
/// reference of 50,000 points still fits.
pub const MAX_SCENARIO_BYTES: u64 = 4 << 20;
/// Most bytes of a model file (MJCF or URDF): 64 MiB, room for inline meshes.
pub const MAX_MODEL_BYTES: u64 = 64 << 20;
/// Most bytes of a model together with every file it makes MuJoCo open (includes, meshes,
/// textures, height fields, skins, sub-models): 256 MiB. A detailed arm's meshes are tens of
/// MiB; MuJoCo holds several times a mesh's bytes while compiling it.
pub const MAX_MODEL_TOTAL_BYTES: u64 = 256 << 20;
/// Most joints of a model (MJCF `<joint>`/`<freejoint>`, URDF `<joint>`, fixed ones
/// included): a humanoid with two hands has about 60.
pub const MAX_JOINTS: u64 = 256;
/// Most bodies of a model (MJCF `<body>`, URDF `<link>`; the world not counted).
pub const MAX_BODIES: u64 = 1024;
/// Most geoms of an MJCF model.
pub const MAX_GEOMS: u64 = 10_000;
/// Most bytes of a small state file the tool reads back (gains.toml, tolerances.toml, a
/// golden file, shard.json, sweep.toml, an output manifest): 16 MiB.
pub const MAX_SMALL_STATE_BYTES: u64 = 16 << 20;
/// Most bytes of a large state file (a learning or sweep checkpoint, a shard's
/// samples.csv): 1 GiB.
pub const MAX_STATE_BYTES: u64 = 1 << 30;

/// Most worker threads (`sweep --threads`).
pub const MAX_THREADS: u64 = 1024;
/// Most learning iterations (`learn --iterations`, `learning.iterations`).
pub const MAX_ITERATIONS: u64 = 1_000_000;
/// Most frames per second of simulated time (`render --fps`).
pub const MAX_FPS: f64 = 1000.0;
/// Most pixels on a side of a rendered frame (`render --width`, `--height`).
pub const MAX_IMAGE_SIDE: u64 = 8192;
/// Most repetitions of a timing (`bench --repeat`).
pub const MAX_REPEAT: u64 = 1000;
/// Most frames of one render (`render`: duration x fps).
pub const MAX_FRAMES: u64 = 100_000;
/// Most samples of a sweep (`sweep --samples`, over all shards).
pub const MAX_SAMPLES: u64 = 1_000_000_000;
/// Longest controller name [bytes]: it names the file `NAME.csv` of a run's output.
pub const MAX_NAME_LEN: usize = MAX_NAME_BYTES - ".csv".len();

/// Name of the manifest written into every output folder.
pub const MANIFEST_NAME: &str = ".cobot-track-output";
/// The `tool` field of a manifest.
pub const TOOL_NAME: &str = "cobot-track";
/// Longest file name most file systems take [bytes].
const MAX_NAME_BYTES: usize = 255;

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

    #[error("{} exists (pass --force to replace it)", path.display())]
    Exists { path: PathBuf },

    #[error("{} exists and is not {expected}", path.display())]
    WrongKind {
        path: PathBuf,
        expected: &'static str,
    },

    #[error("output folder {} was not written by cobot-track: {reason}; remove it or choose another folder", path.display())]
    NotOurs { path: PathBuf, reason: String },

    #[error("output folder {} was written by cobot-track but holds work of yours: {reason}; it is not replaced, even with --force: move those files away or choose another folder", path.display())]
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

/// A number for a message: the one helper, [`crate::util::validate::show`], under the name
/// this module's callers know.
pub use crate::util::validate::show as short_number;

fn kind_of(ft: &std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if ft.is_dir() {
        "a folder"
    } else if ft.is_fifo() {
        "a FIFO (named pipe)"
    } else if ft.is_socket() {
        "a socket"
    } else if ft.is_char_device() || ft.is_block_device() {
        "a device"
    } else if ft.is_symlink() {
        "a symbolic link"
    } else {
        "not a regular file"
    }
}

/// Checks, without opening it, that `path` (after resolving symbolic links) is a regular
/// file of at most `max_bytes`; returns its size. For files another library opens itself
/// (MuJoCo's model loader).
pub fn check_input(path: &Path, what: &str, max_bytes: u64) -> Result<u64, GuardError> {
    let md = std::fs::metadata(path).map_err(|e| GuardError::Read {
        what: what.to_string(),
        path: path.to_path_buf(),
        source: e,
    })?;
    if !md.is_file() {
        return Err(GuardError::NotRegular {
            what: what.to_string(),
            path: path.to_path_buf(),
            kind: kind_of(&md.file_type()),
        });
    }
    if md.len() > max_bytes {
        return Err(GuardError::TooLarge {
            what: what.to_string(),
            path: path.to_path_buf(),
            size: Some(md.len()),
            max: max_bytes,
        });
    }
    Ok(md.len())
}

/// Reads an input file: refuses anything but a regular file (checked after resolving
/// symbolic links, before opening, so a FIFO never blocks) and anything larger than
/// `max_bytes` (checked on the metadata, and again while reading at most `max_bytes + 1`
/// bytes, so a file that grows cannot take memory). `what` names the file in messages
/// ("scenario", "model", ...).
pub fn read_input(path: &Path, what: &str, max_bytes: u64) -> Result<Vec<u8>, GuardError> {
    let size = check_input(path, what, max_bytes)?;
    let read_err = |e| GuardError::Read {
        what: what.to_string(),
        path: path.to_path_buf(),
        source: e,
    };
    let file = std::fs::File::open(path).map_err(read_err)?;
    // The path may have been swapped between the check and the open.
    let md = file.metadata().map_err(read_err)?;
    if !md.is_file() {
        return Err(GuardError::NotRegular {
            what: what.to_string(),
            path: path.to_path_buf(),
            kind: kind_of(&md.file_type()),
        });
    }
    let mut buf = Vec::with_capacity(size.min(max_bytes) as usize);
    file.take(max_bytes.saturating_add(1))
        .read_to_end(&mut buf)
        .map_err(read_err)?;
    if buf.len() as u64 > max_bytes {
        return Err(GuardError::TooLarge {
            what: what.to_string(),
            path: path.to_path_buf(),
            size: None,
            max: max_bytes,
        });
    }
    Ok(buf)
}

/// [`read_input`] for text files.
pub fn read_input_text(path: &Path, what: &str, max_bytes: u64) -> Result<String, GuardError> {
    String::from_utf8(read_input(path, what, max_bytes)?).map_err(|_| GuardError::NotText {
        what: what.to_string(),
        path: path.to_path_buf(),
    })
}

/// Where `path` really is: absolute, every existing component resolved (symbolic links,
/// `.` and `..`); the components that do not exist yet are appended as written (`..`
/// among them removes the previous one).
pub fn resolve(path: &Path) -> std::io::Result<PathBuf> {
    let abs = std::path::absolute(path)?;
    let mut cur = PathBuf::new();
    let mut exists = true;
    for c in abs.components() {
        match c {
            Component::Prefix(_) | Component::RootDir => cur.push(c.as_os_str()),
            Component::CurDir => {}
            Component::ParentDir => {
                cur.pop();
                exists = cur.exists();
            }
            Component::Normal(n) => {
                cur.push(n);
                if exists {
                    match std::fs::canonicalize(&cur) {
                        Ok(real) => cur = real,
                        Err(_) => exists = false,
                    }
                }
            }
        }
    }
    Ok(cur)
}

/// How `out` meets `input` (both resolved); `None` when they are apart, or when `out` is a
/// new entry inside the input folder.
fn relation(out: &Path, input: &Path, input_is_dir: bool) -> Option<Relation> {
    if out == input {
        Some(Relation::Same)
    } else if input.starts_with(out) {
        Some(Relation::Holds)
    } else if !input_is_dir && out.starts_with(input) {
        Some(Relation::InsideFile)
    } else {
        None
    }
}

/// Refuses an output path that is an input, holds one (file or folder), or lies inside an
/// input file, after resolving symbolic links on both sides; an output inside an input
/// folder is allowed. Give the working directory among `inputs` to refuse `.` and its
/// parents. The message names both paths as the user gave them.
pub fn check_output_vs_inputs(out: &Path, inputs: &[&Path]) -> Result<(), GuardError> {
    let write_err = |e| GuardError::Write {
        path: out.to_path_buf(),
        source: e,
    };
    let o = resolve(out).map_err(write_err)?;
    for input in inputs {
        let i = resolve(input).map_err(|e| GuardError::Read {
            what: "input".into(),
            path: input.to_path_buf(),
            source: e,
        })?;
        // An input that does not exist (yet) cannot be damaged.
        let Ok(md) = std::fs::metadata(&i) else {
            continue;
        };
        if let Some(relation) = relation(&o, &i, md.is_dir()) {
            return Err(GuardError::OutputHitsInput {
                out: out.to_path_buf(),
                input: input.to_path_buf(),
                relation,
            });
        }
    }
    Ok(())
}

/// What the manifest of an output folder records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Always [`TOOL_NAME`].
    pub tool: String,
    /// The version of the tool that wrote the folder.
    pub version: String,
    /// The command that wrote it (`run`, `learn`, ...).
    pub command: String,
    /// Every entry the tool wrote, relative to the folder, `/`-separated, sorted; the
    /// manifest itself is not listed.
    pub entries: Vec<String>,
    /// The content hash of every file among `entries` ([`content_hash`]), by entry; folders
    /// have none. Absent in manifests of older versions, whose folders `--force` refuses
    /// to replace (an edit to their files could not be seen).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hashes: Option<std::collections::BTreeMap<String, String>>,
}

/// The content hash a manifest records for a file: `fnv1a64:` and 16 hexadecimal digits of
/// 64-bit FNV-1a over the file's length and bytes. It detects edits, not a forger: it is
/// not a cryptographic hash. A symbolic link or anything but a regular file is an error.
pub fn content_hash(path: &Path) -> std::io::Result<String> {
    let md = std::fs::symlink_metadata(path)?;
    if !md.file_type().is_file() {
        return Err(std::io::Error::other("not a regular file"));
    }
    let mut f = std::fs::File::open(path)?;
    let mut h = Fnv64::new();
    h.write(&md.len().to_le_bytes());
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        h.write(&buf[..n]);
    }
    Ok(format!("fnv1a64:{}", h.hex()))
}

fn list_entries(dir: &Path) -> std::io::Result<Vec<String>> {
    fn walk(base: &Path, dir: &Path, out: &mut Vec<String>) -> std::io::Result<()> {
        for e in std::fs::read_dir(dir)? {
            let e = e?;
            let p = e.path();
            let rel = p.strip_prefix(base).unwrap_or(&p);
            let rel = rel
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect::<Vec<_>>()
                .join("/");
            if rel == MANIFEST_NAME {
                continue;
            }
            let is_dir = e.file_type()?.is_dir();
            out.push(rel);
            if is_dir {
                walk(base, &p, out)?;
            }
        }
        Ok(())
    }
    let mut v = Vec::new();
    walk(dir, dir, &mut v)?;
    v.sort();
    Ok(v)
}

/// Writes the manifest into `dir`, listing everything in it now: call it on the complete
/// staging folder, just before it is moved into place.
pub fn write_manifest(dir: &Path, command: &str) -> Result<(), GuardError> {
    let entries = list_entries(dir).map_err(|e| GuardError::Read {
        what: "output folder".into(),
        path: dir.to_path_buf(),
        source: e,
    })?;
    let mut hashes = std::collections::BTreeMap::new();
    for e in &entries {
        let p = dir.join(e);
        if std::fs::symlink_metadata(&p).is_ok_and(|m| !m.is_dir()) {
            let h = content_hash(&p).map_err(|e| GuardError::Read {
                what: "output file".into(),
                path: p.clone(),
                source: e,
            })?;
            hashes.insert(e.clone(), h);
        }
    }
    let m = Manifest {
        tool: TOOL_NAME.into(),
        version: env!("CARGO_PKG_VERSION").into(),
        command: command.into(),
        entries,
        hashes: Some(hashes),
    };
    let text = serde_json::to_string_pretty(&m).expect("a manifest serialises") + "\n";
    let p = dir.join(MANIFEST_NAME);
    std::fs::write(&p, text).map_err(|e| GuardError::Write { path: p, source: e })
}

/// The manifest of `dir`, `None` when it has none.
pub fn read_manifest(dir: &Path) -> Result<Option<Manifest>, GuardError> {
    let p = dir.join(MANIFEST_NAME);
    match std::fs::symlink_metadata(&p) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => {
            return Err(GuardError::Read {
                what: "manifest".into(),
                path: p,
                source: e,
            })
        }
        Ok(md) if !md.is_file() => {
            return Err(GuardError::NotRegular {
                what: "manifest".into(),
                path: p,
                kind: kind_of(&md.file_type()),
            })
        }
        Ok(_) => {}
    }
    let text = read_input_text(&p, "manifest", MAX_SMALL_STATE_BYTES)?;
    let m: Manifest = serde_json::from_str(&text).map_err(|e| GuardError::NotOurs {
        path: dir.to_path_buf(),
        reason: format!("its {MANIFEST_NAME} is not a manifest ({e})"),
    })?;
    if m.tool != TOOL_NAME {
        return Err(GuardError::NotOurs {
            path: dir.to_path_buf(),
            reason: format!("its {MANIFEST_NAME} names the tool '{}'", clip(&m.tool, 40)),
        });
    }
    Ok(Some(m))
}

fn were(n: usize) -> &'static str {
    if n == 1 {
        "was"
    } else {
        "were"
    }
}

fn first_few(v: &[String]) -> String {
    let mut s = v
        .iter()
        .take(3)
        .map(|e| clip(e, 60))
        .collect::<Vec<_>>()
        .join(", ");
    if v.len() > 3 {
        s.push_str(&format!(" and {} more", v.len() - 3));
    }
    s
}

/// Whether `--force` may replace `dir`: `Ok(false)` when there is nothing there, `Ok(true)`
/// for an empty folder or one the tool wrote (its manifest lists every entry), and an
/// error saying why for anything else: a file, a folder without a manifest, or a folder the
/// user has added files to.
pub fn may_replace_dir(dir: &Path) -> Result<bool, GuardError> {
    let md = match std::fs::symlink_metadata(dir) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(false),
        Err(e) => {
            return Err(GuardError::Read {
                what: "output folder".into(),
                path: dir.to_path_buf(),
                source: e,
            })
        }
        Ok(md) => md,
    };
    if !md.is_dir() {
        return Err(GuardError::WrongKind {
            path: dir.to_path_buf(),
            expected: "a folder",
        });
    }
    let entries = list_entries(dir).map_err(|e| GuardError::Read {
        what: "output folder".into(),
        path: dir.to_path_buf(),
        source: e,
    })?;
    let manifest = read_manifest(dir)?;
    let Some(m) = manifest else {
        if entries.is_empty() {
            return Ok(true);
        }
        return Err(GuardError::NotOurs {
            path: dir.to_path_buf(),
            reason: format!(
                "it holds {} and no {MANIFEST_NAME} manifest",
                first_few(&entries)
            ),
        });
    };
    let (foreign, listed): (Vec<String>, Vec<String>) = entries
        .into_iter()
        .partition(|e| m.entries.binary_search(e).is_err());
    if !foreign.is_empty() {
        return Err(GuardError::UserEdits {
            path: dir.to_path_buf(),
            reason: format!(
                "{} {} added after it wrote the folder",
                first_few(&foreign),
                were(foreign.len())
            ),
        });
    }
    let Some(hashes) = &m.hashes else {
        return Err(GuardError::OldManifest {
            path: dir.to_path_buf(),
        });
    };
    let edited: Vec<String> = listed
        .into_iter()
        .filter(|e| {
            let p = dir.join(e);
            match hashes.get(e) {
                Some(h) => content_hash(&p).ok().as_ref() != Some(h),
                None => !std::fs::symlink_metadata(&p).is_ok_and(|m| m.file_type().is_dir()),
            }
        })
        .collect();
    if !edited.is_empty() {
        return Err(GuardError::UserEdits {
            path: dir.to_path_buf(),
            reason: format!(
                "{} {} changed after it wrote the folder",
                first_few(&edited),
                were(edited.len())
            ),
        });
    }
    Ok(true)
}

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes a file atomically: a temporary file in the same folder, renamed into place.
/// Refuses an existing file unless `force`, a folder always, and any path that is, holds or
/// lies inside one of `inputs` (compared after resolving symbolic links) even with `force`.
/// The temporary file has a short name of its own (a long target name still works) and is
/// removed when anything fails.
pub fn write_file_atomic(
    path: &Path,
    bytes: &[u8],
    force: bool,
    inputs: &[&Path],
) -> Result<(), GuardError> {
    check_output_vs_inputs(path, inputs)?;
    match std::fs::symlink_metadata(path) {
        Ok(md) if md.is_dir() => {
            return Err(GuardError::WrongKind {
                path: path.to_path_buf(),
                expected: "a file",
            })
        }
        Ok(_) if !force => {
            return Err(GuardError::Exists {
                path: path.to_path_buf(),
            })
        }
        _ => {}
    }
    let write_err = |p: &Path, e| GuardError::Write {
        path: p.to_path_buf(),
        source: e,
    };
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    // A marked staging folder of its own holds the temporary file, so that a later run can
    // prove it abandoned before removing it.
    let tmp_dir = parent.join(format!(
        ".cobot-track-{}-{}.tmp",
        std::process::id(),
        TEMP_COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let tmp = tmp_dir.join("data");
    let created = critical(|| {
        if stopping() {
            return Err(GuardError::Write {
                path: path.to_path_buf(),
                source: std::io::Error::other("interrupted"),
            });
        }
        create_staging_dir(&tmp_dir).map_err(|e| write_err(path, e))?;
        let guard = StagingGuard::register(&tmp_dir);
        let f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(|e| write_err(path, e))?;
        Ok((f, guard))
    });
    let (mut f, guard) = match created {
        Ok(v) => v,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp_dir);
            return Err(e);
        }
    };
    let res = (|| {
        f.write_all(bytes).map_err(|e| write_err(path, e))?;
        f.sync_all().map_err(|e| write_err(path, e))?;
        drop(f);
        touch_staging_marker(&tmp_dir);
        if force {
            return std::fs::rename(&tmp, path).map_err(|e| write_err(path, e));
        }
        // Without --force, a file that appeared meanwhile is not replaced either: a hard
        // link fails on an existing name. File systems without hard links fall back to a
        // check and a rename.
        match std::fs::hard_link(&tmp, path) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(GuardError::Exists {
                path: path.to_path_buf(),
            }),
            Err(_) if std::fs::symlink_metadata(path).is_ok() => Err(GuardError::Exists {
                path: path.to_path_buf(),
            }),
            Err(_) => std::fs::rename(&tmp, path).map_err(|e| write_err(path, e)),
        }
    })();
    if res.is_ok() {
        // The new name is in place: make the rename itself durable.
        if let Ok(d) = std::fs::File::open(&parent) {
            let _ = d.sync_all();
        }
    }
    let _ = std::fs::remove_dir_all(&tmp_dir);
    drop(guard);
    res
}

/// Staging paths that exist now, for [`cleanup_staging`].
static STAGING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
/// Raised by [`cleanup_staging`]: writers should stop creating files.
static STOPPING: AtomicBool = AtomicBool::new(false);

fn registry() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    STAGING.lock().unwrap_or_else(|e| e.into_inner())
}

/// Registers a staging path (a folder or a temporary file) for as long as the guard lives.
/// The guard does not delete anything: its owner removes or commits the path, then drops
/// the guard. A path already renamed into place is gone from its staging name, so a
/// cleanup that runs in between removes nothing.
#[derive(Debug)]
pub struct StagingGuard {
    path: PathBuf,
}

impl StagingGuard {
    pub fn register(path: &Path) -> Self {
        let path = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
        registry().push(path.clone());
        StagingGuard { path }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for StagingGuard {
    fn drop(&mut self) {
        let mut r = registry();
        if let Some(i) = r.iter().rposition(|p| p == &self.path) {
            r.remove(i);
        }
    }
}

/// The staging paths registered now.
pub fn registered_staging() -> Vec<PathBuf> {
    registry().clone()
}

/// Held while an output is moved into place, so that a signal handler's cleanup never runs
/// between moving old results aside and moving the new ones in.
static CRITICAL: Mutex<()> = Mutex::new(());

/// Runs `f` with cleanups held off (they wait for it to end). For the few file-system
/// steps that must not be cut in two: committing an output, creating a staging path (check
/// [`stopping`] inside, so that nothing is created after a cleanup).
pub fn critical<T>(f: impl FnOnce() -> T) -> T {
    let _held = CRITICAL.lock().unwrap_or_else(|e| e.into_inner());
    f()
}

fn remove_path(p: &Path) -> bool {
    // A writer may add a file between listing a folder and removing it: try again.
    for _ in 0..50 {
        let gone = match std::fs::symlink_metadata(p) {
            Ok(md) if md.is_dir() => std::fs::remove_dir_all(p).is_ok(),
            Ok(_) => std::fs::remove_file(p).is_ok(),
            Err(_) => return false,
        };
        if gone {
            return true;
        }
    }
    false
}

/// Removes every registered staging path (for the SIGINT/SIGTERM handler, before it exits)
/// and raises [`stopping`]. Returns how many paths were removed. Waits for a
/// [`critical`] section to end first.
pub fn cleanup_staging() -> usize {
    let _held = CRITICAL.lock().unwrap_or_else(|e| e.into_inner());
    cleanup_locked()
}

fn cleanup_locked() -> usize {
    STOPPING.store(true, Ordering::SeqCst);
    let paths = registry().clone();
    paths.iter().filter(|p| remove_path(p)).count()
}

/// Unit tests that create staging, or run a cleanup, take this lock: a cleanup removes every
/// registered path of the process and raises [`stopping`] (the test lowers it again).
#[cfg(test)]
pub(crate) fn test_lock() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// Lowers [`stopping`] again after a test's cleanup.
#[cfg(test)]
pub(crate) fn reset_stopping() {
    STOPPING.store(false, Ordering::SeqCst);
}

/// Whether a cleanup has run: a long loop that writes into staging should stop.
pub fn stopping() -> bool {
    STOPPING.load(Ordering::SeqCst)
}

extern "C" {
    /// POSIX `_exit`: ends the process at once, without running `atexit` handlers or
    /// library destructors that other threads (a simulation, a renderer) may still use.
    fn _exit(code: std::os::raw::c_int) -> !;
}

/// Removes the registered staging, then ends the process with `code` (130 after SIGINT).
/// Cleanups wait for a running [`critical`] section, and the lock is kept until the end, so
/// no output is half moved into place.
pub fn exit_after_cleanup(code: i32) -> ! {
    let _held = CRITICAL.lock().unwrap_or_else(|e| e.into_inner());
    cleanup_locked();
    let _ = std::io::stdout().flush();
    let _ = std::io::stderr().flush();
    // SAFETY: `_exit` takes no pointers and never returns; the process ends here.
    unsafe { _exit(code) }
}

/// The staging path of output `target`: `.NAME.partial-PID` beside it, NAME cut so that the
/// whole name fits in 255 bytes (a long valid target name still works).
pub fn staging_path_for(target: &Path) -> PathBuf {
    let name = target
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let suffix = format!(".partial-{}", std::process::id());
    // Room for the leading dot and for `.old`, the name of the results a forced replacement
    // moves aside.
    let room = MAX_NAME_BYTES - 1 - suffix.len() - ".old".len();
    let mut cut = name.len().min(room);
    while !name.is_char_boundary(cut) {
        cut -= 1;
    }
    target.with_file_name(format!(".{}{suffix}", &name[..cut]))
}

/// The process id a staging name carries (`….partial-PID`, `….partial-PID.old`,
/// `.cobot-track-PID-N.tmp`).
pub fn staging_pid(name: &str) -> Option<u32> {
    if let Some(i) = name.rfind(".partial-") {
        let rest = &name[i + ".partial-".len()..];
        let rest = rest.strip_suffix(".old").unwrap_or(rest);
        return rest.parse().ok();
    }
    let rest = name.strip_prefix(".cobot-track-")?.strip_suffix(".tmp")?;
    rest.split_once('-')?.0.parse().ok()
}

/// Whether process `pid` is alive; `true` when it cannot be told (no /proc), so that
/// nothing is removed on a guess.
pub fn pid_alive(pid: u32) -> bool {
    if !Path::new("/proc/self").exists() {
        return true;
    }
    pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists()
}

/// Every staging-named entry of `dir` (see [`staging_pid`]) with its state, sorted by
/// name. Entries of other names are never looked at.
pub fn staging_entries(dir: &Path) -> Vec<(PathBuf, StagingState)> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut v: Vec<(PathBuf, StagingState)> = rd
        .flatten()
        .filter(|e| staging_pid(&e.file_name().to_string_lossy()).is_some())
        .map(|e| {
            let p = e.path();
            let st = staging_state(&p);
            (p, st)
        })
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

/// Staging entries in `dir` whose marker proves them abandoned ([`staging_state`]), to
/// remove before writing a new output there. A folder without a valid marker is never
/// among them, whatever its name.
pub fn stale_staging(dir: &Path) -> Vec<PathBuf> {
    staging_entries(dir)
        .into_iter()
        .filter(|(_, st)| matches!(st, StagingState::Abandoned(_)))
        .map(|(p, _)| p)
        .collect()
}

/// Removes [`stale_staging`] of `dir` (each checked again just before); returns what was
/// removed.
pub fn remove_stale_staging(dir: &Path) -> Vec<PathBuf> {
    stale_staging(dir)
        .into_iter()
        .filter(|p| remove_abandoned(p))
        .collect()
}

/// Removes the staging folder `p` if its marker still proves it abandoned.
pub fn remove_abandoned(p: &Path) -> bool {
    matches!(staging_state(p), StagingState::Abandoned(_)) && std::fs::remove_dir_all(p).is_ok()
}

/// Name of the marker file the tool writes into every staging folder it creates.
pub const STAGING_MARKER_NAME: &str = ".cobot-track-staging";
/// The `format` field of a staging marker.
pub const STAGING_MARKER_FORMAT: &str = "cobot-track-staging/1";
/// Most bytes of a staging marker the tool reads back.
const MAX_MARKER_BYTES: u64 = 4096;

/// What the marker of a staging folder records: who created it, so that a later run can
/// prove the folder abandoned (its process is gone) before removing it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StagingMarker {
    /// Always [`STAGING_MARKER_FORMAT`].
    pub format: String,
    /// A random id of the run (one per process), 16 hexadecimal digits.
    pub run_id: String,
    /// The host name (`/proc/sys/kernel/hostname`).
    pub host: String,
    /// The boot id (`/proc/sys/kernel/random/boot_id`): tells apart hosts of one name and
    /// boots of one host.
    pub boot_id: String,
    /// The pid namespace (`/proc/self/ns/pid`, e.g. `pid:[4026531836]`).
    pub pid_ns: String,
    /// The process id in that namespace.
    pub pid: u32,
    /// When the process started, in clock ticks since boot (`/proc/PID/stat`, field 22):
    /// a later process that reuses the pid has another one.
    pub proc_start: u64,
    /// When the folder was created [s since 1970].
    pub created_unix_s: u64,
}

fn read_small(p: &str) -> Option<String> {
    let s = std::fs::read_to_string(p).ok()?;
    let s = s.trim().to_string();
    (!s.is_empty()).then_some(s)
}

/// Field 22 (starttime) of `/proc/PID/stat`, read after the command name, which may hold
/// spaces and parentheses.
fn proc_start_time(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = &stat[stat.rfind(')')? + 1..];
    // After ")" come field 3 (state) onwards: starttime is the 20th of them.
    rest.split_whitespace().nth(19)?.parse().ok()
}

/// Who this process is, as a marker records it; `None` when it cannot be told (no /proc):
/// then no staging is ever judged abandoned.
fn this_process() -> Option<&'static StagingMarker> {
    static ME: std::sync::OnceLock<Option<StagingMarker>> = std::sync::OnceLock::new();
    ME.get_or_init(|| {
        let pid = std::process::id();
        Some(StagingMarker {
            format: STAGING_MARKER_FORMAT.into(),
            run_id: format!("{:016x}", rand::random::<u64>()),
            host: read_small("/proc/sys/kernel/hostname")?,
            boot_id: read_small("/proc/sys/kernel/random/boot_id")?,
            pid_ns: std::fs::read_link("/proc/self/ns/pid")
                .ok()?
                .to_string_lossy()
                .into_owned(),
            pid,
            proc_start: proc_start_time(pid)?,
            created_unix_s: 0,
        })
    })
    .as_ref()
}

/// Creates the staging folder `dir` (its parent must exist) with the marker of this
/// process inside. Without /proc the folder gets no marker: it is never removed as stale.
pub fn create_staging_dir(dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir(dir)?;
    let Some(me) = this_process() else {
        return Ok(());
    };
    let mut m = me.clone();
    m.created_unix_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let text = serde_json::to_string_pretty(&m).expect("a marker serialises") + "\n";
    let written = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(dir.join(STAGING_MARKER_NAME))
        .and_then(|mut f| f.write_all(text.as_bytes()));
    if let Err(e) = written {
        let _ = std::fs::remove_dir_all(dir);
        return Err(e);
    }
    Ok(())
}

/// Records that the tool has just written into the staging folder `dir`: the marker's
/// modification time becomes now. Cleanup never removes a folder holding anything newer than
/// its marker ([`staging_state`]), so a file the user puts into abandoned staging survives.
pub fn touch_staging_marker(dir: &Path) {
    if let Ok(f) = std::fs::OpenOptions::new()
        .write(true)
        .open(dir.join(STAGING_MARKER_NAME))
    {
        let _ = f.set_modified(std::time::SystemTime::now());
    }
}

/// Entries of a staging folder looked at before it may be removed.
const MAX_STAGING_ENTRIES: usize = 1_000_000;

/// The first entry below `dir` (the marker aside) modified after `since`, or a reason the
/// folder cannot be judged (too many entries, unreadable); `Ok(None)`: nothing newer.
fn newer_than(dir: &Path, since: std::time::SystemTime) -> Result<Option<PathBuf>, String> {
    let mut stack = vec![dir.to_path_buf()];
    let mut seen = 0usize;
    while let Some(d) = stack.pop() {
        let rd =
            std::fs::read_dir(&d).map_err(|e| format!("{} cannot be read: {e}", d.display()))?;
        for e in rd.flatten() {
            seen += 1;
            if seen > MAX_STAGING_ENTRIES {
                return Err(format!("it holds more than {MAX_STAGING_ENTRIES} entries"));
            }
            let p = e.path();
            if d == dir && e.file_name() == STAGING_MARKER_NAME {
                continue;
            }
            let md = std::fs::symlink_metadata(&p).map_err(|e| format!("{}: {e}", p.display()))?;
            if md.modified().map_or(true, |t| t > since) {
                return Ok(Some(p));
            }
            if md.is_dir() {
                stack.push(p);
            }
        }
    }
    Ok(None)
}

/// What a staging-named entry is, judged by its marker.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StagingState {
    /// Its marker proves it the tool's and its process gone: it may be removed.
    Abandoned(StagingMarker),
    /// Its marker names a process that is still running (this one included).
    Live,
    /// It cannot be proved abandoned (the reason says why): it is left alone.
    Unproved(String),
}

/// Reads the marker of `dir`: a real folder (not a symbolic link) holding a regular file
/// [`STAGING_MARKER_NAME`] (not a symbolic link) that parses as a marker of this format.
pub fn read_staging_marker(dir: &Path) -> Result<StagingMarker, String> {
    let md = std::fs::symlink_metadata(dir).map_err(|e| e.to_string())?;
    if !md.file_type().is_dir() {
        return Err(format!("it is {}", kind_of(&md.file_type())));
    }
    let p = dir.join(STAGING_MARKER_NAME);
    let md = std::fs::symlink_metadata(&p).map_err(|_| "it has no staging marker".to_string())?;
    if !md.file_type().is_file() {
        return Err(format!("its marker is {}", kind_of(&md.file_type())));
    }
    let text =
        read_input_text(&p, "staging marker", MAX_MARKER_BYTES).map_err(|e| e.to_string())?;
    let m: StagingMarker = serde_json::from_str(&text)
        .map_err(|_| "its marker is not a staging marker".to_string())?;
    if m.format != STAGING_MARKER_FORMAT {
        return Err("its marker is of another format".into());
    }
    Ok(m)
}

/// Judges the staging entry `path` by its marker: abandoned only when it was written on
/// this host and boot, in this pid namespace, by a process that is gone (or whose pid now
/// belongs to a process started at another time).
pub fn staging_state(path: &Path) -> StagingState {
    let m = match read_staging_marker(path) {
        Ok(m) => m,
        Err(why) => return StagingState::Unproved(why),
    };
    let Some(me) = this_process() else {
        return StagingState::Unproved("this system has no /proc to tell".into());
    };
    if m.host != me.host || m.boot_id != me.boot_id {
        return StagingState::Unproved(format!("it belongs to host {}", clip(&m.host, 60)));
    }
    if m.pid_ns != me.pid_ns {
        return StagingState::Unproved(format!(
            "it belongs to another pid namespace ({})",
            clip(&m.pid_ns, 40)
        ));
    }
    let alive = if m.pid == me.pid {
        Some(me.proc_start)
    } else if Path::new(&format!("/proc/{}", m.pid)).exists() {
        // Alive, unless it ended between the two reads.
        proc_start_time(m.pid).or(Some(m.proc_start))
    } else {
        None
    };
    if let Some(start) = alive {
        if start == m.proc_start {
            return StagingState::Live;
        }
    }
    // The tool touches the marker after each of its writes: anything newer is not its own.
    let since =
        std::fs::symlink_metadata(path.join(STAGING_MARKER_NAME)).and_then(|md| md.modified());
    match since
        .map_err(|e| e.to_string())
        .and_then(|t| newer_than(path, t))
    {
        Ok(None) => StagingState::Abandoned(m),
        Ok(Some(p)) => StagingState::Unproved(format!(
            "it holds {}, written after the tool's last write there",
            p.strip_prefix(path).unwrap_or(&p).display()
        )),
        Err(why) => StagingState::Unproved(why),
    }
}

/// Caps a count the user gives: `value` itself, or an error naming the flag and the limit.
pub fn cap_count(flag: &str, value: u64, max: u64) -> Result<u64, GuardError> {
    if value > max {
        return Err(GuardError::Count {
            flag: flag.into(),
            value: value.to_string(),
            max: max.to_string(),
        });
    }
    Ok(value)
}

/// Caps a rate the user gives (frames per second, ...): finite, > 0 and at most `max`.
pub fn cap_positive_f64(flag: &str, value: f64, max: f64) -> Result<f64, GuardError> {
    if !(value.is_finite() && value > 0.0 && value <= max) {
        return Err(GuardError::Rate {
            flag: flag.into(),
            value,
            max,
        });
    }
    Ok(value)
}

/// 64-bit FNV-1a, a simple stable hash for fingerprints (not for security).
#[derive(Debug, Clone, Copy)]
pub struct Fnv64(u64);

impl Default for Fnv64 {
    fn default() -> Self {
        Fnv64(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv64 {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    pub fn finish(&self) -> u64 {
        self.0
    }

    /// The hash as 16 hexadecimal digits.
    pub fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

/// A fingerprint of the contents of `files`, in the order given (each file's length, then
/// its bytes), as 16 hexadecimal digits. Paths do not enter it: moving a project keeps its
/// fingerprint, editing any byte of any file changes it. Each file is read through
/// [`read_input`] with the [`MAX_STATE_BYTES`] cap.
pub fn fingerprint_files(files: &[&Path]) -> Result<String, GuardError> {
    let mut h = Fnv64::new();
    for f in files {
        let bytes = read_input(f, "input", MAX_STATE_BYTES)?;
        h.write(&(bytes.len() as u64).to_le_bytes());
        h.write(&bytes);
    }
    Ok(h.hex())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    use super::test_lock as lock;

    fn tmp() -> tempfile::TempDir {
        tempfile::tempdir().unwrap()
    }

    fn mkfifo(p: &Path) {
        let st = std::process::Command::new("mkfifo")
            .arg(p)
            .status()
            .unwrap();
        assert!(st.success());
    }

    #[test]
    fn inputs_must_be_regular_files_of_bounded_size() {
        let d = tmp();
        let f = d.path().join("s.toml");
        std::fs::write(&f, "name = \"x\"\n").unwrap();
        assert_eq!(
            read_input_text(&f, "scenario", 100).unwrap(),
            "name = \"x\"\n"
        );
        // A folder, a FIFO (no blocking), a device, a symlink to a folder.
        let sub = d.path().join("sub");
        std::fs::create_dir(&sub).unwrap();
        let fifo = d.path().join("pipe");
        mkfifo(&fifo);
        let link = d.path().join("link");
        std::os::unix::fs::symlink(&sub, &link).unwrap();
        let t0 = Instant::now();
        for (p, kind) in [
            (&sub, "a folder"),
            (&fifo, "a FIFO"),
            (&PathBuf::from("/dev/zero"), "a device"),
            (&link, "a folder"),
        ] {
            let e = read_input(p, "model", 1 << 20).unwrap_err();
            let m = e.to_string();
            assert!(matches!(e, GuardError::NotRegular { .. }), "{m}");
            assert!(
                m.contains(kind) && m.contains(&p.display().to_string()),
                "{m}"
            );
            assert!(m.starts_with("model "), "{m}");
        }
        assert!(t0.elapsed() < Duration::from_secs(2));
        // Over the cap, by metadata (a sparse file takes no disk).
        let big = d.path().join("big");
        std::fs::File::create(&big)
            .unwrap()
            .set_len(MAX_SCENARIO_BYTES + 1)
            .unwrap();
        let e = read_input(&big, "scenario", MAX_SCENARIO_BYTES).unwrap_err();
        assert!(e.to_string().contains("4 MiB limit"), "{e}");
        assert!(check_input(&big, "scenario", MAX_SCENARIO_BYTES).is_err());
        assert_eq!(check_input(&f, "scenario", 100).unwrap(), 11);
        // Missing, and not UTF-8.
        let e = read_input(&d.path().join("nope"), "gains file", 10).unwrap_err();
        assert!(matches!(e, GuardError::Read { .. }));
        assert!(e.to_string().contains("nope"));
        std::fs::write(&f, [0xff, 0xfe]).unwrap();
        assert!(matches!(
            read_input_text(&f, "scenario", 10),
            Err(GuardError::NotText { .. })
        ));
        // Into the crate's error: reading stays an Io error, the rest a one-line message.
        let e: crate::Error = read_input(&sub, "model", 10).unwrap_err().into();
        assert!(e.to_string().contains("is a folder"), "{e}");
    }

    #[test]
    fn outputs_may_not_be_hold_or_lie_inside_inputs() {
        let d = tmp();
        let proj = d.path().join("proj");
        std::fs::create_dir(&proj).unwrap();
        let s = proj.join("s.toml");
        std::fs::write(&s, "x").unwrap();
        let models = d.path().join("models");
        std::fs::create_dir(&models).unwrap();
        let inputs: [&Path; 2] = [&s, &models];
        let rel = |out: &Path| match check_output_vs_inputs(out, &inputs) {
            Ok(()) => None,
            Err(GuardError::OutputHitsInput { relation, .. }) => Some(relation),
            Err(e) => panic!("{e}"),
        };
        assert_eq!(rel(&s), Some(Relation::Same));
        assert_eq!(rel(&proj), Some(Relation::Holds));
        assert_eq!(rel(d.path()), Some(Relation::Holds));
        assert_eq!(rel(&s.join("res")), Some(Relation::InsideFile));
        assert_eq!(rel(&models), Some(Relation::Same));
        // A new folder inside an input folder, or beside the inputs, is fine.
        assert_eq!(rel(&models.join("res")), None);
        assert_eq!(rel(&proj.join("res")), None);
        assert_eq!(rel(&d.path().join("res")), None);
        // Through symbolic links, and with `..` in a path that does not exist yet.
        let link = d.path().join("lnk");
        std::os::unix::fs::symlink(&proj, &link).unwrap();
        assert_eq!(rel(&link), Some(Relation::Holds));
        assert_eq!(rel(&link.join("s.toml")), Some(Relation::Same));
        assert_eq!(rel(&d.path().join("new/../proj")), Some(Relation::Holds));
        assert_eq!(rel(&d.path().join("new/../other")), None);
        let via_link: [&Path; 1] = [&link.join("s.toml")];
        assert!(check_output_vs_inputs(&proj, &via_link).is_err());
        // The message names both paths.
        let m = check_output_vs_inputs(&proj, &inputs)
            .unwrap_err()
            .to_string();
        assert!(
            m.contains(&proj.display().to_string()) && m.contains("s.toml"),
            "{m}"
        );
        assert!(m.contains("holds"), "{m}");
        // The working directory as an input refuses `.` and its parents.
        let cwd = std::env::current_dir().unwrap();
        let here: [&Path; 1] = [&cwd];
        assert!(check_output_vs_inputs(Path::new("."), &here).is_err());
        assert!(check_output_vs_inputs(Path::new(".."), &here).is_err());
        assert!(check_output_vs_inputs(Path::new("res-new"), &here).is_ok());
    }

    #[test]
    fn force_replaces_only_empty_folders_and_folders_the_tool_wrote() {
        let d = tmp();
        let res = d.path().join("res");
        assert!(!may_replace_dir(&res).unwrap());
        std::fs::create_dir(&res).unwrap();
        assert!(may_replace_dir(&res).unwrap());
        std::fs::write(res.join("notes.txt"), "mine").unwrap();
        let e = may_replace_dir(&res).unwrap_err().to_string();
        assert!(
            e.contains("notes.txt") && e.contains("not written by"),
            "{e}"
        );
        // A folder the tool wrote.
        std::fs::remove_file(res.join("notes.txt")).unwrap();
        std::fs::create_dir_all(res.join("figures")).unwrap();
        std::fs::write(res.join("metrics.json"), "{}").unwrap();
        std::fs::write(res.join("figures/a.png"), "png").unwrap();
        write_manifest(&res, "run").unwrap();
        let m = read_manifest(&res).unwrap().unwrap();
        assert_eq!(m.entries, ["figures", "figures/a.png", "metrics.json"]);
        assert_eq!((m.tool.as_str(), m.command.as_str()), (TOOL_NAME, "run"));
        assert!(may_replace_dir(&res).unwrap());
        // ... to which the user added a file is the user's again.
        std::fs::write(res.join("figures/mine.txt"), "x").unwrap();
        let e = may_replace_dir(&res).unwrap_err().to_string();
        assert!(e.contains("figures/mine.txt"), "{e}");
        // A file, and a manifest that is not ours.
        let f = d.path().join("f.txt");
        std::fs::write(&f, "x").unwrap();
        assert!(may_replace_dir(&f)
            .unwrap_err()
            .to_string()
            .contains("not a folder"));
        let other = d.path().join("other");
        std::fs::create_dir(&other).unwrap();
        std::fs::write(other.join(MANIFEST_NAME), "{\"tool\": \"x\"}").unwrap();
        assert!(may_replace_dir(&other).is_err());
        // Content hashes: an edit is refused by name, a removal is not; an old manifest
        // without hashes is refused.
        std::fs::remove_file(res.join("figures/mine.txt")).unwrap();
        std::fs::write(res.join("metrics.json"), "{ }").unwrap();
        let e = may_replace_dir(&res).unwrap_err().to_string();
        assert!(e.contains("metrics.json was changed"), "{e}");
        std::fs::remove_file(res.join("metrics.json")).unwrap();
        assert!(may_replace_dir(&res).unwrap());
        let mut m = read_manifest(&res).unwrap().unwrap();
        assert_eq!(
            m.hashes.as_ref().unwrap()["figures/a.png"],
            content_hash(&res.join("figures/a.png")).unwrap()
        );
        m.hashes = None;
        std::fs::write(res.join(MANIFEST_NAME), serde_json::to_string(&m).unwrap()).unwrap();
        let e = may_replace_dir(&res).unwrap_err();
        assert!(matches!(e, GuardError::OldManifest { .. }), "{e}");
    }

    #[test]
    fn single_files_are_atomic_and_never_replace_inputs() {
        let _l = lock();
        let d = tmp();
        let s = d.path().join("s.toml");
        std::fs::write(&s, "scenario").unwrap();
        let inputs: [&Path; 1] = [&s];
        let out = d.path().join("inv.json");
        write_file_atomic(&out, b"1", false, &inputs).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"1");
        let e = write_file_atomic(&out, b"2", false, &inputs).unwrap_err();
        assert!(matches!(e, GuardError::Exists { .. }), "{e}");
        assert!(e.to_string().contains("--force"));
        write_file_atomic(&out, b"2", true, &inputs).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"2");
        // An input, directly or through a symlink, even with --force.
        let link = d.path().join("link.json");
        std::os::unix::fs::symlink(&s, &link).unwrap();
        for p in [&s, &link] {
            let e = write_file_atomic(p, b"x", true, &inputs).unwrap_err();
            assert!(matches!(e, GuardError::OutputHitsInput { .. }), "{e}");
        }
        assert_eq!(std::fs::read(&s).unwrap(), b"scenario");
        // A folder, and a missing parent; no temporary file is left.
        assert!(write_file_atomic(d.path(), b"x", true, &[]).is_err());
        assert!(write_file_atomic(&d.path().join("no/x.json"), b"x", true, &[]).is_err());
        // A long name works: the temporary name is short.
        let long = d.path().join("n".repeat(250));
        write_file_atomic(&long, b"x", false, &[]).unwrap();
        let mut names: Vec<String> = std::fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(names, ["inv.json", "link.json", &"n".repeat(250), "s.toml"]);
        assert!(!registered_staging().iter().any(|p| p.starts_with(d.path())));
    }

    #[test]
    fn staging_is_registered_cleaned_and_found_when_stale() {
        let _l = lock();
        let d = tmp();
        let a = d.path().join(".res.partial-1");
        let b = d.path().join(".x.json.partial-2");
        std::fs::create_dir_all(a.join("frames")).unwrap();
        std::fs::write(&b, "x").unwrap();
        let ga = StagingGuard::register(&a);
        {
            let _gb = StagingGuard::register(&b);
            assert!(registered_staging().iter().any(|p| p == &b));
        }
        assert!(!registered_staging().iter().any(|p| p == &b));
        assert_eq!(ga.path(), a.as_path());
        assert!(cleanup_staging() >= 1);
        assert!(stopping());
        reset_stopping();
        assert!(
            !a.exists() && b.exists(),
            "only registered paths are removed"
        );
        drop(ga);

        // Stale: only folders whose marker proves their process gone, whatever the name.
        let me = this_process().expect("Linux has /proc").clone();
        let mark = |name: &str, m: &StagingMarker| {
            let p = d.path().join(name);
            std::fs::create_dir_all(&p).unwrap();
            let text = serde_json::to_string(m).unwrap();
            std::fs::write(p.join(STAGING_MARKER_NAME), text).unwrap();
        };
        let dead = StagingMarker {
            pid: 4_194_999,
            ..me.clone()
        };
        mark(".res.partial-4194999", &dead);
        mark(".cobot-track-4194998-3.tmp", &dead);
        mark(".res.partial-7", &me);
        mark(
            ".res.partial-8",
            &StagingMarker {
                pid_ns: "pid:[1]".into(),
                ..dead.clone()
            },
        );
        std::fs::create_dir_all(d.path().join(".res.partial-4194997")).unwrap();
        std::fs::create_dir_all(d.path().join("res")).unwrap();
        let stale: Vec<String> = stale_staging(d.path())
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            stale,
            [".cobot-track-4194998-3.tmp", ".res.partial-4194999"]
        );
        assert_eq!(remove_stale_staging(d.path()).len(), 2);
        assert!(stale_staging(d.path()).is_empty());
        assert_eq!(
            staging_state(&d.path().join(".res.partial-7")),
            StagingState::Live
        );
        assert!(matches!(
            staging_state(&d.path().join(".res.partial-4194997")),
            StagingState::Unproved(_)
        ));
        // A folder the tool creates carries the marker of this process.
        let fresh = d.path().join(".new.partial-1");
        create_staging_dir(&fresh).unwrap();
        let m = read_staging_marker(&fresh).unwrap();
        assert_eq!((m.pid, &m.run_id), (me.pid, &me.run_id));
        assert_eq!(staging_state(&fresh), StagingState::Live);
        assert_eq!(staging_pid(".x.partial-12"), Some(12));
        assert_eq!(staging_pid("plain"), None);
    }

    #[test]
    fn staging_names_fit_a_long_target() {
        let t = Path::new("/tmp").join("o".repeat(254));
        let s = staging_path_for(&t);
        let name = s.file_name().unwrap().to_string_lossy().into_owned();
        assert!(name.len() <= 255, "{}", name.len());
        assert_eq!(staging_pid(&name), Some(std::process::id()));
        assert_eq!(s.parent(), Some(Path::new("/tmp")));
        let short = staging_path_for(Path::new("out/res"));
        assert_eq!(
            short,
            PathBuf::from(format!("out/.res.partial-{}", std::process::id()))
        );
        // Cutting never splits a character.
        let t = Path::new("é".repeat(127).as_str()).to_path_buf();
        assert!(staging_path_for(&t).to_str().is_some());
    }

    #[test]
    fn counts_and_rates_are_capped_with_the_flag_and_limit_named() {
        assert_eq!(cap_count("--threads", 8, MAX_THREADS).unwrap(), 8);
        let e = cap_count("--threads", 100_000, MAX_THREADS)
            .unwrap_err()
            .to_string();
        assert_eq!(e, "--threads 100000: at most 1024");
        assert_eq!(cap_positive_f64("--fps", 25.0, MAX_FPS).unwrap(), 25.0);
        for v in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e9] {
            let e = cap_positive_f64("--fps", v, MAX_FPS)
                .unwrap_err()
                .to_string();
            assert!(e.starts_with("--fps ") && e.contains("at most 1000"), "{e}");
        }
    }

    #[test]
    fn fingerprints_follow_contents_not_paths() {
        let d = tmp();
        let (a, b) = (d.path().join("a"), d.path().join("b"));
        std::fs::create_dir_all(&a).unwrap();
        std::fs::create_dir_all(&b).unwrap();
        for dir in [&a, &b] {
            std::fs::write(dir.join("s.toml"), "scenario").unwrap();
            std::fs::write(dir.join("m.xml"), "<mujoco/>").unwrap();
        }
        let fp =
            |dir: &Path| fingerprint_files(&[&dir.join("s.toml"), &dir.join("m.xml")]).unwrap();
        assert_eq!(fp(&a), fp(&b));
        assert_eq!(fp(&a).len(), 16);
        std::fs::write(b.join("m.xml"), "<mujoco />").unwrap();
        assert_ne!(fp(&a), fp(&b));
        // Order and boundaries count: "ab"+"c" differs from "a"+"bc".
        std::fs::write(a.join("x"), "ab").unwrap();
        std::fs::write(a.join("y"), "c").unwrap();
        std::fs::write(b.join("x"), "a").unwrap();
        std::fs::write(b.join("y"), "bc").unwrap();
        let two = |dir: &Path| fingerprint_files(&[&dir.join("x"), &dir.join("y")]).unwrap();
        assert_ne!(two(&a), two(&b));
        assert!(fingerprint_files(&[&a.join("missing")]).is_err());
        // FNV-1a test vector.
        let mut h = Fnv64::new();
        h.write(b"a");
        assert_eq!(h.finish(), 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn messages_are_clipped() {
        assert_eq!(clip("short", 10), "short");
        let c = clip(&"x".repeat(400_000), 80);
        assert!(
            c.chars().count() < 110 && c.contains("400000 characters"),
            "{c}"
        );
        assert_eq!(short_number(1e308), "1e308");
    }
}

/// The key of a state file's integrity hash.
pub const INTEGRITY_KEY: &str = "integrity";

/// The integrity hash of a state file's content: `fnv1a64:` and 16 hexadecimal digits over
/// the compact JSON of `v` (object keys in the order written).
fn integrity_of(v: &serde_json::Value) -> String {
    let mut h = Fnv64::new();
    h.write(serde_json::to_string(v).unwrap_or_default().as_bytes());
    format!("fnv1a64:{}", h.hex())
}

/// The JSON text of a state file the tool will read back (a checkpoint): `v` with an
/// [`INTEGRITY_KEY`] over the rest, so that [`unseal`] can tell an edited file from the one
/// written. `v` must be a JSON object.
pub fn seal(v: serde_json::Value) -> String {
    let mut v = v;
    let hash = integrity_of(&v);
    if let serde_json::Value::Object(m) = &mut v {
        m.insert(INTEGRITY_KEY.into(), serde_json::Value::String(hash));
    }
    serde_json::to_string(&v).unwrap_or_default()
}

/// The content of a sealed state file `path` (`what` names it: "learning checkpoint"),
/// the integrity key removed; refused, saying why, when it is not JSON, has no integrity
/// hash (an older version's file, or one not written by the tool) or was edited after the
/// tool wrote it. Layout alone (re-indenting) is not an edit.
pub fn unseal(path: &Path, text: &str, what: &str) -> Result<serde_json::Value, String> {
    let start_over = "pass --force to start over";
    let mut v: serde_json::Value = serde_json::from_str(text).map_err(|e| {
        format!(
            "{}: not a {what}: {}",
            path.display(),
            clip(&e.to_string(), 200)
        )
    })?;
    let Some(m) = v.as_object_mut() else {
        return Err(format!(
            "{}: not a {what}: not a JSON object",
            path.display()
        ));
    };
    let recorded = match m.remove(INTEGRITY_KEY) {
        Some(serde_json::Value::String(s)) => s,
        Some(_) => {
            return Err(format!(
                "{}: the {what}'s {INTEGRITY_KEY} is not a string; {start_over}",
                path.display()
            ))
        }
        None => {
            return Err(format!(
                "{}: the {what} has no {INTEGRITY_KEY} hash (written by an older version of the \
                 tool, or not by it), so it cannot be checked; {start_over}",
                path.display()
            ))
        }
    };
    if integrity_of(&v) != recorded {
        return Err(format!(
            "{}: the {what} was edited since the tool wrote it (its {INTEGRITY_KEY} hash no \
             longer matches its content); {start_over}",
            path.display()
        ));
    }
    Ok(v)
}

#[cfg(test)]
mod seal_tests {
    use super::*;

    #[test]
    fn a_sealed_file_reads_back_and_an_edited_or_unsealed_one_is_refused_saying_why() {
        let p = Path::new("res.checkpoint.json");
        let v = serde_json::json!({"state": {"iteration": 6, "theta": [1.5, -2e300]}});
        let text = seal(v.clone());
        assert_eq!(unseal(p, &text, "learning checkpoint").unwrap(), v);
        // Layout is not content.
        let pretty = serde_json::to_string_pretty(
            &serde_json::from_str::<serde_json::Value>(&text).unwrap(),
        )
        .unwrap();
        assert_eq!(unseal(p, &pretty, "learning checkpoint").unwrap(), v);
        let edited = text.replace("\"iteration\":6", "\"iteration\":7");
        let e = unseal(p, &edited, "learning checkpoint").unwrap_err();
        assert!(
            e.contains(
                "res.checkpoint.json: the learning checkpoint was edited since the tool wrote it"
            ),
            "{e}"
        );
        let e = unseal(p, &serde_json::to_string(&v).unwrap(), "sweep checkpoint").unwrap_err();
        assert!(
            e.contains("has no integrity hash") && e.contains("--force"),
            "{e}"
        );
        assert!(unseal(p, "[1, 2]", "sweep checkpoint")
            .unwrap_err()
            .contains("not a JSON object"));
    }
}
