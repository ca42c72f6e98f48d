//! The core group: tests of the MuJoCo-free core (the tree dynamics against the serial
//! chain, the identities between its algorithms). It builds and runs with
//! `--no-default-features` (`scripts/test-core.sh` checks that no MuJoCo library is linked).

#[path = "../common/mod.rs"]
mod common;

mod tree_dynamics;
