//! The science on top of runs: the paper's claims, verdicts with paired statistics, held-out
//! plants, baselines, stability margins, and the golden-file check.

pub mod baselines;
pub mod claims;
pub mod golden;
pub mod holdout;
pub mod margins;
pub mod verdicts;
