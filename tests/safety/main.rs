//! The safety group: the data-safety suite (one module per class under `data_safety/`), the
//! fuzz suites, the caps on a model's size, divergence and the soak. One test binary, so
//! MuJoCo is linked once.
#![cfg(feature = "mujoco")]

#[path = "../common/mod.rs"]
mod common;

mod data_safety;
mod divergence;
mod fuzz_models;
mod fuzz_scenarios;
mod fuzz_state_files;
mod model_limits;
mod soak;
