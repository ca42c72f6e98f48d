//! Scenario files: one plant, one nominal model, one reference, and the controllers compared
//! on them. TOML, unknown keys rejected, paths relative to the scenario file.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::control::{Controller, ControllerConfig};
use crate::dynamics::{ChainModel, Dynamics, SerialChain, TwoLink};
use crate::error::{Error, Result};
use crate::metrics::{joint_metrics, JointMetrics};
use crate::plant::{MujocoPlant, Plant, PlantConfig};
use crate::reference::{ReferenceConfig, Trajectory};
use crate::run::{simulate, Divergence, RunLog, RunOptions};

/// Most control steps in one run (a log row each).
pub const MAX_CONTROL_STEPS: u64 = 10_000_000;
/// Most physics steps in one run.
pub const MAX_PHYSICS_STEPS: u64 = 1_000_000_000;

/// Which implementation of the nominal dynamics the controllers use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum NominalKind {
    /// General serial chain (any URDF).
    #[default]
    Chain,
    /// The closed-form planar 2-link model (the URDF must be such an arm).
    ClosedForm,
}

/// The controller's model of the arm.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NominalConfig {
    /// URDF, relative to the scenario file.
    pub urdf: PathBuf,
    #[serde(default)]
    pub dynamics: NominalKind,
}

/// Initial state; default: at rest at the reference's start.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialConfig {
    pub q: Vec<f64>,
    #[serde(default)]
    pub qd: Vec<f64>,
}

/// Metric settings.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricsConfig {
    /// Length of the final window for steady-state errors [s]; default 20 % of the duration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steady_state_window: Option<f64>,
}

/// Provenance written into the resolved scenario.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    pub crate_version: String,
    pub mujoco_version: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub git_commit: Option<String>,
    pub seed: u64,
}

/// A scenario file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioConfig {
    #[serde(default)]
    pub name: String,
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// Simulated time of each run [s].
    pub duration: f64,
    /// A joint beyond this magnitude [rad or m] counts as divergence; default 3 pi.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_limit: Option<f64>,
    pub nominal: NominalConfig,
    pub plant: PlantConfig,
    pub reference: ReferenceConfig,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<InitialConfig>,
    #[serde(default)]
    pub metrics: MetricsConfig,
    pub controllers: Vec<ControllerConfig>,
    /// Monte-Carlo ranges (`cobot-track sweep`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep: Option<crate::sweep::SweepConfig>,
    /// Gain learning (`cobot-track learn`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub learning: Option<crate::learn::LearningConfig>,
    /// Filled in by `resolved()`; ignored on input.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<Provenance>,
}

/// A built scenario, ready to run.
pub struct Scenario {
    /// The configuration with every default filled in.
    pub config: ScenarioConfig,
    /// Folder of the scenario file (paths are relative to it).
    pub dir: PathBuf,
    pub plant: MujocoPlant,
    pub chain: ChainModel,
    pub nominal: Arc<dyn Dynamics>,
    pub reference: Box<dyn Trajectory>,
    pub controllers: Vec<(String, Box<dyn Controller>)>,
    pub options: RunOptions,
    pub ss_window: f64,
}

/// The result of one controller's run.
pub struct ControllerRun {
    pub name: String,
    pub log: RunLog,
    pub diverged: Option<Divergence>,
    /// MuJoCo warnings that did not stop the run, with their times.
    pub warnings: Vec<crate::run::SimWarning>,
    pub metrics: Vec<JointMetrics>,
}

/// MuJoCo's version string.
pub fn mujoco_version() -> String {
    // SAFETY: mj_versionString returns a static NUL-terminated string.
    unsafe { std::ffi::CStr::from_ptr(mujoco_rs::mujoco_c::mj_versionString()) }
        .to_string_lossy()
        .into_owned()
}

fn cfg(msg: String) -> Error {
    Error::Config(msg)
}

impl ScenarioConfig {
    /// A fingerprint of the settings (FNV-1a of the TOML without provenance), to refuse
    /// resuming or merging work of a different scenario.
    pub fn fingerprint(&self) -> String {
        let mut c = self.clone();
        c.provenance = None;
        let text = toml::to_string(&c).unwrap_or_default();
        let mut h: u64 = 0xcbf29ce484222325;
        for b in text.bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x100000001b3);
        }
        format!("{h:016x}")
    }

    /// Reads a scenario file. Returns the configuration and the folder it lives in.
    pub fn load(path: &Path) -> Result<(Self, PathBuf)> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let mut c: ScenarioConfig =
            toml::from_str(&text).map_err(|e| Error::from_toml(path, &text, &e))?;
        if c.name.is_empty() {
            c.name = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
        }
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Ok((c, dir))
    }

    /// Checks everything and builds the runtime objects; `dir` is the scenario's folder.
    pub fn build(&self, dir: &Path) -> Result<Scenario> {
        if !(self.duration.is_finite() && self.duration > 0.0) {
            return Err(cfg(format!(
                "duration = {}: must be a finite time > 0 s",
                self.duration
            )));
        }
        let angle_limit = self.angle_limit.unwrap_or(3.0 * std::f64::consts::PI);
        if !(angle_limit.is_finite() && angle_limit > 0.0) {
            return Err(cfg(format!(
                "angle_limit = {angle_limit}: must be a finite number > 0"
            )));
        }
        let urdf = dir.join(&self.nominal.urdf);
        let chain = ChainModel::from_urdf_file(&urdf)?;
        let nominal: Arc<dyn Dynamics> = match self.nominal.dynamics {
            NominalKind::Chain => Arc::new(SerialChain::new(chain.clone())),
            NominalKind::ClosedForm => Arc::new(TwoLink::from_chain(&chain, &urdf)?),
        };
        let plant = self.plant.build(dir)?;
        let n = plant.dof();
        if nominal.dof() != n {
            return Err(cfg(format!(
                "nominal.urdf {} has {} joints but plant.model {} has {n}",
                urdf.display(),
                nominal.dof(),
                plant.path().display()
            )));
        }
        if nominal.joint_names() != plant.joint_names() {
            return Err(cfg(format!(
                "the joints of nominal.urdf {:?} and of plant.model {:?} differ; torques are applied by \
                 position in these lists, so their names must match in order",
                nominal.joint_names(),
                plant.joint_names()
            )));
        }
        let steps = self.duration / plant.control_period();
        if steps.round() < 1.0 {
            return Err(cfg(format!(
                "duration = {} s is shorter than one control period ({} s)",
                self.duration,
                plant.control_period()
            )));
        }
        if steps > MAX_CONTROL_STEPS as f64 {
            return Err(cfg(format!(
                "duration / plant.control_period = {steps:.3e} control steps; at most {MAX_CONTROL_STEPS} per run"
            )));
        }
        if steps * plant.substeps() as f64 > MAX_PHYSICS_STEPS as f64 {
            return Err(cfg(format!(
                "duration / plant.timestep = {:.3e} physics steps; at most {MAX_PHYSICS_STEPS} per run",
                steps * plant.substeps() as f64
            )));
        }
        let reference = self.reference.build(n)?;
        // A reference that overflows (say, a huge frequency squared) is an input error, found
        // here rather than blamed on a controller mid-run.
        let (mut a, mut b, mut c) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for k in 0..=1000 {
            let t = self.duration * k as f64 / 1000.0;
            reference.eval(t, &mut a, &mut b, &mut c);
            if a.iter().chain(&b).chain(&c).any(|v| !v.is_finite()) {
                return Err(cfg(format!(
                    "reference: position, velocity or acceleration is not finite at t = {t} s \
                     (check the amplitudes and frequencies)"
                )));
            }
        }
        let (q0, qd0) = match &self.initial {
            Some(i) => {
                let qd = if i.qd.is_empty() {
                    vec![0.0; n]
                } else {
                    i.qd.clone()
                };
                for (k, v) in [("initial.q", &i.q), ("initial.qd", &qd)] {
                    if v.len() != n {
                        return Err(cfg(format!(
                            "{k} has {} entries but the arm has {n} joints",
                            v.len()
                        )));
                    }
                    if let Some(j) = v.iter().position(|x| !x.is_finite()) {
                        return Err(cfg(format!("{k}[{j}] = {}: must be a finite number", v[j])));
                    }
                }
                (i.q.clone(), qd)
            }
            None => (reference.initial_position(), vec![0.0; n]),
        };
        let ss_window = self
            .metrics
            .steady_state_window
            .unwrap_or(0.2 * self.duration);
        if !(ss_window.is_finite()
            && ss_window >= plant.control_period()
            && ss_window <= self.duration)
        {
            return Err(cfg(format!(
                "metrics.steady_state_window = {ss_window}: must be at least one control period ({} s) and at most the duration {}",
                plant.control_period(),
                self.duration
            )));
        }
        if self.controllers.is_empty() {
            return Err(cfg(
                "controllers: the scenario declares no controller".into()
            ));
        }
        let mut controllers = Vec::new();
        for (i, c) in self.controllers.iter().enumerate() {
            let name = c.name().to_string();
            if controllers.iter().any(|(n, _)| n == &name) {
                return Err(cfg(format!(
                    "controllers[{i}].name = '{name}' is used twice"
                )));
            }
            let built = c.build(nominal.clone(), &format!("controllers[{i}]"), dir)?;
            controllers.push((name, built));
        }

        // The resolved scenario records absolute paths, so it reruns from anywhere.
        let abs = |p: &Path| std::path::absolute(dir.join(p)).unwrap_or_else(|_| dir.join(p));
        let mut resolved = self.clone();
        resolved.nominal.urdf = abs(&self.nominal.urdf);
        resolved.plant.model = abs(&self.plant.model);
        for c in resolved.controllers.iter_mut() {
            if let ControllerConfig::Pdrf { gains, .. } = c {
                *gains = abs(gains);
            }
        }
        resolved.angle_limit = Some(angle_limit);
        resolved.plant.timestep = Some(plant.timestep());
        resolved.plant.integrator =
            crate::plant::Integrator::from_mj(plant.model().opt().integrator);
        resolved.plant.control_period = Some(plant.control_period());
        resolved.initial = Some(InitialConfig {
            q: q0.clone(),
            qd: qd0.clone(),
        });
        resolved.metrics.steady_state_window = Some(ss_window);
        resolved.provenance = Some(Provenance {
            crate_version: env!("CARGO_PKG_VERSION").into(),
            mujoco_version: mujoco_version(),
            git_commit: option_env!("COBOT_TRACK_GIT_COMMIT").map(str::to_string),
            seed: self.plant.seed,
        });
        Ok(Scenario {
            config: resolved,
            dir: dir.to_path_buf(),
            plant,
            chain,
            nominal,
            reference,
            controllers,
            options: RunOptions {
                duration: self.duration,
                q0,
                qd0,
                angle_limit,
            },
            ss_window,
        })
    }
}

impl Scenario {
    /// Loads and builds a scenario file.
    pub fn from_file(path: &Path) -> Result<Self> {
        let (c, dir) = ScenarioConfig::load(path)?;
        c.build(&dir).map_err(|e| match e {
            Error::Config(m) => Error::Config(format!("{}: {m}", path.display())),
            other => other,
        })
    }

    /// Runs every controller on the same plant (reset between runs, so each sees the same
    /// disturbance and noise realisation).
    pub fn run_all(&mut self) -> Result<Vec<ControllerRun>> {
        let mut out = Vec::new();
        let step = self.reference.step_info();
        for (name, ctrl) in self.controllers.iter_mut() {
            let steps = crate::run::step_count(self.options.duration, self.plant.control_period());
            let mut log = RunLog::with_capacity(self.plant.dof(), steps);
            let outcome = simulate(
                &mut self.plant,
                ctrl.as_mut(),
                self.reference.as_ref(),
                &self.options,
                &mut log,
            )?;
            let metrics = joint_metrics(
                &log,
                self.plant.control_period(),
                self.ss_window,
                step.as_ref(),
            );
            out.push(ControllerRun {
                name: name.clone(),
                log,
                diverged: outcome.diverged,
                warnings: outcome.warnings,
                metrics,
            });
        }
        Ok(out)
    }

    /// The resolved scenario as TOML.
    pub fn resolved_toml(&self) -> Result<String> {
        toml::to_string(&self.config)
            .map_err(|e| cfg(format!("cannot write the resolved scenario: {e}")))
    }
}

/// `metrics.json`: per controller, the joint metrics, divergence and the Lyapunov summary.
pub fn metrics_document(sc: &Scenario, runs: &[ControllerRun]) -> serde_json::Value {
    let mut controllers = serde_json::Map::new();
    for r in runs {
        let v: Vec<f64> = r.log.v.iter().flatten().copied().collect();
        let lyap = if v.is_empty() {
            serde_json::Value::Null
        } else {
            serde_json::json!({
                "initial": v[0],
                "max": v.iter().fold(f64::NEG_INFINITY, |a, b| a.max(*b)),
                "final": v[v.len() - 1],
            })
        };
        controllers.insert(
            r.name.clone(),
            serde_json::json!({
                "joints": r.metrics,
                "diverged": r.diverged,
                "mujoco_warnings": r.warnings,
                "steps": r.log.len(),
                "simulated_time_s": r.log.len() as f64 * sc.plant.control_period(),
                "lyapunov": lyap,
            }),
        );
    }
    serde_json::json!({
        "scenario": sc.config.name,
        "joints": sc.plant.joint_names(),
        "control_period_s": sc.plant.control_period(),
        "steady_state_window_s": sc.ss_window,
        "controllers": controllers,
    })
}

/// A compact comparison table, one row per controller and joint.
pub fn comparison_table(runs: &[ControllerRun]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<12} {:>5} {:>10} {:>10} {:>11} {:>11} {:>9} {:>9} {:>10} {:>9}",
        "controller",
        "joint",
        "rmse[deg]",
        "max[deg]",
        "ss_mean[deg]",
        "ss_max[deg]",
        "settle[s]",
        "overs[%]",
        "effort",
        "peak[Nm]"
    );
    let opt =
        |v: Option<f64>, p: usize| v.map(|x| format!("{x:.p$}")).unwrap_or_else(|| "-".into());
    for r in runs {
        for (j, m) in r.metrics.iter().enumerate() {
            let _ = writeln!(
                s,
                "{:<12} {:>5} {:>10.4} {:>10.4} {:>11.5} {:>11.5} {:>9} {:>9} {:>10.3} {:>9.3}",
                r.name,
                j + 1,
                m.rmse_deg,
                m.max_abs_deg,
                m.ss_mean_abs_deg,
                m.ss_max_abs_deg,
                opt(m.settling_time_s, 3),
                opt(m.overshoot_pct, 2),
                m.effort,
                m.peak_torque
            );
        }
        if let Some(d) = &r.diverged {
            let _ = writeln!(
                s,
                "{:<12} DIVERGED at t = {:.4} s: {}",
                r.name, d.time, d.reason
            );
        }
    }
    s
}
