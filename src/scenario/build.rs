//! A scenario configuration checked and built one step at a time into a [`Scenario`].

use std::path::Path;
use std::sync::Arc;

use crate::closed_loop::{RunLog, RunOptions};
use crate::config::controller::{ControllerConfig, DerivedRecord};
use crate::config::uncertainty::UncertaintyConfig;
use crate::control::Controller;
use crate::control::DerivedInputs;
use crate::dynamics::pairing::Pairing;
use crate::dynamics::reduce::reduce;
use crate::dynamics::{Dynamics, Mimic, Nominal, TreeModel, TwoLink, UrdfModel};
use crate::reference::Trajectory;
use crate::sim::{MujocoPlant, Plant};
use crate::util::error::Result;
use crate::util::validate::{self, show, Sign};

use super::pairing::{check_ranges, check_start_in_range, pair_with_plant};
use super::{
    cfg, prefix_error, InitialConfig, NominalKind, Provenance, Scenario, ScenarioConfig,
    MAX_CONTROL_STEPS, MAX_LOG_BYTES, MAX_PHYSICS_STEPS,
};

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
                        "nominal.armature: the closed-form 2-link model has no armature (use dynamics = \"chain\", or set armature to zeros for an MJCF that has some)",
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
            (Some(_), false) => return Err(cfg("initial: give q or keyframe, not both")),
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
            return Err(cfg("controllers: the scenario declares no controller"));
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
