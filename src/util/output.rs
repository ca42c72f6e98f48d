//! Safe output folders: results are written into a staging folder beside the target and
//! renamed into place only when complete, so a failed run never leaves half-written output
//! and never destroys earlier results.
//!
//! The checks come first, before anything is created: the output may not be, hold or lie
//! inside an input ([`crate::util::fsguard::check_output_vs_inputs`]); an existing folder is
//! replaced only with `--force` and only when the tool wrote it (its manifest lists every
//! entry, [`crate::util::fsguard::may_replace_dir`]). The staging folder is registered for the
//! signal handler's cleanup while it exists, and gets the manifest just before it is moved
//! into place. Every staging folder carries a marker ([`crate::util::fsguard::StagingMarker`]);
//! staging beside the target is removed only when its marker proves its process gone on
//! this host and in this pid namespace, and a staging-named folder without a valid marker
//! is never removed.

use std::path::{Path, PathBuf};

use crate::util::error::{Error, Result};
use crate::util::fsguard::{self, StagingGuard};
use crate::util::opt::Opt;

/// A staging folder that becomes `target` on [`Staging::commit`].
pub struct Staging {
    target: PathBuf,
    /// The target as the user gave it, for messages.
    shown: PathBuf,
    dir: PathBuf,
    force: bool,
    command: String,
    committed: bool,
    _guard: StagingGuard,
}

fn write_err(path: &Path, e: std::io::Error) -> Error {
    Error::Write {
        path: path.to_path_buf(),
        source: e,
    }
}

fn refuse(target: &Path, why: &str) -> Error {
    Error::Usage(format!("output folder {}: {why}", target.display()))
}

/// Writes a file atomically through a short-named temporary sibling renamed into place (the
/// temporary file is registered for the signal handler and removed when anything fails).
/// Replaces an existing file: for the tool's own state files (checkpoints).
pub(crate) fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    fsguard::write_file_atomic(path, contents, true, &[]).map_err(Error::from)
}

/// The first existing folder on the way to `dir` must be a folder: `f.txt/res` with a file
/// `f.txt` is refused up front.
fn check_parents(target: &Path, dir: &Path) -> Result<()> {
    for a in dir.ancestors().filter(|a| !a.as_os_str().is_empty()) {
        if let Ok(md) = std::fs::metadata(a) {
            if !md.is_dir() {
                return Err(refuse(
                    target,
                    &format!("{} is a file, not a folder", a.display()),
                ));
            }
            return Ok(());
        }
    }
    Ok(())
}

/// Where an output folder `target` really is: an absolute path with a file name, symbolic
/// links of its parents resolved. `.`, `..`, `/` and any folder holding the current
/// directory are refused: replacing them would delete the user's work. Nothing is created.
pub(crate) fn resolve_target(target: &Path) -> Result<PathBuf> {
    let name = match target.components().next_back() {
        Some(std::path::Component::Normal(n)) => n.to_owned(),
        _ => return Err(refuse(target, "name a folder of its own (not ., .. or /)")),
    };
    let parent = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    check_parents(target, &parent)?;
    let abs = fsguard::resolve(&parent)
        .map_err(|e| write_err(&parent, e))?
        .join(name);
    if let Ok(cwd) = std::env::current_dir().and_then(std::fs::canonicalize) {
        if cwd.starts_with(&abs) {
            return Err(refuse(target, "it holds the current directory"));
        }
    }
    Ok(abs)
}

/// Whether the folder at `abs` (given as `target`) may be written: nothing there, an empty
/// folder, or with `force` a folder the tool wrote. A folder that is not the tool's is
/// refused with or without `force`, and says why.
fn check_existing(target: &Path, abs: &Path, force: bool) -> Result<()> {
    let md = match std::fs::symlink_metadata(abs) {
        Err(_) => return Ok(()),
        Ok(md) => md,
    };
    if md.file_type().is_symlink() {
        return Err(refuse(
            target,
            "it is a symbolic link; name the folder itself",
        ));
    }
    if !md.is_dir() {
        return Err(Error::Usage(format!(
            "{} exists and is not a folder",
            target.display()
        )));
    }
    let empty = std::fs::read_dir(abs)
        .map_err(|e| Error::io(abs, e))?
        .next()
        .is_none();
    if empty {
        return Ok(());
    }
    fsguard::may_replace_dir(target)?;
    if !force {
        return Err(Error::Usage(format!(
            "output folder {} exists and is not empty (pass {opt_force} to replace it)",
            target.display(),
            opt_force = Opt::Force
        )));
    }
    Ok(())
}

/// Handles the staging-named entries beside `abs` (see [`fsguard::staging_entries`]):
/// those of this output and the tool's temporary files whose marker proves them abandoned
/// are removed (results a forced replacement had moved aside are restored when the target
/// is missing); abandoned staging of other outputs is named; staging-named entries of this
/// output that cannot be proved abandoned (no valid marker, another host or pid namespace)
/// are left alone and named. Live staging is left alone silently.
fn clear_stale(target: &Path, abs: &Path) -> Result<()> {
    let Some(parent) = abs.parent() else {
        return Ok(());
    };
    let own = fsguard::staging_path_for(abs);
    let own = own.file_name().unwrap_or_default().to_string_lossy();
    let prefix = match own.rfind(".partial-") {
        Some(i) => own[..i + ".partial-".len()].to_string(),
        None => return Ok(()),
    };
    for (p, state) in fsguard::staging_entries(parent) {
        let name = p
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        let shown = fsguard::clip(&name, 80);
        let ours = name.starts_with(&prefix);
        let temp = name.starts_with(".cobot-track-") && name.ends_with(".tmp");
        let m = match state {
            // Another run writing the same output now: two writers would share its
            // checkpoint and race to move their results into place.
            fsguard::StagingState::Live if ours => {
                let who = fsguard::read_staging_marker(&p)
                    .map(|m| format!(" (process {} on {})", m.pid, fsguard::clip(&m.host, 60)))
                    .unwrap_or_default();
                return Err(refuse(
                    target,
                    &format!(
                        "another run{who} is writing it now; wait for it to end, or give another output folder"
                    ),
                ));
            }
            fsguard::StagingState::Live => continue,
            fsguard::StagingState::Unproved(why) => {
                if ours || temp {
                    errln!("note: left {shown} alone: it is named like staging, but {why}");
                }
                continue;
            }
            fsguard::StagingState::Abandoned(m) => m,
        };
        let pid = m.pid;
        if ours && name.ends_with(".old") && std::fs::symlink_metadata(abs).is_err() {
            if std::fs::rename(p.join(ASIDE_NAME), abs).is_ok() {
                errln!(
                    "note: restored {} from {shown}, moved aside by process {pid} that ended before replacing it",
                    abs.display()
                );
                fsguard::remove_abandoned(&p);
            }
        } else if ours || temp {
            if fsguard::remove_abandoned(&p) {
                errln!("note: removed {shown}, left by process {pid} that is no longer running");
            }
        } else {
            errln!(
                "note: {shown} is staging left by process {pid}, which is no longer running; remove it if it is not needed"
            );
        }
    }
    Ok(())
}

/// Name of the old results inside the marked folder `.NAME.partial-PID.old` a forced
/// replacement moves them into.
const ASIDE_NAME: &str = "previous";

/// Makes the staging folder `dir` (with its marker) for the target `shown`: a folder of
/// that name already there is removed only when its marker proves it abandoned.
fn make_staging_dir(shown: &Path, dir: &Path) -> Result<()> {
    if std::fs::symlink_metadata(dir).is_ok() {
        match fsguard::staging_state(dir) {
            fsguard::StagingState::Abandoned(_) => {
                std::fs::remove_dir_all(dir).map_err(|e| write_err(dir, e))?
            }
            fsguard::StagingState::Live => {
                return Err(refuse(
                    shown,
                    &format!("its staging folder {} is in use by this process", dir.display()),
                ))
            }
            fsguard::StagingState::Unproved(why) => {
                return Err(refuse(
                    shown,
                    &format!(
                        "{} is in the way of its staging folder and is left alone ({why}); move it away",
                        dir.display()
                    ),
                ))
            }
        }
    }
    fsguard::create_staging_dir(dir).map_err(|e| write_err(dir, e))
}

impl Staging {
    /// A staging folder for `target`, with no inputs to protect and `output` as the command.
    pub fn new(target: &Path, force: bool) -> Result<Self> {
        Self::create(target, force, "output", &[])
    }

    /// Checks `target` (see the module doc), then creates its staging folder. `command`
    /// names the writer in the manifest; `inputs` are every file and folder the command
    /// reads.
    pub fn create(target: &Path, force: bool, command: &str, inputs: &[&Path]) -> Result<Self> {
        let abs = resolve_target(target)?;
        fsguard::check_output_vs_inputs(target, inputs)?;
        check_existing(target, &abs, force)?;
        clear_stale(target, &abs)?;
        // Results restored from an interrupted replacement are checked like any others.
        check_existing(target, &abs, force)?;
        let parent = abs.parent().map(Path::to_path_buf).unwrap_or_default();
        std::fs::create_dir_all(&parent).map_err(|e| write_err(&parent, e))?;
        let dir = fsguard::staging_path_for(&abs);
        let guard = fsguard::critical(|| {
            if fsguard::stopping() {
                return Err(Error::msg("interrupted"));
            }
            make_staging_dir(target, &dir)?;
            Ok(StagingGuard::register(&dir))
        })?;
        Ok(Staging {
            target: abs,
            shown: target.to_path_buf(),
            dir,
            force,
            command: command.to_string(),
            committed: false,
            _guard: guard,
        })
    }

    /// The staging folder to write into.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// Creates a folder inside the staging folder (never the staging folder itself once a
    /// cleanup has removed it).
    pub fn create_dir(&self, rel: &Path) -> Result<PathBuf> {
        let p = self.dir.join(rel);
        fsguard::critical(|| {
            if fsguard::stopping() || !self.dir.is_dir() {
                return Err(Error::msg("interrupted"));
            }
            std::fs::create_dir_all(&p).map_err(|e| write_err(&p, e))
        })?;
        fsguard::touch_staging_marker(&self.dir);
        Ok(p)
    }

    /// Writes a file into the staging folder.
    pub fn write(&self, name: &str, contents: impl AsRef<[u8]>) -> Result<()> {
        let p = self.dir.join(name);
        if let Some(parent) = p.parent() {
            if parent != self.dir {
                let rel = parent.strip_prefix(&self.dir).unwrap_or(parent);
                self.create_dir(rel)?;
            }
        }
        std::fs::write(&p, contents).map_err(|e| write_err(&p, e))?;
        fsguard::touch_staging_marker(&self.dir);
        Ok(())
    }

    /// Moves the staging folder into place, with its manifest. A forced replacement first
    /// checks again that the old folder is still the tool's (nothing was added meanwhile),
    /// moves it aside and deletes it only once the new one is in place, so a failure keeps
    /// the old results. A signal's cleanup waits until this is done.
    pub fn commit(mut self) -> Result<PathBuf> {
        fsguard::critical(|| self.commit_locked())?;
        self.committed = true;
        Ok(self.target.clone())
    }

    fn commit_locked(&self) -> Result<()> {
        if fsguard::stopping() {
            return Err(Error::msg("interrupted"));
        }
        let marker = self.dir.join(fsguard::STAGING_MARKER_NAME);
        if std::fs::symlink_metadata(&marker).is_ok() {
            std::fs::remove_file(&marker).map_err(|e| write_err(&marker, e))?;
        }
        fsguard::write_manifest(&self.dir, &self.command)?;
        let mut old = None;
        if std::fs::symlink_metadata(&self.target).is_ok() {
            let non_empty = std::fs::read_dir(&self.target)
                .map(|mut d| d.next().is_some())
                .unwrap_or(true);
            if non_empty {
                if !self.force {
                    return Err(Error::Usage(format!(
                        "output folder {} appeared meanwhile",
                        self.shown.display()
                    )));
                }
                fsguard::may_replace_dir(&self.target)?;
            }
            // The old results go into a marked folder of their own, so that a run that
            // finds it after a crash can prove it abandoned and restore them.
            let mut aside = self.dir.clone().into_os_string();
            aside.push(".old");
            let aside = PathBuf::from(aside);
            make_staging_dir(&self.shown, &aside)?;
            if let Err(e) = std::fs::rename(&self.target, aside.join(ASIDE_NAME)) {
                let _ = std::fs::remove_dir_all(&aside);
                return Err(write_err(&self.target, e));
            }
            fsguard::touch_staging_marker(&aside);
            old = Some(aside);
        }
        if let Err(e) = std::fs::rename(&self.dir, &self.target) {
            if let Some(aside) = &old {
                let _ = std::fs::rename(aside.join(ASIDE_NAME), &self.target);
                let _ = std::fs::remove_dir_all(aside);
            }
            return Err(write_err(&self.target, e));
        }
        if let Some(aside) = old {
            let _ = std::fs::remove_dir_all(aside);
        }
        Ok(())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::util::fsguard::test_lock;

    #[test]
    fn the_current_folder_and_its_parents_are_never_targets() {
        let _l = test_lock();
        let root = tempfile::tempdir().unwrap();
        let here = std::env::current_dir().unwrap();
        for t in [".", "..", "/", "x/.."] {
            assert!(Staging::new(Path::new(t), true).is_err(), "{t} accepted");
        }
        assert!(Staging::new(&here, true).is_err());
        // A trailing slash names the same folder.
        let t = root.path().join("res/");
        let s = Staging::new(&t, false).unwrap();
        s.write("a", "1").unwrap();
        assert_eq!(
            s.commit().unwrap(),
            std::fs::canonicalize(root.path()).unwrap().join("res")
        );
    }

    #[test]
    fn commit_moves_and_drop_cleans_up() {
        let _l = test_lock();
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("res");
        let s = Staging::new(&target, false).unwrap();
        s.write("a.txt", "1").unwrap();
        s.commit().unwrap();
        assert_eq!(std::fs::read_to_string(target.join("a.txt")).unwrap(), "1");
        assert!(target.join(fsguard::MANIFEST_NAME).is_file());
        // Non-empty target refused without force; a dropped staging leaves the old results.
        assert!(Staging::new(&target, false).is_err());
        {
            let s = Staging::new(&target, true).unwrap();
            s.write("b.txt", "2").unwrap();
        }
        assert!(target.join("a.txt").exists() && !target.join("b.txt").exists());
        let leftovers: Vec<_> = std::fs::read_dir(root.path()).unwrap().collect();
        assert_eq!(leftovers.len(), 1);
        let s = Staging::new(&target, true).unwrap();
        s.write("sub/b.txt", "2").unwrap();
        s.commit().unwrap();
        assert!(!target.join("a.txt").exists() && target.join("sub/b.txt").exists());
    }

    #[test]
    fn force_never_replaces_a_folder_of_the_users() {
        let _l = test_lock();
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("res");
        std::fs::create_dir(&target).unwrap();
        std::fs::write(target.join("notes.txt"), "mine").unwrap();
        let e = Staging::new(&target, true).err().unwrap().to_string();
        assert!(e.contains("not written by cobot-track"), "{e}");
        // Nor one the tool wrote to which the user then added a file.
        let ours = root.path().join("ours");
        Staging::new(&ours, false).unwrap().commit().unwrap();
        std::fs::write(ours.join("mine.txt"), "x").unwrap();
        assert!(Staging::new(&ours, true).is_err());
        assert_eq!(
            std::fs::read_to_string(target.join("notes.txt")).unwrap(),
            "mine"
        );
    }

    #[test]
    fn outputs_through_a_file_or_onto_inputs_are_refused_before_anything_is_created() {
        let _l = test_lock();
        let root = tempfile::tempdir().unwrap();
        let f = root.path().join("f.txt");
        std::fs::write(&f, "x").unwrap();
        let e = Staging::new(&f.join("res"), false)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("is a file, not a folder"), "{e}");
        let input = root.path().join("proj/s.toml");
        std::fs::create_dir_all(input.parent().unwrap()).unwrap();
        std::fs::write(&input, "x").unwrap();
        let proj = root.path().join("proj");
        assert!(Staging::create(&proj, true, "run", &[&input]).is_err());
        // Through a folder that does not exist yet: refused, and nothing is created.
        let via_new = root.path().join("new/deeper/../../proj");
        assert!(Staging::create(&via_new, true, "run", &[&input]).is_err());
        assert!(!root.path().join("new").exists());
    }
}
