//! Every file a model makes MuJoCo open, found and checked before MuJoCo runs: MuJoCo opens
//! an MJCF's includes, meshes, textures, height fields, skins and sub-models itself, so a FIFO
//! among them would block it for ever, a device would feed it without end, and an edited one
//! would go unnoticed by a resume. The scan reads the XML alone (no MuJoCo call) and also
//! counts bodies, joints and geoms, so that an oversized model is refused before MuJoCo
//! allocates it.
//!
//! Paths resolve as MuJoCo's XML reference says: an `<include file>` relative to the folder of
//! the main model file (nested includes too); a mesh, height field, skin or flexcomp file
//! through `<compiler meshdir>`, a texture file (and the six cube faces) through `texturedir`,
//! `assetdir` standing in for either when unset; an absolute file name as it is, else an
//! absolute folder joined with the name, else the main file's folder, the folder and the
//! name. `strippath="true"` keeps only the file names. The compiler settings are global (the
//! last one given counts), so the assets are resolved once the whole document is read. A
//! `<model file>` sub-model resolves against the main file's folder and is scanned as a model
//! of its own.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

use crate::util::error::{Error, Result};
use crate::util::fsguard::{self, MAX_BODIES, MAX_GEOMS, MAX_JOINTS, MAX_MODEL_BYTES};

/// Deepest nesting of includes and sub-models.
pub const MAX_INCLUDE_DEPTH: usize = 16;
/// Most files one model may name (includes and assets, each counted once).
pub const MAX_MODEL_FILES: usize = 10_000;

/// Bodies, joints and geoms a model declares (`<replicate>` copies multiplied in).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    pub bodies: u64,
    pub joints: u64,
    pub geoms: u64,
}

impl Counts {
    fn add(&mut self, o: Counts, times: u64) {
        self.bodies = self.bodies.saturating_add(o.bodies.saturating_mul(times));
        self.joints = self.joints.saturating_add(o.joints.saturating_mul(times));
        self.geoms = self.geoms.saturating_add(o.geoms.saturating_mul(times));
    }

    /// Refuses counts over the caps, naming `path` and `how` they were counted.
    pub fn check(&self, path: &Path, how: &str) -> Result<()> {
        for (n, max, what) in [
            (self.bodies, MAX_BODIES, "bodies"),
            (self.joints, MAX_JOINTS, "joints"),
            (self.geoms, MAX_GEOMS, "geoms"),
        ] {
            if n > max {
                return Err(Error::Model(format!(
                    "{}: {n} {what} ({how}); at most {max}",
                    path.display()
                )));
            }
        }
        Ok(())
    }
}

/// What a scan found.
#[derive(Debug, Clone, Default)]
pub(crate) struct ModelFiles {
    /// The existing files the model names besides itself, each once, in the order met. A
    /// named file that does not exist is left out: MuJoCo's own error names it (and a
    /// nominal model may leave out missing meshes).
    pub files: Vec<PathBuf>,
    /// Bytes of the model file and of every file in `files`.
    pub bytes: u64,
    pub counts: Counts,
    /// A file is not well-formed XML: the scan stopped there, and MuJoCo's parser, which
    /// stops at it too before opening any asset, gives the message with its line.
    pub malformed: bool,
}

/// Which compiler folder an asset's file resolves through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Dir {
    Mesh,
    Texture,
}

/// The context an element is read in: inside `<worldbody>` or not, and how many copies
/// the enclosing `<replicate>`s make.
#[derive(Debug, Clone, Copy)]
struct Frame {
    in_world: bool,
    copies: u64,
}

#[derive(Default)]
struct Scan {
    main: PathBuf,
    main_dir: PathBuf,
    /// Files already counted (resolved), for includes twice and assets named twice.
    seen: HashSet<PathBuf>,
    out: ModelFiles,
    assets: Vec<(Dir, String)>,
    submodels: Vec<String>,
    meshdir: Option<String>,
    texturedir: Option<String>,
    assetdir: Option<String>,
    strippath: bool,
    /// `<attach>` elements (copies counted).
    attaches: u64,
}

fn attr(e: &BytesStart, key: &str) -> Option<String> {
    e.attributes()
        .flatten()
        .find(|a| a.key.as_ref() == key.as_bytes())
        .and_then(|a| a.unescape_value().ok().map(|v| v.into_owned()))
}

/// Product of the whole numbers in `count` (`<replicate count>`, a composite's or
/// flexcomp's `count="a b c"`), refused unless each is a positive whole number.
fn count_product(path: &Path, el: &str, count: &str) -> Result<u64> {
    let mut p: u64 = 1;
    for w in count.split_whitespace() {
        match w.parse::<u64>() {
            Ok(n) if n > 0 => p = p.saturating_mul(n),
            _ => {
                return Err(Error::Model(format!(
                    "{}: <{el} count='{}'>: not positive whole numbers",
                    path.display(),
                    fsguard::clip(count, 60)
                )))
            }
        }
    }
    Ok(p)
}

impl Scan {
    fn new(main: &Path) -> Self {
        Scan {
            main: main.to_path_buf(),
            main_dir: main.parent().unwrap_or(Path::new("")).to_path_buf(),
            ..Default::default()
        }
    }

    /// Counts a file once: checked to be a regular file, its bytes added to the total.
    /// `false` when it was counted before.
    fn take(&mut self, path: &Path, what: &str) -> Result<bool> {
        let key = fsguard::resolve(path).unwrap_or_else(|_| path.to_path_buf());
        if !self.seen.insert(key) {
            return Ok(false);
        }
        if self.seen.len() > MAX_MODEL_FILES {
            return Err(Error::Model(format!(
                "{}: names more than {MAX_MODEL_FILES} files",
                self.main.display()
            )));
        }
        let size = fsguard::check_input(path, what, fsguard::MAX_MODEL_TOTAL_BYTES)?;
        self.out.bytes = self.out.bytes.saturating_add(size);
        if self.out.bytes > fsguard::MAX_MODEL_TOTAL_BYTES {
            return Err(Error::Model(format!(
                "{}: the model and the files it names hold more than the {} MiB limit ({} bytes \
                 up to {})",
                self.main.display(),
                fsguard::MAX_MODEL_TOTAL_BYTES >> 20,
                self.out.bytes,
                path.display()
            )));
        }
        Ok(true)
    }

    /// Reads one XML file (the main file, an include) with its elements in `base`.
    fn file(&mut self, path: &Path, depth: usize, base: Frame) -> Result<()> {
        let text = fsguard::read_input_text(path, "model file", MAX_MODEL_BYTES)?;
        let mut reader = Reader::from_str(&text);
        // The root element is dropped by MuJoCo (an include's) or is `<mujoco>`: its
        // children are read in `base`.
        let mut stack: Vec<Frame> = Vec::new();
        let mut root_done = false;
        loop {
            let Ok(ev) = reader.read_event() else {
                self.out.malformed = true;
                return Ok(());
            };
            if self.out.malformed {
                return Ok(());
            }
            match &ev {
                Event::Start(e) | Event::Empty(e) => {
                    let frame = match stack.last() {
                        None if !root_done => base,
                        cur => self.element(path, e, *cur.unwrap_or(&base), depth)?,
                    };
                    root_done = true;
                    if matches!(ev, Event::Start(_)) {
                        stack.push(frame);
                    }
                }
                Event::End(_) => {
                    stack.pop();
                }
                Event::Eof => break,
                _ => {}
            }
        }
        Ok(())
    }

    /// One element: counted, its files noted, its includes read; the frame its children
    /// are read in.
    fn element(&mut self, path: &Path, e: &BytesStart, cur: Frame, depth: usize) -> Result<Frame> {
        let name = String::from_utf8_lossy(e.local_name().as_ref()).into_owned();
        let one = Counts::default();
        match name.as_str() {
            "worldbody" => {
                return Ok(Frame {
                    in_world: true,
                    ..cur
                })
            }
            "replicate" if cur.in_world => {
                let n = count_product(path, "replicate", &attr(e, "count").unwrap_or_default())?;
                return Ok(Frame {
                    copies: cur.copies.saturating_mul(n),
                    ..cur
                });
            }
            "body" => self.count(Counts { bodies: 1, ..one }, 1, cur),
            "joint" | "freejoint" => self.count(Counts { joints: 1, ..one }, 1, cur),
            "geom" => self.count(Counts { geoms: 1, ..one }, 1, cur),
            // A generated grid of bodies, each with a geom and up to three joints.
            "composite" | "flexcomp" if cur.in_world => {
                let n = count_product(path, &name, &attr(e, "count").unwrap_or("1".into()))?;
                let each = Counts {
                    bodies: 1,
                    joints: 3,
                    geoms: 1,
                };
                self.count(each, n, cur);
            }
            "attach" if cur.in_world => self.attaches = self.attaches.saturating_add(cur.copies),
            "include" => self.include(path, e, cur, depth)?,
            "compiler" => {
                for (key, slot) in [
                    ("meshdir", &mut self.meshdir),
                    ("texturedir", &mut self.texturedir),
                    ("assetdir", &mut self.assetdir),
                ] {
                    if let Some(v) = attr(e, key) {
                        *slot = Some(v);
                    }
                }
                if let Some(v) = attr(e, "strippath") {
                    self.strippath = v.trim() == "true";
                }
            }
            "model" => self.submodels.extend(attr(e, "file")),
            _ => {}
        }
        let dir = match name.as_str() {
            "mesh" | "hfield" | "skin" | "flexcomp" => Some(Dir::Mesh),
            "texture" => Some(Dir::Texture),
            _ => None,
        };
        if let Some(dir) = dir {
            let keys: &[&str] = if dir == Dir::Texture {
                &[
                    "file",
                    "fileright",
                    "fileleft",
                    "fileup",
                    "filedown",
                    "filefront",
                    "fileback",
                ]
            } else {
                &["file"]
            };
            for k in keys {
                if let Some(f) = attr(e, k).filter(|f| !f.is_empty()) {
                    self.assets.push((dir, f));
                }
            }
        }
        Ok(cur)
    }

    /// Adds `n` of `c` (times the enclosing copies) when inside `<worldbody>`: a `<joint>`
    /// or `<geom>` of `<default>`, `<equality>` or `<tendon>` makes none.
    fn count(&mut self, c: Counts, n: u64, cur: Frame) {
        if cur.in_world {
            self.out.counts.add(c, n.saturating_mul(cur.copies));
        }
    }

    fn include(&mut self, path: &Path, e: &BytesStart, cur: Frame, depth: usize) -> Result<()> {
        let Some(file) = attr(e, "file") else {
            return Ok(());
        };
        if depth >= MAX_INCLUDE_DEPTH {
            return Err(Error::Model(format!(
                "{}: <include file='{}'> nests more than {MAX_INCLUDE_DEPTH} includes deep",
                path.display(),
                fsguard::clip(&file, 120)
            )));
        }
        let inc = self.main_dir.join(&file);
        if is_missing(&inc) {
            // MuJoCo names it.
            return Ok(());
        }
        if !self.take(&inc, "included file")? {
            return Err(Error::Model(format!(
                "{}: <include file='{}'>: {} is included twice (a file may be included once; \
                 is there an include cycle?)",
                path.display(),
                fsguard::clip(&file, 120),
                inc.display()
            )));
        }
        self.out.files.push(inc.clone());
        self.file(&inc, depth + 1, cur)
    }

    /// Where an asset's file name points.
    fn asset_path(&self, dir: Dir, file: &str) -> PathBuf {
        let name = if self.strippath {
            file.rsplit(['/', '\\']).next().unwrap_or(file)
        } else {
            file
        };
        if Path::new(name).is_absolute() {
            return PathBuf::from(name);
        }
        let folder = match dir {
            Dir::Mesh => self.meshdir.as_ref(),
            Dir::Texture => self.texturedir.as_ref(),
        }
        .or(self.assetdir.as_ref());
        match folder {
            Some(f) if Path::new(f).is_absolute() => Path::new(f).join(name),
            Some(f) => self.main_dir.join(f).join(name),
            None => self.main_dir.join(name),
        }
    }

    /// Resolves and checks the assets, then scans the sub-models.
    fn finish(mut self, depth: usize) -> Result<ModelFiles> {
        if self.out.malformed {
            return Ok(self.out);
        }
        let assets = std::mem::take(&mut self.assets);
        for (dir, file) in &assets {
            let p = self.asset_path(*dir, file);
            if !is_missing(&p) && self.take(&p, "model asset")? {
                self.out.files.push(p);
            }
        }
        let mut sub = Counts::default();
        for file in std::mem::take(&mut self.submodels) {
            let p = self.main_dir.join(&file);
            if is_missing(&p) || !self.take(&p, "sub-model")? {
                continue;
            }
            if depth >= MAX_INCLUDE_DEPTH {
                return Err(Error::Model(format!(
                    "{}: sub-models nest more than {MAX_INCLUDE_DEPTH} deep",
                    self.main.display()
                )));
            }
            self.out.files.push(p.clone());
            let m = scan_at(&p, depth + 1)?;
            sub.add(m.counts, 1);
            self.out.malformed |= m.malformed;
            for f in m.files {
                if self.take(&f, "model file")? {
                    self.out.files.push(f);
                }
            }
        }
        // Each attachment may bring any sub-model whole.
        self.out.counts.add(sub, self.attaches);
        Ok(self.out)
    }
}

/// Nothing is there (a dangling symbolic link included): left to MuJoCo's own error.
fn is_missing(p: &Path) -> bool {
    matches!(std::fs::metadata(p), Err(e) if e.kind() == std::io::ErrorKind::NotFound)
}

fn scan_at(path: &Path, depth: usize) -> Result<ModelFiles> {
    let mut s = Scan::new(path);
    s.take(path, "model")?;
    s.file(
        path,
        depth,
        Frame {
            in_world: false,
            copies: 1,
        },
    )?;
    s.finish(depth)
}

/// Scans the MJCF at `path`: every file it makes MuJoCo open is a regular file, together at
/// most [`fsguard::MAX_MODEL_TOTAL_BYTES`]; includes nest at most [`MAX_INCLUDE_DEPTH`]
/// deep, each file once (a cycle is refused); the counts are within the caps.
pub(crate) fn scan_mjcf(path: &Path) -> Result<ModelFiles> {
    let m = scan_at(path, 0)?;
    if !m.malformed {
        m.counts
            .check(path, "as declared, <replicate> copies included")?;
    }
    Ok(m)
}

/// The files a model (MJCF or URDF, by its extension) makes MuJoCo open besides itself: an
/// MJCF's includes and assets, a URDF's resolved meshes. For the resume fingerprint and the
/// inputs an output may not overwrite.
pub fn model_files(path: &Path, load: &super::urdf_files::LoadOptions) -> Result<Vec<PathBuf>> {
    let is_urdf = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("urdf") || e.eq_ignore_ascii_case("xacro"));
    if is_urdf {
        let text = fsguard::read_input_text(path, "model", MAX_MODEL_BYTES)?;
        Ok(super::urdf_files::prepare_urdf(path, &text, load)?.files)
    } else {
        Ok(scan_mjcf(path)?.files)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn includes_and_assets_resolve_as_mujoco_resolves_them() {
        let d = tempfile::tempdir().unwrap();
        let dir = d.path();
        // The nested include names its file relative to the main file's folder.
        write(
            dir,
            "parts/a.xml",
            r#"<x><include file="parts/b.xml"/></x>"#,
        );
        write(
            dir,
            "parts/b.xml",
            r#"<x><compiler meshdir="meshes" texturedir="/abs/tex"/></x>"#,
        );
        write(dir, "meshes/m.stl", "solid\n");
        write(dir, "hf.png", "png");
        let main = write(
            dir,
            "arm.xml",
            r#"<mujoco><include file="parts/a.xml"/>
               <asset><mesh file="m.stl"/><texture fileup="up.png"/>
               <hfield file="../hf.png"/><mesh file="missing.stl"/></asset>
               <worldbody><body><joint/><geom/></body></worldbody></mujoco>"#,
        );
        let s = scan_mjcf(&main).unwrap();
        let names: Vec<String> = s
            .files
            .iter()
            .map(|f| f.strip_prefix(dir).unwrap().display().to_string())
            .collect();
        // The height field goes through meshdir too; the texture's absolute folder does not
        // exist; the missing mesh is left to MuJoCo.
        assert_eq!(
            names,
            [
                "parts/a.xml",
                "parts/b.xml",
                "meshes/m.stl",
                "meshes/../hf.png"
            ]
        );
        assert_eq!(
            s.counts,
            Counts {
                bodies: 1,
                joints: 1,
                geoms: 1
            }
        );
        let total: u64 = std::iter::once(&main)
            .chain(&s.files)
            .map(|f| std::fs::metadata(f).unwrap().len())
            .sum();
        assert_eq!(s.bytes, total);
    }

    #[test]
    fn cycles_depth_replicates_and_strippath() {
        let d = tempfile::tempdir().unwrap();
        let dir = d.path();
        write(dir, "a.xml", r#"<x><include file="b.xml"/></x>"#);
        write(dir, "b.xml", r#"<x><include file="a.xml"/></x>"#);
        let main = write(dir, "m.xml", r#"<mujoco><include file="a.xml"/></mujoco>"#);
        let e = scan_mjcf(&main).unwrap_err().to_string();
        assert!(e.contains("included twice"), "{e}");
        // The main file including itself.
        let own = write(
            dir,
            "own.xml",
            r#"<mujoco><include file="own.xml"/></mujoco>"#,
        );
        assert!(scan_mjcf(&own).is_err());
        // Nested replicates multiply; defaults are not counted.
        let rep = write(
            dir,
            "rep.xml",
            r#"<mujoco><default><geom/></default><worldbody>
               <replicate count="40"><replicate count="30"><body><geom/></body></replicate>
               </replicate></worldbody></mujoco>"#,
        );
        let e = scan_mjcf(&rep).unwrap_err().to_string();
        assert!(
            e.contains("1200 bodies") && e.contains("at most 1024"),
            "{e}"
        );
        let bad = write(
            dir,
            "bad.xml",
            r#"<mujoco><worldbody><replicate count="-3"/></worldbody></mujoco>"#,
        );
        assert!(scan_mjcf(&bad).is_err());
        // Malformed XML stops the scan, for MuJoCo's message.
        let broken = write(dir, "broken.xml", "<mujoco><worldbody><body></mujoco>");
        assert!(scan_mjcf(&broken).unwrap().malformed);
        // strippath keeps the file name only.
        write(dir, "s.stl", "solid\n");
        let strip = write(
            dir,
            "strip.xml",
            r#"<mujoco><compiler strippath="true"/><asset><mesh file="/elsewhere/s.stl"/></asset></mujoco>"#,
        );
        assert_eq!(scan_mjcf(&strip).unwrap().files, [dir.join("s.stl")]);
        // Deep nesting.
        for i in 0..20 {
            write(
                dir,
                &format!("n{i}.xml"),
                &format!(r#"<x><include file="n{}.xml"/></x>"#, i + 1),
            );
        }
        let deep = write(
            dir,
            "deep.xml",
            r#"<mujoco><include file="n0.xml"/></mujoco>"#,
        );
        let e = scan_mjcf(&deep).unwrap_err().to_string();
        assert!(e.contains("16 includes deep"), "{e}");
    }
}
