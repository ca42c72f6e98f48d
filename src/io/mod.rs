//! Model files on disk, read without MuJoCo: every file an MJCF model or a URDF opens
//! (includes, meshes, textures), found, type-checked and bounded before any parser runs.

pub mod mjcf_files;
pub mod urdf_files;
