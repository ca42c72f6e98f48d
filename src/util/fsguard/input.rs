//! Inputs: read only when they are regular files of bounded size, and never overwritten by
//! an output (paths compared after resolving symbolic links).

use std::io::Read;
use std::path::{Component, Path, PathBuf};

use super::{GuardError, Relation};

pub(super) fn kind_of(ft: &std::fs::FileType) -> &'static str {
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
pub(crate) fn check_input(path: &Path, what: &str, max_bytes: u64) -> Result<u64, GuardError> {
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
pub(crate) fn read_input(path: &Path, what: &str, max_bytes: u64) -> Result<Vec<u8>, GuardError> {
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
pub(crate) fn read_input_text(
    path: &Path,
    what: &str,
    max_bytes: u64,
) -> Result<String, GuardError> {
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
pub(crate) fn check_output_vs_inputs(out: &Path, inputs: &[&Path]) -> Result<(), GuardError> {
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
