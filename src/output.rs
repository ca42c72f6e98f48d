//! Safe output folders: results are written into a staging folder beside the target and
//! renamed into place only when complete, so a failed run never leaves half-written output
//! and never destroys earlier results.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// A staging folder that becomes `target` on [`Staging::commit`].
pub struct Staging {
    target: PathBuf,
    dir: PathBuf,
    force: bool,
    committed: bool,
}

fn write_err(path: &Path, e: std::io::Error) -> Error {
    Error::Write {
        path: path.to_path_buf(),
        source: e,
    }
}

/// Writes a file through a temporary sibling renamed into place; the temporary file is
/// removed when anything fails.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(format!(".partial-{}", std::process::id()));
    let tmp = PathBuf::from(tmp);
    let res = std::fs::write(&tmp, contents)
        .map_err(|e| write_err(&tmp, e))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| write_err(path, e)));
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
}

/// Where an output folder `target` really is: an absolute path with a file name, whose
/// parent exists. `.`, `..`, `/` and any folder holding the current directory are refused:
/// replacing them would delete the user's work.
pub fn resolve_target(target: &Path) -> Result<PathBuf> {
    let refuse = |why: &str| {
        Err(Error::Config(format!(
            "output folder {}: {why}",
            target.display()
        )))
    };
    let name = match target.components().next_back() {
        Some(std::path::Component::Normal(n)) => n.to_owned(),
        _ => return refuse("name a folder of its own (not ., .. or /)"),
    };
    let parent = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(|e| write_err(&parent, e))?;
    let parent = std::fs::canonicalize(&parent).map_err(|e| write_err(&parent, e))?;
    let abs = parent.join(name);
    if let Ok(cwd) = std::env::current_dir().and_then(std::fs::canonicalize) {
        if cwd.starts_with(&abs) {
            return refuse("it holds the current directory");
        }
    }
    Ok(abs)
}

impl Staging {
    /// Refuses an existing non-empty `target` unless `force`.
    pub fn new(target: &Path, force: bool) -> Result<Self> {
        let abs = resolve_target(target)?;
        if let Ok(mut entries) = std::fs::read_dir(&abs) {
            if entries.next().is_some() && !force {
                return Err(Error::Config(format!(
                    "output folder {} exists and is not empty (pass --force to replace it)",
                    target.display()
                )));
            }
        } else if abs.exists() {
            return Err(Error::Config(format!(
                "{} exists and is not a folder",
                target.display()
            )));
        }
        let name = abs
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let parent = abs.parent().map(Path::to_path_buf).unwrap_or_default();
        let dir = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(|e| write_err(&dir, e))?;
        }
        std::fs::create_dir_all(&dir).map_err(|e| write_err(&dir, e))?;
        Ok(Staging {
            target: abs,
            dir,
            force,
            committed: false,
        })
    }

    /// The staging folder to write into.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// Writes a file into the staging folder.
    pub fn write(&self, name: &str, contents: impl AsRef<[u8]>) -> Result<()> {
        let p = self.dir.join(name);
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent).map_err(|e| write_err(parent, e))?;
        }
        std::fs::write(&p, contents).map_err(|e| write_err(&p, e))
    }

    /// Moves the staging folder into place. A forced replacement first moves the old folder
    /// aside and deletes it only once the new one is in place, so a failure keeps the old
    /// results.
    pub fn commit(mut self) -> Result<PathBuf> {
        let mut old = None;
        if self.target.exists() {
            let non_empty = std::fs::read_dir(&self.target)
                .map(|mut d| d.next().is_some())
                .unwrap_or(true);
            if !self.force && non_empty {
                return Err(Error::Config(format!(
                    "output folder {} appeared meanwhile",
                    self.target.display()
                )));
            }
            let aside = self.dir.with_extension("old");
            std::fs::rename(&self.target, &aside).map_err(|e| write_err(&self.target, e))?;
            old = Some(aside);
        }
        if let Err(e) = std::fs::rename(&self.dir, &self.target) {
            if let Some(aside) = &old {
                let _ = std::fs::rename(aside, &self.target);
            }
            return Err(write_err(&self.target, e));
        }
        self.committed = true;
        if let Some(aside) = old {
            let _ = std::fs::remove_dir_all(aside);
        }
        Ok(self.target.clone())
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

    #[test]
    fn the_current_folder_and_its_parents_are_never_targets() {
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
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("res");
        let s = Staging::new(&target, false).unwrap();
        s.write("a.txt", "1").unwrap();
        s.commit().unwrap();
        assert_eq!(std::fs::read_to_string(target.join("a.txt")).unwrap(), "1");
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
        s.write("b.txt", "2").unwrap();
        s.commit().unwrap();
        assert!(!target.join("a.txt").exists() && target.join("b.txt").exists());
    }
}
