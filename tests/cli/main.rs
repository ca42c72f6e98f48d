//! The cli group: the tests that drive the `cobot-track` binary end to end (every command,
//! bad inputs, external controllers, check and report, sweeps, learning and tuners, the main
//! job). One test binary, so MuJoCo is linked once.
#![cfg(feature = "mujoco")]

#[path = "../common/mod.rs"]
mod common;

mod bad_inputs;
mod cli_check_report;
mod cli_model;
mod cli_run;
mod example;
mod external;
mod heldout;
mod learner;
mod learning;
mod learning_effort;
mod learning_many;
mod reproduce;
mod sweep;
mod tuners;
