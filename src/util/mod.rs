//! The foundation: typed errors, number checks and formatting, seeds, atomic and guarded
//! file output, the options messages name, and statistics. Uses nothing else of the crate.

pub mod core_error;
pub mod error;
pub mod fsguard;
pub mod opt;
pub mod output;
pub mod seeds;
pub mod stats;
pub mod validate;
