//! Single files written atomically, never over an existing file without `--force`, never
//! over an input.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::{
    check_output_vs_inputs, create_staging_dir, critical, stopping, touch_staging_marker,
    GuardError, StagingGuard,
};

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes a file atomically: a temporary file in the same folder, renamed into place.
/// Refuses an existing file unless `force`, a folder always, and any path that is, holds or
/// lies inside one of `inputs` (compared after resolving symbolic links) even with `force`.
/// The temporary file has a short name of its own (a long target name still works) and is
/// removed when anything fails.
pub(crate) fn write_file_atomic(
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
