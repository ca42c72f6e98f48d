//! cobot-track: test robot-arm trajectory-tracking controllers against MuJoCo.
//!
//! The controllers ([`control`]) know only a nominal model ([`dynamics`]); the true plant is
//! MuJoCo running a perturbed model (`sim`, feature `mujoco`). Only `sim` touches MuJoCo.
//!
//! The folders are the layers, each using only those below it (`tests/architecture.rs`
//! reads a file's layer from its path):
//!
//! ```text
//! src/
//!   lib.rs          the facade: layers below, the printing macros
//!   util/           foundation: error (typed), validate, seeds, output (atomic, staging), fsguard (never lose a user's file), stats
//!   config/         configuration: what files declare (serde, deny_unknown_fields)
//!   dynamics/       core: the nominal model (Dynamics; TwoLink; the body tree: CRBA, RNEA, C; URDF reader)
//!   reference/      core: Trajectory; step, sine, sum of sines, quintic, waypoints
//!   control/        core: Controller; Pd, Pdr (PDRF), ComputedTorque, the bound, external processes
//!   closed_loop/    core: the Plant trait, simulate, Observer and RunLog, sampled data, disturbances, metrics
//!   tune/           core: extremum seeking, SPSA, CMA-ES, Bayesian optimisation, dither sets
//!   io/             model files: every file an MJCF or URDF opens, found and bounded (no MuJoCo)
//!   sim/            MuJoCo: the perturbed plant, inventory, uncertainty, MJCF nominal, the renderer
//!   scenario/       domain: a checked scenario, the one way a command closes the loop
//!   learning/       domain: learning iteration by iteration, checkpoints
//!   sweep/          domain: Monte-Carlo samples, parallel runs, CSV and summaries
//!   study/          domain: claims, verdicts (paired statistics), held-out plants, baselines, margins, golden
//!   present/        presentation: tables, figures, report
//!   pipeline/       every command as a library call
//!   bin/cobot-track/ the command line (`main, args, dispatch, errors`)
//! ```
//!
//! With `default-features = false` the core alone builds and tests, with no MuJoCo library
//! present: the same PDR law and extremum-seeking tuner can then run inside a user's own
//! control loop on a real arm.

// Without the `mujoco` feature the crate-internal helpers that only the simulator's layers
// call (seeds of the plant's streams, the staging of outputs, config checks of the plant)
// are compiled but unused; they are not part of the core's API.
#![cfg_attr(not(feature = "mujoco"), allow(dead_code))]

/// `println!` that never panics: with stdout closed (`cobot-track run .. | head -1`) the line
/// is dropped and the command goes on to write its results, instead of a panic that loses
/// the run. Every line the library prints goes through these four.
#[macro_export]
macro_rules! outln {
    ($($t:tt)*) => {{
        use ::std::io::Write as _;
        let _ = ::std::writeln!(::std::io::stdout(), $($t)*);
    }};
}

/// `print!` that never panics (see [`outln!`]).
#[macro_export]
macro_rules! out {
    ($($t:tt)*) => {{
        use ::std::io::Write as _;
        let _ = ::std::write!(::std::io::stdout(), $($t)*);
    }};
}

/// `eprintln!` that never panics: a closed stderr drops notes and messages, never the run
/// or the clean-up of its staging (see [`outln!`]).
#[macro_export]
macro_rules! errln {
    ($($t:tt)*) => {{
        use ::std::io::Write as _;
        let _ = ::std::writeln!(::std::io::stderr(), $($t)*);
    }};
}

/// `eprint!` that never panics (see [`errln!`]).
#[macro_export]
macro_rules! errp {
    ($($t:tt)*) => {{
        use ::std::io::Write as _;
        let _ = ::std::write!(::std::io::stderr(), $($t)*);
    }};
}

// Foundation and configuration.
pub mod config;
pub mod util;

// The core: builds without MuJoCo.
pub mod closed_loop;
pub mod control;
pub mod dynamics;
pub mod reference;
pub mod tune;

// On MuJoCo (feature `mujoco`): files, the simulator, the domain, presentation, commands.
#[cfg(feature = "mujoco")]
pub mod io;
#[cfg(feature = "mujoco")]
pub mod learning;
#[cfg(feature = "mujoco")]
pub mod pipeline;
#[cfg(feature = "mujoco")]
pub mod present;
#[cfg(feature = "mujoco")]
pub mod scenario;
#[cfg(feature = "mujoco")]
pub mod sim;
#[cfg(feature = "mujoco")]
pub mod study;
#[cfg(feature = "mujoco")]
pub mod sweep;

pub use util::error::{Error, Result};

/// What running PDR and a tuner in one's own control loop needs, in one import (the core:
/// no MuJoCo). `examples/hardware_loop.rs` uses nothing else.
pub mod prelude {
    pub use crate::closed_loop::IterationCost;
    pub use crate::config::controller::FeedbackGains;
    pub use crate::config::learning::{EsConfig, Scheme};
    pub use crate::control::{
        ComputedTorque, Controller, Pd, Pdr, RobustBound, Sample, UncertaintyBound,
    };
    pub use crate::dynamics::{
        Dynamics, Nominal, NominalData, TreeData, TreeModel, TwoLink, UrdfModel,
    };
    pub use crate::reference::{Sines, Step, Trajectory, Waypoints};
    /// The nominal model of a compiled MJCF file (MuJoCo reads it).
    #[cfg(feature = "mujoco")]
    pub use crate::sim::read_nominal;
    pub use crate::tune::{ExtremumSeeking, Tuner};
    pub use crate::util::error::{Error, Result};
}
