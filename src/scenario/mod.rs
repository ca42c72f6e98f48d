//! A built scenario: the plant, the nominal model, the reference and the controllers of a
//! scenario file, checked and ready to run. Paths resolve relative to the scenario file.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::closed_loop::metrics::{joint_metrics, JointMetrics};
use crate::closed_loop::{
    simulate, Divergence, JointUnit, Observer, RunLog, RunOptions, RunOutcome,
};
use crate::config::controller::DerivedRecord;
use crate::control::Controller;
use crate::dynamics::pairing::Pairing;
use crate::dynamics::{JointKind, Nominal, UrdfModel};
use crate::reference::Trajectory;
use crate::sim::{MujocoPlant, Plant};
use crate::util::error::{Error, Result};
use crate::util::validate::config as cfg;

pub use crate::config::scenario::{
    ArmConfig, InitialConfig, JointPair, MetricsConfig, NominalConfig, NominalKind, Provenance,
    ScenarioConfig,
};

/// Most control steps in one run (a log row each).
pub const MAX_CONTROL_STEPS: u64 = 10_000_000;
/// Most physics steps in one run.
pub const MAX_PHYSICS_STEPS: u64 = 1_000_000_000;
/// Most bytes of one run's log ([`RunLog::bytes`]): 4 GiB, which a 7-joint arm reaches at
/// 10 million control steps (3.6 GB); a 256-joint model gets about 350,000 steps.
pub const MAX_LOG_BYTES: u64 = 4 << 30;

mod build;
mod pairing;
mod prints;

pub use pairing::{pair_tables, pair_with_plant};
pub use prints::{combined_print, describe_change, input_prints, InputPrint};

/// A built scenario, ready to run.
pub struct Scenario {
    /// The configuration with every default filled in.
    pub config: ScenarioConfig,
    /// Folder of the scenario file (paths are relative to it).
    pub dir: PathBuf,
    pub plant: MujocoPlant,
    /// The nominal model reduced to the controlled joints.
    pub chain: UrdfModel,
    /// How the nominal joints were paired with the plant's.
    pub pairing: Pairing,
    pub nominal: Arc<Nominal>,
    pub reference: Box<dyn Trajectory>,
    pub controllers: Vec<(String, Box<dyn Controller>)>,
    /// The ranges `bound = "derived"` covers, from the scenario's `[uncertainty]` (or, for a
    /// derived bound without one, its `[sweep]`); `None` when it declares neither use.
    pub derived: Option<DerivedRecord>,
    pub options: RunOptions,
    pub ss_window: f64,
    /// Warnings about how the scenario was read (a bandwidth rule's light joints), printed on
    /// stderr when it is loaded and kept in the run's inventory notices.
    pub notes: Vec<String>,
}

/// The result of one controller's run.
#[derive(Debug, Clone)]
pub struct ControllerRun {
    pub name: String,
    pub log: RunLog,
    pub diverged: Option<Divergence>,
    /// MuJoCo warnings that did not stop the run, with their times.
    pub warnings: Vec<crate::closed_loop::SimWarning>,
    pub metrics: Vec<JointMetrics>,
}

/// `key: ` before a configuration error's message.
fn prefix_error(key: &str, e: Error) -> Error {
    e.map_config(|m| format!("{key}: {m}"))
}

impl Scenario {
    /// Loads and builds a scenario file.
    pub fn from_file(path: &Path) -> Result<Self> {
        Self::from_file_with(path, &crate::io::urdf_files::LoadOptions::default())
    }

    /// [`Scenario::from_file`], its model files loaded with `load`.
    pub(crate) fn from_file_with(
        path: &Path,
        load: &crate::io::urdf_files::LoadOptions,
    ) -> Result<Self> {
        let (mut c, dir) = ScenarioConfig::load(path)?;
        c.load = load.clone();
        c.build(&dir)
            .map_err(|e| e.map_config(|m| format!("{}: {m}", path.display())))
    }

    /// Index of the controller named `name`.
    pub fn controller_index(&self, name: &str) -> Option<usize> {
        self.controllers.iter().position(|(n, _)| n == name)
    }

    /// Unit of each joint, from the nominal model's joint types.
    pub fn units(&self) -> Vec<JointUnit> {
        self.chain
            .bodies
            .iter()
            .map(|b| match b.kind {
                JointKind::Revolute => JointUnit::Angle,
                JointKind::Prismatic => JointUnit::Length,
            })
            .collect()
    }

    /// Control steps of one run.
    pub fn steps(&self) -> usize {
        crate::closed_loop::step_count(self.options.duration, self.plant.control_period())
    }

    /// Runs controller `k` once from the initial state (the plant is reset first), feeding
    /// every control step to `obs`. The one way every command closes the loop.
    pub fn simulate(&mut self, k: usize, obs: &mut dyn Observer) -> Result<RunOutcome> {
        let (_, ctrl) = &mut self.controllers[k];
        simulate(
            &mut self.plant,
            ctrl.as_mut(),
            self.reference.as_ref(),
            &self.options,
            obs,
        )
    }

    /// Runs controller `k` with a full log and scores it.
    pub fn run_controller(&mut self, k: usize) -> Result<ControllerRun> {
        let (name, mut ctrl) = self.controllers.remove(k);
        let run = self.run_with(&name, ctrl.as_mut());
        self.controllers.insert(k, (name, ctrl));
        run
    }

    /// Runs any controller, the scenario's own or a user's (named `name` in the result), on
    /// this scenario's plant with its settings (duration, initial state, reference, noise,
    /// disturbances, divergence detection), with a full log, and scores it.
    pub fn run_with(&mut self, name: &str, ctrl: &mut dyn Controller) -> Result<ControllerRun> {
        let mut log = RunLog::try_with_capacity(self.plant.dof(), self.steps())?;
        log.units = self.units();
        let outcome = simulate(
            &mut self.plant,
            ctrl,
            self.reference.as_ref(),
            &self.options,
            &mut log,
        )?;
        let step = self.reference.step_info();
        let mut metrics = joint_metrics(
            &log,
            self.plant.control_period(),
            self.ss_window,
            step.as_ref(),
        );
        if outcome.diverged.is_some() {
            // A run that stopped early has no steady state: null in metrics.json, with the
            // divergence's time and reason beside it.
            for m in metrics.iter_mut() {
                for v in [
                    &mut m.ss_mean_abs_deg,
                    &mut m.ss_mean_abs_rad,
                    &mut m.ss_max_abs_deg,
                    &mut m.ss_max_abs_rad,
                ] {
                    *v = f64::NAN;
                }
                m.settling_time_s = None;
            }
        }
        Ok(ControllerRun {
            name: name.to_string(),
            log,
            diverged: outcome.diverged,
            warnings: outcome.warnings,
            metrics,
        })
    }

    /// Runs every controller on the same plant (reset between runs, so each sees the same
    /// disturbance and noise realisation).
    pub fn run_all(&mut self) -> Result<Vec<ControllerRun>> {
        (0..self.controllers.len())
            .map(|k| self.run_controller(k))
            .collect()
    }

    /// The resolved scenario as TOML.
    pub fn resolved_toml(&self) -> Result<String> {
        toml::to_string(&self.config)
            .map_err(|e| cfg(format!("cannot write the resolved scenario: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_changed_setting_is_named_by_its_key() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper_sine.toml");
        let (cfg, dir) = ScenarioConfig::load(&path).unwrap();
        let old = input_prints(&cfg, &dir).unwrap();
        assert_eq!(
            describe_change(&old, &input_prints(&cfg, &dir).unwrap()),
            "it was written for a different scenario (its settings or inputs differ)"
        );
        let mut c = cfg.clone();
        c.plant.seed += 1;
        c.duration = 3.0;
        let why = describe_change(&old, &input_prints(&c, &dir).unwrap());
        assert_eq!(
            why,
            "the scenario's duration, plant.seed changed since it was written"
        );
        // A table that is gone is named too.
        let mut c = cfg.clone();
        c.controllers.pop();
        let why = describe_change(&old, &input_prints(&c, &dir).unwrap());
        assert!(why.starts_with("the scenario's controllers[3]"), "{why}");
        // A record without per-setting prints (an older file) gets the general words.
        let settings_only: Vec<InputPrint> = old
            .iter()
            .filter(|p| !p.what.starts_with("settings: "))
            .cloned()
            .collect();
        let mut c = cfg.clone();
        c.plant.seed += 1;
        let why = describe_change(&settings_only, &input_prints(&c, &dir).unwrap());
        assert!(
            why.starts_with("it was written for a different scenario"),
            "{why}"
        );
    }
}
