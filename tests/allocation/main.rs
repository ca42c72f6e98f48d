//! The allocation group: the tests that count heap allocations run in a binary of their
//! own, with the counting allocator of `tests/common/counting.rs` installed as the global
//! allocator: a control step allocates nothing, nor do the tree algorithms once their
//! workspace exists. The AVX2 and baseline copies of the per-step recursions (MuJoCo runs of
//! the binary) and the tree algorithms' timings (ignored) sit here too.

#[path = "../common/mod.rs"]
mod common;

mod control_allocation;
mod simd_copies;
mod tree_dynamics;

#[global_allocator]
static ALLOCATOR: common::counting::Counting = common::counting::Counting;
