//! The plant group: the nominal dynamics against MuJoCo, the plant and its perturbations,
//! the renderer, the MJCF and URDF nominals and closed-loop runs, mostly in process through
//! the library. One test binary, so MuJoCo is linked once.
#![cfg(feature = "mujoco")]

#[path = "../common/mod.rs"]
mod common;

mod arm_gripper;
mod bad_nominal;
mod bound;
mod closed_loop;
mod dynamics;
mod mjcf_nominal;
mod plant;
mod render;
mod sampled_data;
mod tree_dynamics;
mod uncertainty;
mod urdf_packages;
