//! The options a user sets, named in the library's messages by what they are. The front end
//! that shows a message supplies the words: the command line installs its flag spelling
//! ([`spell_options_with`]), Python its arguments'. Without one, an option reads as its
//! name in the library's options structs (`joint_map`). The library itself names no flag.

use std::fmt;
use std::sync::OnceLock;

/// An option a message names: what to pass, what was given, what to leave out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Opt {
    Force,
    Resume,
    Threads,
    Fps,
    Width,
    Height,
    Controller,
    JointMap,
    Joints,
    Plant,
    Mujoco,
    States,
    Armature,
    Pareto,
    Budget,
    Seeds,
    Samples,
    Plants,
    PackagePath,
    Iterations,
    Shard,
    Scheme,
    Schemes,
    Arms,
    HeldOut,
    Kappa,
    Update,
    From,
    Dim,
    Sigma0,
    Population,
    Initial,
    KeepCurrent,
}

impl Opt {
    /// The option's name in the library's own terms (the field of its options struct).
    pub fn name(self) -> &'static str {
        match self {
            Opt::Force => "force",
            Opt::Resume => "resume",
            Opt::Threads => "threads",
            Opt::Fps => "fps",
            Opt::Width => "width",
            Opt::Height => "height",
            Opt::Controller => "controller",
            Opt::JointMap => "joint_map",
            Opt::Joints => "joints",
            Opt::Plant => "plant",
            Opt::Mujoco => "mujoco",
            Opt::States => "states",
            Opt::Armature => "armature",
            Opt::Pareto => "pareto",
            Opt::Budget => "budget",
            Opt::Seeds => "seeds",
            Opt::Samples => "samples",
            Opt::Plants => "plants",
            Opt::PackagePath => "package_path",
            Opt::Iterations => "iterations",
            Opt::Shard => "shard",
            Opt::Scheme => "scheme",
            Opt::Schemes => "schemes",
            Opt::Arms => "arms",
            Opt::HeldOut => "held_out",
            Opt::Kappa => "kappa",
            Opt::Update => "update",
            Opt::From => "from",
            Opt::Dim => "dim",
            Opt::Sigma0 => "sigma0",
            Opt::Population => "population",
            Opt::Initial => "initial",
            Opt::KeepCurrent => "keep_current",
        }
    }
}

static SPELLING: OnceLock<fn(Opt) -> String> = OnceLock::new();

/// How this process's messages spell options, set once by the front end before its first
/// message (later calls change nothing).
pub fn spell_options_with(spell: fn(Opt) -> String) {
    let _ = SPELLING.set(spell);
}

impl fmt::Display for Opt {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match SPELLING.get() {
            Some(spell) => f.write_str(&spell(*self)),
            None => f.write_str(self.name()),
        }
    }
}

/// For the library's own tests of hints that name an option: the command line's spelling
/// (`--package-path`), installed for the test process.
#[cfg(test)]
pub(crate) fn spell_as_flags_in_tests() {
    spell_options_with(|o| format!("--{}", o.name().replace('_', "-")));
}
