//! Adds an rpath to the MuJoCo library unpacked by scripts/setup.sh, so the binary, tests,
//! benches and examples run without LD_LIBRARY_PATH; records the git commit when known.
fn main() {
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    // Without the `mujoco` feature the core links neither MuJoCo nor OSMesa.
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_some() {
        if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
            println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
        }
        // The offscreen renderer (src/sim/render/) draws on a software OpenGL context (OSMesa).
        println!("cargo:rustc-link-lib=OSMesa");
    }
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/refs/heads");
    let commit = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok());
    if let Some(c) = commit {
        println!("cargo:rustc-env=COBOT_TRACK_GIT_COMMIT={}", c.trim());
    }
}
