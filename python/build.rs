//! Links the MuJoCo library of PyPI's `mujoco==3.17.0` wheel (found by build_backend.py in
//! the build environment) and records an rpath to it relative to the installed module:
//! `site-packages/cobot_track/_core*.so` finds `site-packages/mujoco/libmujoco.so.3.17.0`.
fn main() {
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo:rustc-cdylib-link-arg=-Wl,-rpath,$ORIGIN/../mujoco");
}
