//! Everything that runs MuJoCo (feature `mujoco`): the perturbed plant the controllers are
//! tested against, its inventory and uncertainty bookkeeping, the MJCF nominal reader and
//! the renderer. With the file readers of [`crate::io`], the only code that opens MuJoCo.

mod arm;
pub mod inventory;
pub mod mjcf_nominal;
mod plant;
pub mod render;
pub mod uncertainty;

pub use crate::closed_loop::{Plant, State};
pub use crate::config::plant as config;
pub use crate::config::plant::{Integrator, PerturbationConfig, PlantConfig};
pub use mjcf_nominal::{
    mjcf_nominal, mjcf_nominal_with, read_nominal, read_nominal_with, MjcfNominal, NominalFile,
    NominalFormat,
};
pub use plant::{
    integrator_name, mujoco_dynamics, mujoco_version, FileValues, MujocoDynamics, MujocoPlant,
    MujocoReference,
};
