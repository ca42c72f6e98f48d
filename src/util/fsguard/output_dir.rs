//! Output folders: the manifest the tool writes into each, and whether `--force` may
//! replace one.

use std::io::Read;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::input::kind_of;
use super::{clip, read_input_text, Fnv64, GuardError, MAX_SMALL_STATE_BYTES};

/// Name of the manifest written into every output folder.
pub const MANIFEST_NAME: &str = ".cobot-track-output";
/// The `tool` field of a manifest.
pub(crate) const TOOL_NAME: &str = "cobot-track";

/// What the manifest of an output folder records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Manifest {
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
pub(crate) fn content_hash(path: &Path) -> std::io::Result<String> {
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
pub(crate) fn write_manifest(dir: &Path, command: &str) -> Result<(), GuardError> {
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
pub(crate) fn read_manifest(dir: &Path) -> Result<Option<Manifest>, GuardError> {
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
pub(crate) fn may_replace_dir(dir: &Path) -> Result<bool, GuardError> {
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
