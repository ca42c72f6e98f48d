//! Set-up shared by the learning and tuner tests: a learner from a scenario, learning to a
//! count, the paper's learning scenario made short, and the straight-versus-resumed pair the
//! checkpoint tests compare.

use std::path::{Path, PathBuf};

use crate::common::root;
use cobot_track::learning::{Checkpoint, Learner};
use cobot_track::scenario::ScenarioConfig;

pub(crate) fn learner_from(cfg: &ScenarioConfig, dir: &Path) -> Learner {
    Learner::new(cfg.build(dir).unwrap()).unwrap()
}

/// Steps `l` until it has run `total` iterations or its stopping rule fires.
pub(crate) fn learn_all(l: &mut Learner, total: u64) {
    while l.done() < total && !l.should_stop() {
        l.step().unwrap();
    }
}

/// The scenario `rel` (from the repository's root) with `iterations` iterations of `tf`
/// seconds and no steady-state window.
pub(crate) fn shortened(rel: &str, iterations: u64, tf: f64) -> (ScenarioConfig, PathBuf) {
    let (mut cfg, dir) = ScenarioConfig::load(&root(rel)).unwrap();
    cfg.duration = tf;
    cfg.metrics.steady_state_window = None;
    cfg.learning.as_mut().unwrap().iterations = iterations;
    (cfg, dir)
}

/// One learning of `cfg` run straight to `total` iterations, and one cut after `cut`, its
/// checkpoint taken through JSON (as a checkpoint file carries it) and resumed to `total`.
pub(crate) struct Resumed {
    pub straight: Learner,
    pub resumed: Learner,
    /// The checkpoint at the cut, as it was written.
    pub checkpoint: Checkpoint,
    /// Its JSON text.
    pub text: String,
}

pub(crate) fn straight_and_resumed(
    cfg: &ScenarioConfig,
    dir: &Path,
    cut: u64,
    total: u64,
) -> Resumed {
    let mut straight = learner_from(cfg, dir);
    while straight.done() < total {
        straight.step().unwrap();
    }
    let mut first = learner_from(cfg, dir);
    while first.done() < cut {
        first.step().unwrap();
    }
    let checkpoint = first.checkpoint();
    let text = serde_json::to_string(&checkpoint).unwrap();
    drop(first);
    let mut resumed = learner_from(cfg, dir);
    resumed
        .restore(serde_json::from_str(&text).unwrap())
        .unwrap();
    while resumed.done() < total {
        resumed.step().unwrap();
    }
    Resumed {
        straight,
        resumed,
        checkpoint,
        text,
    }
}
