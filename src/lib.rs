//! cobot-track: test robot-arm trajectory-tracking controllers against MuJoCo.
//!
//! The controllers ([`control`]) know only a nominal model ([`dynamics`]); the true plant is
//! MuJoCo running a perturbed model ([`plant`]). Only the plant (and the renderer) touch
//! MuJoCo. A [`scenario`] file declares the plant, the nominal model, the [`reference`] and
//! the controllers; [`run`] closes the loop and [`metrics`] scores it.

pub mod check;
pub mod claims;
pub mod control;
pub mod dynamics;
pub mod error;
pub mod figures;
pub mod learn;
pub mod metrics;
pub mod output;
pub mod plant;
pub mod reference;
pub mod render;
pub mod report;
pub mod run;
pub mod scenario;
pub mod sweep;
pub mod tune;

pub use error::{Error, Result};
