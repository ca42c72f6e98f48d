//! The closed loop: the [`Plant`] interface, one run of a controller against a plant
//! ([`simulate`]) with its log, the sampled-data layer (delay, quantised sensors), the
//! disturbances, the iteration cost and the tracking metrics. MuJoCo-free.

mod cost;
pub mod disturbance;
pub mod metrics;
mod plant;
pub mod sampling;
mod simulation;

pub use cost::IterationCost;
pub use plant::{Plant, State};
pub use simulation::*;
