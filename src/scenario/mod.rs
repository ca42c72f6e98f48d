//! A built scenario: the plant, the nominal model, the reference and the controllers of a
//! scenario file, checked and ready to run. Paths resolve relative to the scenario file.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::closed_loop::metrics::{joint_metrics, JointMetrics};
use crate::closed_loop::{simulate, Divergence, JointUnit, Observer, Outcome, RunLog, RunOptions};
use crate::config::controller::{ControllerConfig, DerivedRecord};
use crate::config::uncertainty::UncertaintyConfig;
use crate::control::Controller;
use crate::control::DerivedInputs;
use crate::dynamics::pairing::{pair_joints, Joints, Pairing};
use crate::dynamics::reduce::reduce;
use crate::dynamics::{Dynamics, JointKind, Mimic, Nominal, TreeModel, TwoLink, UrdfModel};
use crate::reference::Trajectory;
use crate::sim::{MujocoPlant, Plant};
use crate::util::error::{Error, Result};
use crate::util::validate::{self, show, Sign};

use serde::{Deserialize, Serialize};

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

/// One part of what a checkpoint or a sweep shard is tied to: the scenario's settings, or
/// the content of one file it reads. Paths do not enter it, so a project moved elsewhere
/// keeps its prints; editing any input changes one.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputPrint {
    /// `settings`, or the key and the file name: `plant.model two_link.xml`.
    pub what: String,
    /// 16 hexadecimal digits.
    pub hash: String,
}

/// The prints of a scenario configuration whose paths are relative to `dir` (or absolute):
/// first its settings (the TOML without provenance and with the paths it names left out),
/// then the content of the nominal URDF, the plant model and each gains file. After each
/// model come the files it makes MuJoCo open (includes, meshes, textures, ...:
/// [`crate::io::mjcf_files::model_files`]), named relative to the model's folder.
pub fn input_prints(cfg: &ScenarioConfig, dir: &Path) -> Result<Vec<InputPrint>> {
    let mut c = cfg.clone();
    c.provenance = None;
    c.nominal.model = PathBuf::new();
    c.plant.model = PathBuf::new();
    let mut files = vec![
        ("nominal.model".to_string(), dir.join(&cfg.nominal.model)),
        ("plant.model".to_string(), cfg.plant.model_path(dir)),
    ];
    for (i, ctrl) in c.controllers.iter_mut().enumerate() {
        if let ControllerConfig::Pdrf { gains, .. } = ctrl {
            files.push((format!("controllers[{i}].gains"), dir.join(&*gains)));
            *gains = PathBuf::new();
        }
    }
    let text = toml::to_string(&c).map_err(|e| cfg_err(format!("fingerprint: {e}")))?;
    let mut h = crate::util::fsguard::Fnv64::new();
    h.write(text.as_bytes());
    let mut out = vec![InputPrint {
        what: "settings".into(),
        hash: h.hex(),
    }];
    // One print per setting too (`settings: sweep.parameters[0].high`), so that a refusal
    // can say which one changed.
    if let Ok(table) = text.parse::<toml::Table>() {
        for (key, value) in &table {
            setting_prints(key, value, 0, &mut out);
        }
    }
    for (i, (key, path)) in files.into_iter().enumerate() {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let what = format!("{key} {}", crate::util::fsguard::clip(&name, 80));
        out.push(InputPrint {
            what: what.clone(),
            hash: crate::util::fsguard::fingerprint_files(&[&path])?,
        });
        // The two models (not the gains files) with what they open.
        if i < 2 {
            out.extend(dependent_prints(&what, &path, &cfg.load)?);
        }
    }
    Ok(out)
}

/// The prints of one setting, `key = value`: a leaf (a number, a string, a list of numbers)
/// or, at most four levels down, the settings inside a table or a list of tables.
fn setting_prints(key: &str, value: &toml::Value, depth: usize, out: &mut Vec<InputPrint>) {
    const MAX_SETTING_PRINTS: usize = 10_000;
    if out.len() > MAX_SETTING_PRINTS {
        return;
    }
    match value {
        toml::Value::Table(t) if depth < 4 => {
            for (k, v) in t {
                setting_prints(&format!("{key}.{k}"), v, depth + 1, out);
            }
        }
        toml::Value::Array(a) if depth < 4 && a.iter().any(|v| v.is_table()) => {
            for (i, v) in a.iter().enumerate() {
                setting_prints(&format!("{key}[{i}]"), v, depth + 1, out);
            }
        }
        leaf => {
            let mut h = crate::util::fsguard::Fnv64::new();
            h.write(leaf.to_string().as_bytes());
            out.push(InputPrint {
                what: format!("settings: {}", crate::util::fsguard::clip(key, 120)),
                hash: h.hex(),
            });
        }
    }
}

/// Prints of the files the model at `path` opens, each named `WHAT: FILE` with FILE relative
/// to the model's folder when inside it (else its name), so that a moved project keeps them.
fn dependent_prints(
    what: &str,
    path: &Path,
    load: &crate::io::urdf_files::LoadOptions,
) -> Result<Vec<InputPrint>> {
    let dir = path.parent().unwrap_or(Path::new(""));
    let mut out = Vec::new();
    for f in crate::io::mjcf_files::model_files(path, load)? {
        let rel = f
            .strip_prefix(dir)
            .ok()
            .or_else(|| f.file_name().map(Path::new))
            .unwrap_or(&f)
            .display()
            .to_string();
        out.push(InputPrint {
            what: format!("{what}: {}", crate::util::fsguard::clip(&rel, 120)),
            hash: crate::util::fsguard::fingerprint_files(&[&f])?,
        });
    }
    Ok(out)
}

/// One fingerprint of all the prints.
pub fn combined_print(prints: &[InputPrint]) -> String {
    let mut h = crate::util::fsguard::Fnv64::new();
    for p in prints {
        h.write(p.what.as_bytes());
        h.write(&[0]);
        h.write(p.hash.as_bytes());
        h.write(&[0]);
    }
    h.hex()
}

/// What differs between the prints a checkpoint recorded and those of the inputs now: the
/// files first (a changed model also changes the settings it fills in), then the settings.
pub fn describe_change(old: &[InputPrint], now: &[InputPrint]) -> String {
    let differs = |p: &&InputPrint| !old.iter().any(|o| o.what == p.what && o.hash == p.hash);
    let changed: Vec<&str> = now
        .iter()
        .filter(|p| p.what != "settings" && !p.what.starts_with("settings: "))
        .filter(differs)
        .map(|p| p.what.as_str())
        .collect();
    if !changed.is_empty() && !old.is_empty() {
        return format!(
            "{} changed since it was written",
            crate::util::fsguard::clip(&changed.join(", "), 200)
        );
    }
    // The settings, when the record has one print per setting: changed or added now, and
    // those that are gone.
    let setting = |p: &&InputPrint| p.what.starts_with("settings: ");
    if old.iter().any(|p| setting(&p)) {
        let mut keys: Vec<&str> = now
            .iter()
            .filter(setting)
            .filter(differs)
            .chain(
                old.iter()
                    .filter(setting)
                    .filter(|p| !now.iter().any(|o| o.what == p.what)),
            )
            .map(|p| &p.what["settings: ".len()..])
            .collect();
        keys.dedup();
        if !keys.is_empty() {
            return format!(
                "the scenario's {} changed since it was written",
                crate::util::fsguard::clip(&keys.join(", "), 200)
            );
        }
    }
    "it was written for a different scenario (its settings or inputs differ)".into()
}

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

fn cfg(msg: String) -> Error {
    Error::Config(msg)
}

fn cfg_err(msg: String) -> Error {
    Error::Config(msg)
}

/// `key: ` before a configuration error's message.
fn prefix_error(key: &str, e: Error) -> Error {
    match e {
        Error::Config(m) => Error::Config(format!("{key}: {m}")),
        other => other,
    }
}

/// Pieces of a scenario checked and built one step at a time.
impl ScenarioConfig {
    /// Checks everything and builds the runtime objects; `dir` is the scenario's folder.
    pub fn build(&self, dir: &Path) -> Result<Scenario> {
        let angle_limit = self.check_times()?;
        let plant = self.arm_plant(dir)?;
        let (chain, nominal, pairing) = self.nominal_model(dir, &plant)?;
        self.check_pairing(nominal.as_ref(), &plant, dir)?;
        self.check_run_length(&plant)?;
        let n = plant.dof();
        let mut refcfg = self.reference.clone();
        refcfg.resolve_keyframes(|key, name| plant.keyframe(key, name))?;
        let reference = refcfg.build(n)?;
        self.check_reference(reference.as_ref(), n)?;
        check_ranges(reference.as_ref(), &plant, self.duration)?;
        let (q0, qd0) = self.initial_state(reference.as_ref(), &plant)?;
        let ss_window = self.steady_state_window(&plant)?;
        let uncertainty = self.declared_uncertainty(dir, &plant, &chain)?;
        let record = uncertainty.as_ref().map(|(_, r)| r);
        let (controllers, declared) = self.build_controllers(&nominal, dir, &q0, &chain, record)?;
        let notes: Vec<String> = self
            .controllers
            .iter()
            .enumerate()
            .flat_map(|(i, c)| c.rule_notes(&format!("controllers[{i}]"), nominal.as_ref(), &q0))
            .collect();
        let mut config = self.resolved(dir, &plant, angle_limit, &q0, &qd0, ss_window);
        for (c, d) in config.controllers.iter_mut().zip(declared) {
            // The gains a bandwidth rule gave, beside the rule; PDRF keeps its absolute path.
            if !matches!(d, ControllerConfig::Pdrf { .. }) {
                *c = d;
            }
        }
        if let Some((table, rec)) = &uncertainty {
            config.uncertainty = Some(table.clone());
            crate::sim::uncertainty::record_derived(&mut config, rec);
        }
        if let Some(l) = config.learning.as_mut() {
            // Bounds given as factors of the start gains are recorded as numbers.
            if let Some((_, c)) = controllers.iter().find(|(name, _)| *name == l.controller) {
                l.absolute_bounds(&c.gains().to_flat());
            }
        }
        config.arm.joints = plant.joint_names().to_vec();
        config.arm.pairing = pairing.rows.clone();
        Ok(Scenario {
            config,
            dir: dir.to_path_buf(),
            plant,
            chain,
            pairing,
            nominal,
            reference,
            controllers,
            derived: uncertainty.map(|(_, r)| r),
            options: RunOptions {
                duration: self.duration,
                q0,
                qd0,
                angle_limit,
            },
            ss_window,
            notes,
        })
    }

    /// Duration and angle limit; returns the angle limit with its default filled in.
    fn check_times(&self) -> Result<f64> {
        if !(self.duration.is_finite() && self.duration > 0.0) {
            return Err(cfg(format!(
                "duration = {}: must be a finite time > 0 s",
                show(self.duration)
            )));
        }
        let angle_limit = self.angle_limit.unwrap_or(3.0 * std::f64::consts::PI);
        validate::number("angle_limit", angle_limit, Sign::Positive)
    }

    /// The plant with the controlled joints of `[arm] joints`, holding the others at the
    /// `[initial] keyframe` when one is given.
    fn arm_plant(&self, dir: &Path) -> Result<MujocoPlant> {
        let mut plant = self
            .plant
            .build_arm_with(dir, &self.arm.joints, &self.load)?;
        if let Some(k) = self.initial.as_ref().and_then(|i| i.keyframe.as_ref()) {
            plant.hold_keyframe("initial.keyframe", k)?;
        }
        Ok(plant)
    }

    /// The nominal tree reduced to the plant's controlled joints (the others fixed at the
    /// plant's initial positions), and the joint pairing.
    fn controlled_nominal(
        &self,
        full: &UrdfModel,
        mimics: &[Mimic],
        plant: &MujocoPlant,
    ) -> Result<(UrdfModel, Pairing)> {
        let pairing = pair_with_plant(full, mimics, plant, &self.arm.joint_map)?;
        let bodies = reduce(full.tree_bodies(), &pairing.kept, &pairing.fixed)?;
        Ok((UrdfModel::from_tree_bodies(&full.name, bodies), pairing))
    }

    /// The controllers' model of the arm.
    fn nominal_model(
        &self,
        dir: &Path,
        plant: &MujocoPlant,
    ) -> Result<(UrdfModel, Arc<Nominal>, Pairing)> {
        let urdf = dir.join(&self.nominal.model);
        // A device, FIFO or folder is refused as such before its name is looked at.
        crate::util::fsguard::check_input(
            &urdf,
            "nominal model",
            crate::util::fsguard::MAX_MODEL_BYTES,
        )?;
        let is_mjcf = matches!(
            crate::sim::NominalFormat::of(&urdf).map_err(|e| prefix_error("nominal.model", e))?,
            crate::sim::NominalFormat::Mjcf
        );
        let (full, mimics, gravity): (UrdfModel, Vec<Mimic>, _) = if is_mjcf {
            // Every joint of the MJCF as a tree; the controlled ones are kept below.
            let file = crate::sim::read_nominal_with(&urdf, "nominal model", &self.load)
                .map_err(|e| prefix_error("nominal.model", e))?;
            (file.chain, Vec::new(), file.gravity)
        } else {
            let (full, mimics) = UrdfModel::read_tree_file(&urdf)?;
            let g = nalgebra::Vector3::new(0.0, 0.0, -crate::dynamics::GRAVITY);
            (full, mimics, g)
        };
        if self.nominal.dynamics == NominalKind::ClosedForm {
            // The closed form is the whole file: the paper's 2-link arm.
            TwoLink::from_chain(&full, &urdf)?;
        }
        let (mut chain, pairing) = self.controlled_nominal(&full, &mimics, plant)?;
        let n = chain.dof();
        if let Some(d) = &self.nominal.damping {
            let d = validate::joints("nominal.damping", d, n, Sign::NonNegative)?;
            for (b, v) in chain.bodies.iter_mut().zip(d) {
                b.damping = v;
            }
        }
        let armature = &self.nominal.armature;
        if !armature.is_empty() {
            let a = validate::joints("nominal.armature", armature, n, Sign::NonNegative)?;
            for (b, v) in chain.bodies.iter_mut().zip(a) {
                b.armature = v;
            }
        }
        let nominal: Arc<Nominal> = match self.nominal.dynamics {
            NominalKind::Tree => Arc::new(Nominal::Tree(
                TreeModel::from_urdf_model(&chain, &[])?.with_gravity(gravity),
            )),
            NominalKind::ClosedForm => {
                if gravity != nalgebra::Vector3::new(0.0, 0.0, -crate::dynamics::GRAVITY) {
                    return Err(cfg(format!(
                        "nominal.dynamics = \"closed_form\": the closed-form model has gravity 9.81 \
                         along -z, the model file {gravity:?} (use dynamics = \"chain\")"
                    )));
                }
                if chain.bodies.iter().any(|b| b.armature != 0.0) {
                    return Err(cfg(
                        "nominal.armature: the closed-form 2-link model has no armature (use dynamics = \"chain\", or set armature to zeros for an MJCF that has some)".into(),
                    ));
                }
                Arc::new(Nominal::TwoLink(TwoLink::from_chain(&chain, &urdf)?))
            }
        };
        Ok((chain, nominal, pairing))
    }

    /// Nominal and plant must be the same arm: same joints, same order.
    fn check_pairing(&self, nominal: &Nominal, plant: &MujocoPlant, dir: &Path) -> Result<()> {
        let n = plant.dof();
        if nominal.dof() != n {
            return Err(cfg(format!(
                "nominal.model {} has {} joints but plant.model {} has {n}",
                dir.join(&self.nominal.model).display(),
                nominal.dof(),
                plant.path().display()
            )));
        }
        Ok(())
    }

    /// At least one control step, and at most the stated caps of control and physics steps.
    fn check_run_length(&self, plant: &MujocoPlant) -> Result<()> {
        let steps = self.duration / plant.control_period();
        if steps.round() < 1.0 {
            return Err(cfg(format!(
                "duration = {} s is shorter than one control period ({} s)",
                self.duration,
                plant.control_period()
            )));
        }
        if plant.delay() >= self.duration {
            return Err(cfg(format!(
                "plant.sampling.delay = {} s: must be shorter than the run (duration = {} s)",
                crate::util::validate::show(plant.delay()),
                self.duration
            )));
        }
        if steps > MAX_CONTROL_STEPS as f64 {
            return Err(cfg(format!(
                "duration / plant.control_period = {steps:.3e} control steps; at most {MAX_CONTROL_STEPS} per run"
            )));
        }
        let log = RunLog::bytes(plant.dof(), steps.round() as usize);
        if log > MAX_LOG_BYTES {
            return Err(cfg(format!(
                "duration / plant.control_period = {steps:.3e} control steps x {} joints: a run \
                 log of {} MiB; at most {} MiB per run",
                plant.dof(),
                log >> 20,
                MAX_LOG_BYTES >> 20
            )));
        }
        if steps * plant.substeps() as f64 > MAX_PHYSICS_STEPS as f64 {
            return Err(cfg(format!(
                "duration / plant.timestep = {:.3e} physics steps; at most {MAX_PHYSICS_STEPS} per run",
                steps * plant.substeps() as f64
            )));
        }
        Ok(())
    }

    /// A reference that overflows (say, a huge frequency squared) is an input error, found
    /// here rather than blamed on a controller mid-run.
    fn check_reference(&self, reference: &dyn Trajectory, n: usize) -> Result<()> {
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
        Ok(())
    }

    /// `[initial]`, or at rest at the reference's start.
    fn initial_state(
        &self,
        reference: &dyn Trajectory,
        plant: &MujocoPlant,
    ) -> Result<(Vec<f64>, Vec<f64>)> {
        let n = plant.dof();
        let Some(i) = &self.initial else {
            return Ok((reference.initial_position(), vec![0.0; n]));
        };
        let q = match (&i.keyframe, i.q.is_empty()) {
            (Some(name), true) => plant.keyframe("initial.keyframe", name)?,
            (Some(_), false) => return Err(cfg("initial: give q or keyframe, not both".into())),
            // An `[initial]` without q (empty, or qd alone) starts at the reference's start,
            // as no table does.
            (None, true) => reference.initial_position(),
            (None, false) => i.q.clone(),
        };
        let qd = if i.qd.is_empty() {
            vec![0.0; n]
        } else {
            i.qd.clone()
        };
        let q = validate::joints("initial.q", &q, n, Sign::Any)?;
        let key = match &i.keyframe {
            Some(name) => format!("initial.keyframe = \"{name}\""),
            None => "initial.q".to_string(),
        };
        check_start_in_range(&key, &q, plant)?;
        Ok((q, validate::joints("initial.qd", &qd, n, Sign::Any)?))
    }

    /// The steady-state window [s]: default 20 % of the duration.
    fn steady_state_window(&self, plant: &MujocoPlant) -> Result<f64> {
        let w = self
            .metrics
            .steady_state_window
            .unwrap_or(0.2 * self.duration);
        if !(w.is_finite() && w >= plant.control_period() && w <= self.duration) {
            return Err(cfg(format!(
                "metrics.steady_state_window = {}: must be at least one control period ({} s) and at most the duration {}",
                show(w),
                plant.control_period(),
                self.duration
            )));
        }
        Ok(w)
    }

    /// The declared uncertainty and the bound's ranges from it (docs/control.md#derived-bound):
    /// the `[uncertainty]` table when there is one; else, when a controller declares
    /// `bound = "derived"`, the ranges of the `[sweep]`; refused with neither. Nothing here
    /// reads the perturbed plant's values.
    fn declared_uncertainty(
        &self,
        dir: &Path,
        plant: &MujocoPlant,
        chain: &UrdfModel,
    ) -> Result<Option<(UncertaintyConfig, DerivedRecord)>> {
        use crate::config::controller::BoundSpec;
        let derived_at = self.controllers.iter().position(|c| {
            matches!(
                c,
                ControllerConfig::Pdr {
                    bound: BoundSpec::Derived(_),
                    ..
                } | ControllerConfig::Pdrf {
                    bound: BoundSpec::Derived(_),
                    ..
                }
            )
        });
        let table = match (&self.uncertainty, derived_at, &self.sweep) {
            (Some(u), _, _) => {
                let mut u = u.clone();
                u.source.get_or_insert_with(|| "uncertainty".into());
                u
            }
            (None, Some(i), Some(sweep)) => {
                let key = format!("controllers[{i}].bound = \"derived\" (ranges from [sweep])");
                let mut u = crate::sweep::sweep_uncertainty(self, sweep, dir, chain)
                    .map_err(|e| prefix_error(&key, e))?;
                u.source = Some("sweep".into());
                u
            }
            (None, Some(i), None) => {
                return Err(crate::sim::uncertainty::missing_uncertainty(&format!(
                    "controllers[{i}].bound = \"derived\""
                )))
            }
            (None, None, _) => return Ok(None),
        };
        let table = crate::sim::uncertainty::expand_table(&table, plant, chain)?;
        let rec = crate::sim::uncertainty::record_from_table(&table, plant, chain)?;
        Ok(Some((table, rec)))
    }

    /// The controllers, and their declarations with gains from a bandwidth rule filled in
    /// (at the start pose `q0`).
    #[allow(clippy::type_complexity)]
    fn build_controllers(
        &self,
        nominal: &Arc<Nominal>,
        dir: &Path,
        q0: &[f64],
        chain: &UrdfModel,
        record: Option<&DerivedRecord>,
    ) -> Result<(Vec<(String, Box<dyn Controller>)>, Vec<ControllerConfig>)> {
        if self.controllers.is_empty() {
            return Err(cfg(
                "controllers: the scenario declares no controller".into()
            ));
        }
        let mut controllers: Vec<(String, Box<dyn Controller>)> = Vec::new();
        let mut declared = Vec::new();
        for (i, c) in self.controllers.iter().enumerate() {
            let key = format!("controllers[{i}]");
            let c = &c.with_rule_gains(&key, nominal.as_ref(), q0)?;
            let name = c.name().to_string();
            if name.len() > crate::util::fsguard::MAX_NAME_LEN {
                return Err(cfg(format!(
                    "controllers[{i}].name = '{}': {} bytes; at most {} (it names the file NAME.csv)",
                    crate::util::fsguard::clip(&name, 40),
                    name.len(),
                    crate::util::fsguard::MAX_NAME_LEN
                )));
            }
            if controllers.iter().any(|(n, _)| n == &name) {
                return Err(cfg(format!(
                    "controllers[{i}].name = '{}' is used twice",
                    crate::util::fsguard::clip(&name, 40)
                )));
            }
            if let ControllerConfig::Pdrf { gains, .. } = c {
                let path = dir.join(gains);
                crate::config::learning::GainsFile::read_checked(&path, &nominal.joint_names())
                    .map_err(|e| prefix_error(&format!("controllers[{i}].gains"), e))?;
            }
            let inputs = record.map(|r| DerivedInputs { chain, record: r });
            let built = c.build_with(nominal.clone(), &key, dir, inputs)?;
            controllers.push((name, built));
            declared.push(c.clone());
        }
        Ok((controllers, declared))
    }

    /// The configuration with every default filled in and provenance recorded. It records
    /// absolute paths, so it reruns from anywhere.
    fn resolved(
        &self,
        dir: &Path,
        plant: &MujocoPlant,
        angle_limit: f64,
        q0: &[f64],
        qd0: &[f64],
        ss_window: f64,
    ) -> ScenarioConfig {
        let abs = |p: &Path| std::path::absolute(dir.join(p)).unwrap_or_else(|_| dir.join(p));
        let mut resolved = self.clone();
        resolved.nominal.model = abs(&self.nominal.model);
        resolved.plant.model = abs(&self.plant.model);
        for c in resolved.controllers.iter_mut() {
            if let ControllerConfig::Pdrf { gains, .. } = c {
                *gains = abs(gains);
            }
        }
        resolved.angle_limit = Some(angle_limit);
        resolved.plant.timestep = Some(plant.timestep());
        resolved.plant.integrator = plant.integrator();
        resolved.plant.control_period = Some(plant.control_period());
        // Wildcards and lists of bodies and joints, expanded as the plant applied them.
        resolved.plant.perturbation = plant.config().perturbation.clone();
        // A keyframe stays named: it also holds the uncontrolled joints and their actuators.
        let keyframe = self.initial.as_ref().and_then(|i| i.keyframe.clone());
        resolved.initial = Some(InitialConfig {
            q: if keyframe.is_some() {
                Vec::new()
            } else {
                q0.to_vec()
            },
            qd: qd0.to_vec(),
            keyframe,
        });
        resolved.metrics.steady_state_window = Some(ss_window);
        resolved.provenance = Some(Provenance {
            crate_version: env!("CARGO_PKG_VERSION").into(),
            mujoco_version: crate::sim::mujoco_version(),
            git_commit: option_env!("COBOT_TRACK_GIT_COMMIT").map(str::to_string),
            seed: self.plant.seed,
        });
        resolved
    }
}

/// The one rule pairing a nominal tree's joints with a plant's (`[arm] joint_map`, equal
/// names, position), shared by `run` and `model`: the plant's controlled joints, its joint
/// tree and the positions its joints are held at.
pub fn pair_with_plant(
    full: &UrdfModel,
    mimics: &[Mimic],
    plant: &MujocoPlant,
    map: &std::collections::BTreeMap<String, String>,
) -> Result<Pairing> {
    let all = plant.all_joints();
    let controlled: Vec<usize> = plant
        .joint_names()
        .iter()
        .filter_map(|n| all.iter().position(|(a, _, _)| a == n))
        .collect();
    pair_tables(full, mimics, &all, &controlled, map)
}

/// [`pair_with_plant`] on a plant's joint table: (name, joint above, held position) per
/// joint, and the controlled ones among them.
pub fn pair_tables(
    full: &UrdfModel,
    mimics: &[Mimic],
    all: &[(String, Option<usize>, f64)],
    controlled: &[usize],
    map: &std::collections::BTreeMap<String, String>,
) -> Result<Pairing> {
    let nom_names: Vec<String> = full.bodies.iter().map(|b| b.joint.clone()).collect();
    let nom_parent: Vec<Option<usize>> = full.bodies.iter().map(|b| b.parent).collect();
    let pl_names: Vec<String> = all.iter().map(|(n, _, _)| n.clone()).collect();
    let pl_parent: Vec<Option<usize>> = all.iter().map(|(_, p, _)| *p).collect();
    let values: Vec<f64> = all.iter().map(|(_, _, v)| *v).collect();
    let pairing = pair_joints(
        Joints {
            names: &nom_names,
            parent: &nom_parent,
        },
        Joints {
            names: &pl_names,
            parent: &pl_parent,
        },
        controlled,
        &values,
        mimics,
        map,
    )?;
    if let Some(r) = pairing.rows.iter().find(|r| r.matched == "unpaired") {
        return Err(cfg(format!(
            "the nominal model has {} joints but plant.model has {}: nominal joint '{}' has no \
             plant joint to pair with (name it in [arm] joint_map)",
            full.dof(),
            all.len(),
            r.nominal
        )));
    }
    Ok(pairing)
}

/// A start pose (`[initial] q`, or the keyframe it names) outside a joint's range (the model
/// file's) is refused, naming the joint, the value and the range; unlimited joints are not
/// checked.
fn check_start_in_range(key: &str, q: &[f64], plant: &MujocoPlant) -> Result<()> {
    for (j, r) in plant.joint_ranges().iter().enumerate() {
        let Some((lo, hi)) = r else { continue };
        if q[j] < lo - validate::START_RANGE_TOLERANCE
            || q[j] > hi + validate::START_RANGE_TOLERANCE
        {
            return Err(cfg(format!(
                "{key}: joint {} ({}) starts at {}, outside its range [{lo}, {hi}] in {}",
                j + 1,
                plant.joint_names()[j],
                show(q[j]),
                plant.path().display()
            )));
        }
    }
    Ok(())
}

/// A reference that leaves a joint's range (the model file's) is refused, naming the joint
/// and the time.
fn check_ranges(reference: &dyn Trajectory, plant: &MujocoPlant, duration: f64) -> Result<()> {
    let n = plant.dof();
    let ranges = plant.joint_ranges();
    let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for k in 0..=1000 {
        let t = duration * k as f64 / 1000.0;
        reference.eval(t, &mut q, &mut qd, &mut qdd);
        for (j, r) in ranges.iter().enumerate() {
            if let Some((lo, hi)) = r {
                if q[j] < *lo || q[j] > *hi {
                    return Err(cfg(format!(
                        "reference: joint {} ({}) reaches {:.4} at t = {t} s, outside its range [{lo}, {hi}] in {}",
                        j + 1,
                        plant.joint_names()[j],
                        q[j],
                        plant.path().display()
                    )));
                }
            }
        }
    }
    Ok(())
}

impl Scenario {
    /// Loads and builds a scenario file.
    pub fn from_file(path: &Path) -> Result<Self> {
        Self::from_file_with(path, &crate::io::urdf_files::LoadOptions::default())
    }

    /// [`Scenario::from_file`], its model files loaded with `load`.
    pub fn from_file_with(path: &Path, load: &crate::io::urdf_files::LoadOptions) -> Result<Self> {
        let (mut c, dir) = ScenarioConfig::load(path)?;
        c.load = load.clone();
        c.build(&dir).map_err(|e| match e {
            Error::Config(m) => Error::Config(format!("{}: {m}", path.display())),
            other => other,
        })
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
    pub fn simulate(&mut self, k: usize, obs: &mut dyn Observer) -> Result<Outcome> {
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
