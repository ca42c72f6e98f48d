//! URDF files as ROS users have them, made loadable by MuJoCo's URDF importer: mesh URIs
//! `package://PKG/path` resolved through package search folders, `file://` and relative mesh
//! paths made absolute; a mesh that cannot be found (or is in a format MuJoCo cannot read)
//! drops its `<visual>` or `<collision>` element, with a notice, since the dynamics come from
//! the links' `<inertial>`s. The rewritten text is loaded from memory: the user's file is
//! never written.
//!
//! Package folders: those of the [`LoadOptions`] (the CLI's `--package-path`), then
//! the entries of `ROS_PACKAGE_PATH`. A package `PKG` is found in a search folder `R` as
//! `R/PKG`, as `R` itself when its name is `PKG`, or as `R/*/PKG` (a workspace's `src`).

use std::path::{Path, PathBuf};

use quick_xml::events::Event;
use quick_xml::Reader;

use crate::util::error::{Error, Result};
use crate::util::opt::Opt;

pub use crate::config::load::{LoadOptions, NoticeSink};

/// Most mesh references one URDF may hold.
const MAX_MESHES: usize = 10_000;

/// Mesh formats MuJoCo reads.
const MESH_FORMATS: [&str; 3] = ["stl", "obj", "msh"];

/// The package search folders: the options' own, then `ROS_PACKAGE_PATH`'s.
pub fn package_paths(load: &LoadOptions) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = load.package_paths.clone();
    if let Some(env) = std::env::var_os("ROS_PACKAGE_PATH") {
        v.extend(std::env::split_paths(&env).filter(|p| !p.as_os_str().is_empty()));
    }
    v
}

/// Finds `rest` inside package `pkg` in the search folders.
fn find_in_package(pkg: &str, rest: &str, roots: &[PathBuf]) -> Option<PathBuf> {
    if pkg.is_empty() || pkg.contains(['/', '\\']) || pkg == "." || pkg == ".." {
        return None;
    }
    let mut dirs = Vec::new();
    for r in roots {
        dirs.push(r.join(pkg));
        if r.file_name().is_some_and(|n| n == pkg) {
            dirs.push(r.clone());
        }
        if let Ok(entries) = std::fs::read_dir(r) {
            dirs.extend(entries.flatten().map(|e| e.path().join(pkg)));
        }
    }
    // Whatever is there is taken (and a FIFO or a folder refused by the caller), not skipped.
    dirs.into_iter()
        .map(|d| d.join(rest))
        .find(|p| std::fs::metadata(p).is_ok())
}

/// Why a mesh reference was dropped; one notice line per kind, however many meshes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Dropped {
    /// A `package://` package (or its file) not in the search folders.
    NoPackage,
    /// A file path that does not exist.
    Missing,
    /// A format MuJoCo cannot read (COLLADA, ...).
    Format,
    /// A URI scheme other than `package://` and `file://`.
    Scheme,
}

impl Dropped {
    const ALL: [Dropped; 4] = [
        Dropped::NoPackage,
        Dropped::Missing,
        Dropped::Format,
        Dropped::Scheme,
    ];

    fn what(self) -> &'static str {
        match self {
            Dropped::NoPackage => "not found in the package folders",
            Dropped::Missing => "not found",
            Dropped::Format => "in a format MuJoCo cannot read (it reads STL, OBJ, MSH)",
            Dropped::Scheme => "with a URI scheme other than package:// and file://",
        }
    }
}

/// Most mesh names one notice line lists.
const LISTED: usize = 3;

/// One line per kind of dropped mesh: the count, the first few names, and (for missing
/// packages) the folders searched, so a long robot gives a short, actionable summary and
/// `--package-path` is suggested only when none was given.
fn drop_notices(path: &Path, dropped: &[(Dropped, String)], roots: &[PathBuf]) -> Vec<String> {
    let mut out = Vec::new();
    for kind in Dropped::ALL {
        let names: Vec<&str> = dropped
            .iter()
            .filter(|(k, _)| *k == kind)
            .map(|(_, n)| n.as_str())
            .collect();
        if names.is_empty() {
            continue;
        }
        let mut list = names[..names.len().min(LISTED)].join(", ");
        if names.len() > LISTED {
            list += &format!(", ... ({} more)", names.len() - LISTED);
        }
        let mut line = format!(
            "{}: {} mesh(es) {} (their <visual>/<collision> dropped; the dynamics come from \
             the links' <inertial>s): {list}",
            path.display(),
            names.len(),
            kind.what()
        );
        if kind == Dropped::NoPackage {
            line += &searched(roots);
        }
        out.push(line);
    }
    out
}

/// The package folders searched, or what to give when there were none.
fn searched(roots: &[PathBuf]) -> String {
    if roots.is_empty() {
        return format!(
            "; no package folders given (give {} or set ROS_PACKAGE_PATH)",
            Opt::PackagePath
        );
    }
    let mut list: Vec<String> = roots
        .iter()
        .take(LISTED)
        .map(|r| crate::util::fsguard::clip(&r.display().to_string(), 120))
        .collect();
    if roots.len() > LISTED {
        list.push(format!("... ({} more)", roots.len() - LISTED));
    }
    format!("; package folders searched: {}", list.join(", "))
}

/// Where a mesh URI points, or why it cannot be used.
fn resolve_mesh(uri: &str, dir: &Path, roots: &[PathBuf]) -> std::result::Result<PathBuf, Dropped> {
    let path = if let Some(rest) = uri.strip_prefix("package://") {
        let (pkg, inner) = rest.split_once('/').unwrap_or((rest, ""));
        find_in_package(pkg, inner, roots).ok_or(Dropped::NoPackage)?
    } else if let Some(rest) = uri.strip_prefix("file://") {
        PathBuf::from(rest)
    } else if uri.contains("://") {
        return Err(Dropped::Scheme);
    } else {
        dir.join(uri)
    };
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if !MESH_FORMATS.contains(&ext.as_str()) {
        return Err(Dropped::Format);
    }
    if std::fs::metadata(&path).is_err() {
        return Err(Dropped::Missing);
    }
    std::path::absolute(&path).map_err(|_| Dropped::Missing)
}

/// A URDF rewritten for MuJoCo's importer, and what was changed.
#[derive(Debug, Clone)]
pub(crate) struct PreparedUrdf {
    pub text: String,
    /// One line per dropped element or resolved package, for the user.
    pub notices: Vec<String>,
    /// The mesh files MuJoCo will open, each once (absolute).
    pub files: Vec<PathBuf>,
}

/// Counts a mesh file once against the caps: a regular file (a FIFO, a device or a folder is
/// refused, not dropped: MuJoCo would block on it or read it without end), the URDF and its
/// meshes together at most [`crate::util::fsguard::MAX_MODEL_TOTAL_BYTES`].
fn take_mesh(path: &Path, file: &Path, files: &mut Vec<PathBuf>, bytes: &mut u64) -> Result<()> {
    if files.iter().any(|f| f == file) {
        return Ok(());
    }
    let max = crate::util::fsguard::MAX_MODEL_TOTAL_BYTES;
    *bytes = bytes.saturating_add(crate::util::fsguard::check_input(file, "mesh", max)?);
    if *bytes > max {
        return Err(Error::Model(format!(
            "{}: the URDF and its meshes hold more than the {} MiB limit ({} bytes up to {})",
            path.display(),
            max >> 20,
            bytes,
            file.display()
        )));
    }
    files.push(file.to_path_buf());
    Ok(())
}

/// Text edits: replace bytes `start..end` by `with`.
struct Edit {
    start: usize,
    end: usize,
    with: String,
}

fn xml_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Config(format!("{}: not well-formed XML: {e}", path.display()))
}

fn escape_attr(v: &str) -> String {
    v.replace('&', "&amp;")
        .replace('"', "&quot;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// `<mesh .../>` with `filename` replaced, the other attributes kept.
fn mesh_tag(e: &quick_xml::events::BytesStart, file: &Path, empty: bool) -> String {
    let mut s = String::from("<mesh");
    for a in e.attributes().flatten() {
        let key = String::from_utf8_lossy(a.key.as_ref()).into_owned();
        if key == "filename" {
            continue;
        }
        let v = a
            .unescape_value()
            .map(|v| v.into_owned())
            .unwrap_or_default();
        s += &format!(" {key}=\"{}\"", escape_attr(&v));
    }
    s += &format!(" filename=\"{}\"", escape_attr(&file.to_string_lossy()));
    s += if empty { "/>" } else { ">" };
    s
}

/// `text` with the edits made (they do not overlap).
fn apply_edits(text: &str, mut edits: Vec<Edit>) -> String {
    edits.sort_by_key(|e| e.start);
    let mut out = String::with_capacity(text.len() + 256);
    let mut at = 0;
    for e in &edits {
        out.push_str(&text[at..e.start]);
        out.push_str(&e.with);
        at = e.end;
    }
    out.push_str(&text[at..]);
    out
}

/// Rewrites the URDF at `path` (its text `text`) for loading from memory.
pub(crate) fn prepare_urdf(path: &Path, text: &str, load: &LoadOptions) -> Result<PreparedUrdf> {
    crate::dynamics::urdf::check_urdf_counts(path, text)?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut files = Vec::new();
    let mut bytes = text.len() as u64;
    let roots = package_paths(load);
    let mut reader = Reader::from_str(text);
    let mut edits: Vec<Edit> = Vec::new();
    let mut dropped: Vec<(Dropped, String)> = Vec::new();
    // The open <visual>/<collision> element: start byte, name, whether it must go.
    let mut open: Option<(usize, String, bool)> = None;
    let mut robot_end: Option<usize> = None;
    let mut has_mujoco = false;
    let mut meshes = 0usize;
    loop {
        let before = reader.buffer_position() as usize;
        let ev = reader.read_event().map_err(|e| xml_err(path, e))?;
        let after = reader.buffer_position() as usize;
        match &ev {
            Event::Start(e) | Event::Empty(e) => {
                let name = String::from_utf8_lossy(e.local_name().as_ref()).into_owned();
                let empty = matches!(ev, Event::Empty(_));
                match name.as_str() {
                    "robot" if robot_end.is_none() && !empty => robot_end = Some(after),
                    "mujoco" => has_mujoco = true,
                    "visual" | "collision" if !empty => open = Some((before, name, false)),
                    "mesh" => {
                        meshes += 1;
                        if meshes > MAX_MESHES {
                            return Err(Error::Config(format!(
                                "{}: more than {MAX_MESHES} meshes",
                                path.display()
                            )));
                        }
                        let uri = e
                            .attributes()
                            .flatten()
                            .find(|a| a.key.as_ref() == b"filename")
                            .and_then(|a| a.unescape_value().ok().map(|v| v.into_owned()))
                            .unwrap_or_default();
                        match resolve_mesh(&uri, dir, &roots) {
                            Ok(file) => {
                                take_mesh(path, &file, &mut files, &mut bytes)?;
                                edits.push(Edit {
                                    start: before,
                                    end: after,
                                    with: mesh_tag(e, &file, empty),
                                });
                            }
                            Err(why) => {
                                if let Some((_, _, drop)) = open.as_mut() {
                                    *drop = true;
                                    dropped.push((why, crate::util::fsguard::clip(&uri, 120)));
                                } else {
                                    return Err(Error::Config(format!(
                                        "{}: mesh '{}' outside a <visual> or <collision>: {}",
                                        path.display(),
                                        crate::util::fsguard::clip(&uri, 120),
                                        why.what()
                                    )));
                                }
                            }
                        }
                    }
                    _ => {}
                }
            }
            Event::End(e) => {
                let name = String::from_utf8_lossy(e.local_name().as_ref()).into_owned();
                if let Some((start, el, drop)) = open.take() {
                    if el == name {
                        if drop {
                            // The element goes, with any edit inside it.
                            edits.retain(|x| x.start < start);
                            edits.push(Edit {
                                start,
                                end: after,
                                with: String::new(),
                            });
                        }
                    } else {
                        open = Some((start, el, drop));
                    }
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    let Some(robot_end) = robot_end else {
        return Err(Error::Config(format!(
            "{}: no <robot> element: not a URDF",
            path.display()
        )));
    };
    if !has_mujoco {
        // MuJoCo strips mesh paths to their file names in URDFs by default; keep ours whole.
        edits.push(Edit {
            start: robot_end,
            end: robot_end,
            with: "<mujoco><compiler strippath=\"false\"/></mujoco>".into(),
        });
    }
    let out = apply_edits(text, edits);
    let notices = drop_notices(path, &dropped, &roots);
    Ok(PreparedUrdf {
        text: out,
        notices,
        files,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const URDF: &str = r#"<?xml version="1.0"?>
<robot name="r">
  <link name="base"/>
  <link name="l1">
    <inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="package://arm_description/meshes/l1.stl" scale="1 1 1"/></geometry></visual>
    <collision><geometry><mesh filename="package://missing_pkg/l1.stl"/></geometry></collision>
    <collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision>
  </link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
</robot>"#;

    #[test]
    fn package_meshes_resolve_and_missing_ones_drop_their_element() {
        let tmp = tempfile::tempdir().unwrap();
        let pkg = tmp.path().join("ws/src/arm_description/meshes");
        std::fs::create_dir_all(&pkg).unwrap();
        std::fs::write(pkg.join("l1.stl"), "solid x\nendsolid x\n").unwrap();
        // A workspace's src folder as the search folder: R/*/PKG does not apply, R/PKG does.
        let roots = vec![tmp.path().join("ws/src")];
        let found = find_in_package("arm_description", "meshes/l1.stl", &roots).unwrap();
        assert!(found.ends_with("arm_description/meshes/l1.stl"));
        // R itself named after the package, and R/*/PKG.
        let named = vec![tmp.path().join("ws/src/arm_description")];
        assert!(find_in_package("arm_description", "meshes/l1.stl", &named).is_some());
        let above = vec![tmp.path().join("ws")];
        assert!(find_in_package("arm_description", "meshes/l1.stl", &above).is_some());
        assert!(find_in_package("..", "x", &roots).is_none());

        let dir = tmp.path().join("urdf");
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("r.urdf");
        crate::util::opt::spell_as_flags_in_tests();
        // Without search folders both package meshes drop their elements.
        let p = prepare_urdf(&path, URDF, &LoadOptions::default()).unwrap();
        assert!(!p.text.contains("package://"), "{}", p.text);
        assert!(p.text.contains("<box size"));
        assert!(p.text.contains("strippath=\"false\""));
        // One line for both, naming them and saying no package folders were given.
        assert_eq!(p.notices.len(), 1, "{:?}", p.notices);
        assert!(p.notices[0].contains("2 mesh(es) not found in the package folders"));
        assert!(p.notices[0].contains("arm_description") && p.notices[0].contains("missing_pkg"));
        assert!(p.notices[0].contains("give --package-path"));
        // A missing plain file is a kind of its own: a line of its own.
        let p2 = {
            let text = URDF.replace("package://missing_pkg/l1.stl", "gone.stl");
            prepare_urdf(&path, &text, &LoadOptions::default()).unwrap()
        };
        assert_eq!(p2.notices.len(), 2, "{:?}", p2.notices);
        assert!(
            p2.notices[1].contains("1 mesh(es) not found (their"),
            "{:?}",
            p2.notices
        );
    }

    #[test]
    fn many_dropped_meshes_make_one_line_with_a_count() {
        let dropped: Vec<(Dropped, String)> = (0..20)
            .map(|i| (Dropped::NoPackage, format!("package://p/link{i}.stl")))
            .collect();
        let roots = vec![PathBuf::from("ws/src"), PathBuf::from("other")];
        let n = drop_notices(Path::new("arm.urdf"), &dropped, &roots);
        assert_eq!(n.len(), 1, "{n:?}");
        assert!(n[0].contains("20 mesh(es)"), "{}", n[0]);
        assert!(
            n[0].contains("link0.stl, package://p/link1.stl, package://p/link2.stl, ... (17 more)")
        );
        assert!(!n[0].contains("link3.stl"));
        assert!(
            n[0].ends_with("package folders searched: ws/src, other"),
            "{}",
            n[0]
        );
        assert!(!n[0].contains("--package-path"));
    }

    #[test]
    fn relative_and_unreadable_meshes() {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::write(tmp.path().join("a.stl"), "solid x\nendsolid x\n").unwrap();
        std::fs::write(tmp.path().join("b.dae"), "<COLLADA/>").unwrap();
        let path = tmp.path().join("r.urdf");
        let dir = tmp.path();
        assert!(resolve_mesh("a.stl", dir, &[]).unwrap().is_absolute());
        assert_eq!(resolve_mesh("b.dae", dir, &[]), Err(Dropped::Format));
        assert!(resolve_mesh("http://x/a.stl", dir, &[]).is_err());
        let text = URDF.replace("package://arm_description/meshes/l1.stl", "a.stl");
        let p = prepare_urdf(&path, &text, &LoadOptions::default()).unwrap();
        let abs = std::path::absolute(tmp.path().join("a.stl")).unwrap();
        assert!(
            p.text.contains(&format!("filename=\"{}\"", abs.display())),
            "{}",
            p.text
        );
        assert!(p.text.contains("scale=\"1 1 1\""));
        // Broken XML and a file without <robot> are errors.
        assert!(prepare_urdf(&path, "<robot><link></robot>", &LoadOptions::default()).is_err());
        assert!(prepare_urdf(&path, "<mujoco/>", &LoadOptions::default())
            .unwrap_err()
            .to_string()
            .contains("not a URDF"));
    }
}
