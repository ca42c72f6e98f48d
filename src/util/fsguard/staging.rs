//! The staging paths that exist now, and their cleanup by a signal handler before the
//! process ends.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

/// Staging paths that exist now, for [`cleanup_staging`].
static STAGING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
/// Raised by [`cleanup_staging`]: writers should stop creating files.
static STOPPING: AtomicBool = AtomicBool::new(false);

pub(super) fn registry() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    STAGING.lock().unwrap_or_else(|e| e.into_inner())
}

/// Registers a staging path (a folder or a temporary file) for as long as the guard lives.
/// The guard does not delete anything: its owner removes or commits the path, then drops
/// the guard. A path already renamed into place is gone from its staging name, so a
/// cleanup that runs in between removes nothing.
#[derive(Debug)]
pub(crate) struct StagingGuard {
    path: PathBuf,
}

impl StagingGuard {
    pub fn register(path: &Path) -> Self {
        let path = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
        registry().push(path.clone());
        StagingGuard { path }
    }

    #[cfg(test)]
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

/// Held while an output is moved into place, so that a signal handler's cleanup never runs
/// between moving old results aside and moving the new ones in.
static CRITICAL: Mutex<()> = Mutex::new(());

/// Runs `f` with cleanups held off (they wait for it to end). For the few file-system
/// steps that must not be cut in two: committing an output, creating a staging path (check
/// [`stopping`] inside, so that nothing is created after a cleanup).
pub(crate) fn critical<T>(f: impl FnOnce() -> T) -> T {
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
#[cfg(test)]
pub(crate) fn cleanup_staging() -> usize {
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
pub(crate) fn exit_after_cleanup(code: i32) -> ! {
    let _held = CRITICAL.lock().unwrap_or_else(|e| e.into_inner());
    cleanup_locked();
    let _ = std::io::stdout().flush();
    let _ = std::io::stderr().flush();
    // SAFETY: `_exit` takes no pointers and never returns; the process ends here.
    unsafe { _exit(code) }
}
