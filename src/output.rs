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

impl Staging {
    /// Refuses an existing non-empty `target` unless `force`.
    pub fn new(target: &Path, force: bool) -> Result<Self> {
        if let Ok(mut entries) = std::fs::read_dir(target) {
            if entries.next().is_some() && !force {
                return Err(Error::Config(format!(
                    "output folder {} exists and is not empty (pass --force to replace it)",
                    target.display()
                )));
            }
        } else if target.exists() {
            return Err(Error::Config(format!(
                "{} exists and is not a folder",
                target.display()
            )));
        }
        let name = target
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "out".into());
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent).map_err(|e| write_err(&parent, e))?;
        let dir = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(|e| write_err(&dir, e))?;
        }
        std::fs::create_dir_all(&dir).map_err(|e| write_err(&dir, e))?;
        Ok(Staging {
            target: target.to_path_buf(),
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

    /// Moves the staging folder into place (replacing an old target when forced).
    pub fn commit(mut self) -> Result<PathBuf> {
        if self.target.exists() {
            if !self.force
                && std::fs::read_dir(&self.target)
                    .map(|mut d| d.next().is_some())
                    .unwrap_or(true)
            {
                return Err(Error::Config(format!(
                    "output folder {} appeared meanwhile",
                    self.target.display()
                )));
            }
            std::fs::remove_dir_all(&self.target).map_err(|e| write_err(&self.target, e))?;
        }
        std::fs::rename(&self.dir, &self.target).map_err(|e| write_err(&self.target, e))?;
        self.committed = true;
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
