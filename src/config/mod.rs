//! Configuration types: what scenario, gains and sweep files declare (serde, unknown keys
//! rejected). The bottom of the module graph: these types depend on nothing but the error
//! type; the domain modules above check them and `build()` the runtime objects.

pub(crate) mod arrays;
pub mod controller;
pub mod learning;
pub mod load;
pub(crate) mod locate;
pub mod plant;
pub mod reference;
pub mod scenario;
pub mod sweep;
pub mod uncertainty;
