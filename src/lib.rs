//! cobot-track: test robot-arm trajectory-tracking controllers against MuJoCo.
//!
//! The controllers know only a nominal model ([`dynamics`]); the true plant is MuJoCo running
//! a perturbed model ([`plant`]). Only the plant (and the renderer) touch MuJoCo.

pub mod dynamics;
pub mod error;
pub mod plant;

pub use error::{Error, Result};
