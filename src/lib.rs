//! cobot-track: test robot-arm trajectory-tracking controllers against MuJoCo.
//!
//! The controllers ([`control`]) know only a nominal model ([`dynamics`]); the true plant is
//! MuJoCo running a perturbed model ([`plant`]). Only the plant and the renderer touch
//! MuJoCo.
//!
//! The module graph is layered, each layer using only those below it:
//!
//! | layer | modules |
//! |---|---|
//! | foundation | [`error`], [`validate`], [`seeds`], [`output`], [`fsguard`] |
//! | configuration | [`config`]: what scenario, gains and sweep files declare |
//! | core (builds without MuJoCo) | [`dynamics`], [`control`], [`reference`], [`run`], [`metrics`], [`stats`], [`tune`], [`plant`]'s trait |
//! | domain on MuJoCo (feature `mujoco`) | [`plant`]'s MuJoCo plant and inventory, [`scenario`], [`learn`], [`holdout`], [`sweep`], [`claims`], [`verdicts`], [`baselines`], [`margins`], [`check`] |
//! | presentation | [`tables`], [`figures`], [`report`], [`render`] |
//! | pipeline | [`pipeline`]: every command as a library call |
//!
//! With `default-features = false` the core alone builds and tests, with no MuJoCo library
//! present: the same PDR law and extremum-seeking tuner can then run inside a user's own
//! control loop on a real arm.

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

pub mod config;
pub mod control;
pub mod dynamics;
pub mod error;
pub mod fsguard;
pub mod metrics;
pub mod output;
pub mod plant;
pub mod reference;
pub mod run;
pub mod seeds;
pub mod stats;
pub mod tune;
pub mod validate;

#[cfg(feature = "mujoco")]
pub mod baselines;
#[cfg(feature = "mujoco")]
pub mod check;
#[cfg(feature = "mujoco")]
pub mod claims;
#[cfg(feature = "mujoco")]
pub mod figures;
#[cfg(feature = "mujoco")]
pub mod holdout;
#[cfg(feature = "mujoco")]
pub mod learn;
#[cfg(feature = "mujoco")]
pub mod margins;
#[cfg(feature = "mujoco")]
pub mod pipeline;
#[cfg(feature = "mujoco")]
pub mod render;
#[cfg(feature = "mujoco")]
pub mod report;
#[cfg(feature = "mujoco")]
pub mod scenario;
#[cfg(feature = "mujoco")]
pub mod sweep;
#[cfg(feature = "mujoco")]
pub mod tables;
#[cfg(feature = "mujoco")]
pub mod verdicts;

pub use error::{Error, Result};
