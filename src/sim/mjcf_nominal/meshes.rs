//! Mesh assets whose files are missing: their inertia is checked and the model is compiled
//! without them.

use std::path::{Path, PathBuf};

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_editing::MjtInertiaFromGeom;

use crate::util::error::{Error, Result};

/// A mesh asset whose file is not there.
struct MissingMesh {
    name: String,
    file: PathBuf,
}

/// The name geoms use for a mesh asset: its name, or its file's stem when it has none.
fn mesh_key(file: &str, name: &str) -> String {
    if name.is_empty() {
        Path::new(file)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    } else {
        name.to_string()
    }
}

/// The mesh assets of a specification whose files do not exist.
fn missing_meshes(spec: &MjSpec, path: &Path) -> Vec<MissingMesh> {
    let base = path.parent().unwrap_or(Path::new("")).to_path_buf();
    let meshdir = PathBuf::from(spec.compiler().meshdir());
    let dir = if meshdir.is_absolute() {
        meshdir
    } else {
        base.join(meshdir)
    };
    let mut out = Vec::new();
    for mesh in spec.mesh_iter() {
        let file = mesh.file();
        if file.is_empty() {
            continue;
        }
        let full = if Path::new(file).is_absolute() {
            PathBuf::from(file)
        } else {
            dir.join(file)
        };
        if full.exists() {
            continue;
        }
        out.push(MissingMesh {
            name: mesh_key(file, mesh.name()),
            file: full,
        });
    }
    out
}

/// Refuses a body whose mass and inertia would come from a geom of a missing mesh.
fn check_mesh_inertia(spec: &MjSpec, missing: &[MissingMesh], path: &Path) -> Result<()> {
    let compiler = spec.compiler();
    let from_geom = compiler.inertiafromgeom();
    let [lo, hi] = *compiler.inertiagrouprange();
    // The world's mass moves nothing.
    for body in spec.body_iter().filter(|b| b.name() != "world") {
        let counts = match from_geom {
            MjtInertiaFromGeom::mjINERTIAFROMGEOM_TRUE => true,
            MjtInertiaFromGeom::mjINERTIAFROMGEOM_AUTO => !body.explicitinertial(),
            _ => false,
        };
        if !counts {
            continue;
        }
        for geom in body.geom_iter(false) {
            let Some(mm) = missing.iter().find(|mm| mm.name == geom.meshname()) else {
                continue;
            };
            if (lo..=hi).contains(&geom.group()) {
                return Err(Error::Model(format!(
                    "{}: body '{}' takes its mass and inertia from its geoms, and geom '{}' is the \
                     mesh '{}' whose file {} is missing; put the mesh file there, or give body '{}' \
                     an explicit <inertial>",
                    path.display(),
                    body.name(),
                    geom.name(),
                    mm.name,
                    mm.file.display(),
                    body.name()
                )));
            }
        }
    }
    Ok(())
}

/// The model compiled without its missing meshes and their geoms, when none of them gives a
/// body its inertia; `None` when no mesh file is missing (the load failed for another
/// reason) or the file does not parse.
pub(super) fn without_missing_meshes(path: &Path) -> Result<Option<(MjModel, String)>> {
    let Ok(mut spec) = MjSpec::from_xml(path) else {
        return Ok(None);
    };
    let missing = missing_meshes(&spec, path);
    if missing.is_empty() {
        return Ok(None);
    }
    check_mesh_inertia(&spec, &missing, path)?;
    let is_missing = |name: &str| missing.iter().any(|mm| mm.name == name);
    let mut geoms = 0usize;
    while let Some(g) = spec.geom_iter_mut().find(|g| is_missing(g.meshname())) {
        // SAFETY: the handle is dropped right after the deletion; the iteration restarts.
        unsafe { g.delete() }.map_err(|e| Error::Model(format!("{}: {e}", path.display())))?;
        geoms += 1;
    }
    while let Some(mesh) = spec
        .mesh_iter_mut()
        .find(|mm| is_missing(&mesh_key(mm.file(), mm.name())))
    {
        // SAFETY: as above.
        unsafe { mesh.delete() }.map_err(|e| Error::Model(format!("{}: {e}", path.display())))?;
    }
    let model = spec.compile().map_err(|e| Error::MujocoLoad {
        path: path.to_path_buf(),
        message: format!("{e} (after removing the geoms of the missing mesh files)"),
    })?;
    let files: Vec<String> = missing
        .iter()
        .map(|mm| mm.file.display().to_string())
        .collect();
    let notice = format!(
        "{} mesh file(s) missing ({}): their {geoms} geom(s) were left out of the nominal model; \
         no body takes its inertia from them",
        missing.len(),
        crate::util::fsguard::clip(&files.join(", "), 300)
    );
    Ok(Some((model, notice)))
}
