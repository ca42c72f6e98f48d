//! Building the plant and what it tells about itself; replays and delayed commands.

use std::path::Path;
use std::sync::Arc;

use mujoco_rs::mujoco_c::mjtJoint;
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::MjtObjBase;

use crate::closed_loop::disturbance::{rng, Disturbance};
use crate::closed_loop::sampling::Sampling;
use crate::config::plant::{Integrator, PlantConfig};
use crate::io::urdf_files::LoadOptions;
use crate::sim::arm::{check_couplings, switch_off_actuators};
use crate::sim::Plant;
use crate::util::error::Result;
use crate::util::seeds::STREAM_SENSOR;
use crate::util::validate::{config as cfg_err, Kind, Sign};

use super::{
    load::{arm_joints, dynamics_model, name_of},
    options::{integrator_of_code, set_timing, skip_stages_that_do_nothing},
    perturb::{
        add_payload, check_disturbances, check_moving_bodies, expand_perturbation, joint_ranges,
        model_limits, perturb_bodies, perturb_joints, sensor_noise, urdf_efforts,
    },
    reference::mass_and_bias,
    FileValues, MujocoPlant, Replay, WARNINGS,
};

impl MujocoPlant {
    pub(super) fn new(
        mut config: PlantConfig,
        base: &Path,
        wanted: &[String],
        load: &LoadOptions,
    ) -> Result<Self> {
        let path = config.model_path(base);
        // Mesh files that are missing leave their geoms out (with a notice) when no body
        // needs them for its inertia: the dynamics are the file's own.
        let (mut m, mut notices) = dynamics_model(&path, load)?;
        let (table, arm) = arm_joints(&m, &path, wanted)?;
        check_couplings(&m, &table, &arm.ids)?;
        switch_off_actuators(&mut m, &arm.ids, &mut notices);
        let file = FileValues::read(&m);
        let substeps = set_timing(&mut m, &config)?;
        config.perturbation = expand_perturbation(&m, &table, &arm, &config.perturbation)?;
        let p = &config.perturbation;
        perturb_bodies(&mut m, &p.bodies)?;
        let mut from_model = model_limits(&m, &arm.ids);
        urdf_efforts(&path, &arm.names, &mut from_model);
        let ranges = joint_ranges(&m, &arm.ids);
        let torque_limit = perturb_joints(
            &mut m,
            &p.joints,
            &table.dof_adr,
            &arm.ids,
            from_model.clone(),
        )?;
        if let Some(pl) = &p.payload {
            add_payload(
                &mut m,
                pl,
                *arm.ids.last().unwrap_or(&0),
                &mut notices,
                load,
            )?;
        }
        check_moving_bodies(&m)?;
        skip_stages_that_do_nothing(&mut m);
        check_disturbances(
            &p.disturbance,
            &arm.names,
            m.opt().timestep * substeps as f64,
        )?;
        let n = arm.names.len();
        let index = |name: &str| arm.names.iter().position(|j| j == name).unwrap_or(0);
        let disturbance = Disturbance::new(&p.disturbance, index, config.seed);
        let (q_std, qd_std) = sensor_noise(p.sensor_noise.as_ref(), n)?;
        let slide: Vec<bool> = arm
            .ids
            .iter()
            .map(|&j| m.jnt_type()[j] == mjtJoint::mjJNT_SLIDE)
            .collect();
        let sampling = Sampling::build(
            &config.sampling,
            m.opt().timestep,
            substeps,
            &slide,
            qd_std.iter().any(|&s| s > 0.0),
        )?;

        // Derived constants (subtree masses, invweights, ...) after the changes.
        {
            let mut tmp = MjData::new(&mut m);
            tmp.set_const();
        }
        let hold_qpos = m.qpos0().to_vec();
        let hold_ctrl = vec![0.0; m.nu() as usize];
        let model = Arc::new(m);
        let data = MjData::new(model.clone());
        let seed = config.seed;
        let mut plant = MujocoPlant {
            data,
            model,
            path,
            config,
            all_joints: table,
            hold_qpos,
            hold_ctrl,
            arm_ids: arm.ids,
            joints: arm.names,
            qpos_adr: arm.qpos_adr,
            dof_adr: arm.dof_adr,
            substeps,
            disturbance,
            torque_limit,
            limits_in_file: from_model,
            ranges,
            q_std,
            qd_std,
            noise: rng(seed, STREAM_SENSOR),
            sampling,
            physics_step: 0,
            notices,
            file,
            xi: vec![0.0; n],
            warnings_seen: [0; WARNINGS],
            noted: Vec::new(),
        };
        let q0: Vec<f64> = plant
            .qpos_adr
            .iter()
            .map(|&a| plant.model.qpos0()[a])
            .collect();
        plant.reset(&q0, &vec![0.0; n])?;
        Ok(plant)
    }

    /// The compiled (perturbed) MuJoCo model, for the inventory and the renderer.
    pub(crate) fn model(&self) -> &MjModel {
        &self.model
    }

    /// A shared handle on the compiled model, for the renderer.
    pub(crate) fn model_handle(&self) -> Arc<MjModel> {
        self.model.clone()
    }

    /// qpos address of each arm joint.
    pub(crate) fn qpos_addresses(&self) -> &[usize] {
        &self.qpos_adr
    }

    /// The model file the plant was loaded from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn config(&self) -> &PlantConfig {
        &self.config
    }

    /// The compiled model's values after the perturbations (what the simulation uses).
    pub fn compiled_values(&self) -> FileValues {
        FileValues::read(&self.model)
    }

    /// Index of a body of the compiled model, by name.
    pub fn body_index(&self, name: &str) -> Option<usize> {
        if name.contains('\0') {
            return None;
        }
        self.model.name_to_id(MjtObjBase::mjOBJ_BODY, name)
    }

    /// The model file's values before perturbation.
    pub(crate) fn file_values(&self) -> &FileValues {
        &self.file
    }

    /// Notices raised while loading (e.g. servos switched off).
    pub fn notices(&self) -> &[String] {
        &self.notices
    }

    /// Torque limits the model file declares per joint (infinite where none), from its
    /// switched-off actuators and joint actuator force ranges.
    pub fn model_torque_limits(&self) -> &[f64] {
        &self.limits_in_file
    }

    /// The arm joints' values in the model file's keyframe `name` (an MJCF `<key>`); the
    /// message lists the keyframes there are.
    pub fn keyframe(&self, key: &str, name: &str) -> Result<Vec<f64>> {
        let m = &self.model;
        let nkey = m.nkey() as usize;
        let names: Vec<String> = (0..nkey)
            .map(|k| name_of(m, MjtObjBase::mjOBJ_KEY, k))
            .collect();
        let Some(k) = names.iter().position(|n| n == name) else {
            let have = if names.is_empty() {
                "none".to_string()
            } else {
                names.join(", ")
            };
            return Err(cfg_err(format!(
                "{key} = \"{name}\": {} has no keyframe of that name (keyframes: {have})",
                self.path.display()
            )));
        };
        let nq = m.nq() as usize;
        let row = &m.key_qpos()[k * nq..(k + 1) * nq];
        Ok(self.qpos_adr.iter().map(|&a| row[a]).collect())
    }

    /// Holds the uncontrolled joints at keyframe `name` from now on: every reset puts them at
    /// its `qpos` and the actuators that stay on at its `ctrl`.
    pub(crate) fn hold_keyframe(&mut self, key: &str, name: &str) -> Result<()> {
        self.keyframe(key, name)?;
        let m = &self.model;
        let k = (0..m.nkey() as usize)
            .position(|k| name_of(m, MjtObjBase::mjOBJ_KEY, k) == name)
            .unwrap_or(0);
        let (nq, nu) = (m.nq() as usize, m.nu() as usize);
        self.hold_qpos = m.key_qpos()[k * nq..(k + 1) * nq].to_vec();
        // The joints held at the keyframe (not the arm's: the scenario checks those, numbered
        // as the arm's) must start inside their ranges too.
        for j in 0..m.njnt() as usize {
            let hinge_or_slide = matches!(
                m.jnt_type()[j],
                mjtJoint::mjJNT_HINGE | mjtJoint::mjJNT_SLIDE
            );
            if self.arm_ids.contains(&j) || !hinge_or_slide || !m.jnt_limited()[j] {
                continue;
            }
            let v = self.hold_qpos[m.jnt_qposadr()[j] as usize];
            let [lo, hi] = m.jnt_range()[j];
            let tol = crate::util::validate::START_RANGE_TOLERANCE;
            if v < lo - tol || v > hi + tol {
                return Err(cfg_err(format!(
                    "{key} = \"{name}\": held joint '{}' starts at {v}, outside its range [{lo}, {hi}] in {}",
                    name_of(m, MjtObjBase::mjOBJ_JOINT, j),
                    self.path.display()
                )));
            }
        }
        self.hold_ctrl = m.key_ctrl()[k * nu..(k + 1) * nu].to_vec();
        let q = self.true_state().q;
        self.reset(&q, &vec![0.0; q.len()])
    }

    /// MuJoCo joint id of each controlled joint.
    pub(crate) fn joint_ids(&self) -> Vec<usize> {
        self.arm_ids.clone()
    }

    /// The qpos every reset starts from before the arm's joints are set.
    pub(crate) fn held_qpos(&self) -> &[f64] {
        &self.hold_qpos
    }

    /// Every joint of the model, in MuJoCo's order, with the joint above each (`None`: the
    /// world) and the position it is held at (the first qpos entry of the joint).
    pub fn all_joints(&self) -> Vec<(String, Option<usize>, f64)> {
        let t = &self.all_joints;
        (0..t.names.len())
            .map(|j| {
                (
                    t.names[j].clone(),
                    t.parent[j],
                    self.hold_qpos[t.qpos_adr[j]],
                )
            })
            .collect()
    }

    /// The current position of every joint of the model (the first qpos entry of each).
    pub fn all_positions(&self) -> Vec<f64> {
        let q = self.data.qpos();
        self.all_joints.qpos_adr.iter().map(|&a| q[a]).collect()
    }

    /// The model file's range of each joint (`None`: unlimited).
    pub fn joint_ranges(&self) -> &[Option<(f64, f64)>] {
        &self.ranges
    }

    /// Torque limit per joint (infinite where none is declared), applied to every command:
    /// the model file's, or a `torque_limit` perturbation's.
    pub fn torque_limits(&self) -> &[f64] {
        &self.torque_limit
    }

    /// The integrator of the compiled model.
    pub fn integrator(&self) -> Option<Integrator> {
        integrator_of_code(self.model.opt().integrator)
    }

    /// Physics timestep [s].
    pub fn timestep(&self) -> f64 {
        self.model.opt().timestep
    }

    /// Physics steps per control period.
    /// Computation delay of `[plant.sampling]` [s] (0 without one).
    pub fn delay(&self) -> f64 {
        self.sampling.delay_s(self.timestep())
    }

    pub fn substeps(&self) -> usize {
        self.substeps
    }

    pub fn disturbance(&self) -> &Disturbance {
        &self.disturbance
    }

    pub fn sensor_noise(&self) -> (&[f64], &[f64]) {
        (&self.q_std, &self.qd_std)
    }

    /// Restarts the plant's random streams from another seed (e.g. per Monte-Carlo sample).
    pub fn reseed(&mut self, seed: u64) {
        self.config.seed = seed;
        self.disturbance = Disturbance::new(
            &self.config.perturbation.disturbance,
            |name| self.joints.iter().position(|j| j == name).unwrap_or(0),
            seed,
        );
        self.noise = rng(seed, STREAM_SENSOR);
        // A plant without disturbance terms never writes Xi again (apply skips it).
        self.xi.iter_mut().for_each(|x| *x = 0.0);
    }

    /// Wall time of bare `mj_step` calls that replay a run open loop: from `(q0, qd0)`, each
    /// control period's applied torques `taus` (row-major, one row per control step) held
    /// for the substeps, minus the plant's disturbance at each physics step, exactly the
    /// generalized force the closed loop wrote. MuJoCo is deterministic, so the replay
    /// follows the closed loop's trajectory bit for bit (joint limits, contacts and all) and
    /// the two timings compare like with like. The forces are computed before the clock
    /// starts: the timed loop is the MuJoCo step and the write of its input. The plant is
    /// reset afterwards; the joint positions the replay ended at are returned with the time.
    pub fn time_replay(&mut self, q0: &[f64], qd0: &[f64], taus: &[f64]) -> Result<Replay> {
        let n = self.dof();
        self.reset(q0, qd0)?;
        let dt = self.timestep();
        let mut forces = Vec::with_capacity(taus.len() * self.substeps);
        let mut xi = vec![0.0; n];
        // MjData's clock: a running sum of timesteps, as the closed loop read it.
        let mut t = self.data.time();
        for row in taus.chunks_exact(n) {
            for _ in 0..self.substeps {
                self.disturbance.eval(t, &mut xi);
                t += dt;
                forces.extend(row.iter().zip(&xi).map(|(a, x)| a - x));
            }
        }
        let t0 = std::time::Instant::now();
        self.bare_replay_steps(&forces);
        let elapsed = t0.elapsed();
        let q_end = self.true_state().q;
        self.reset(q0, qd0)?;
        Ok(Replay { elapsed, q_end })
    }

    /// Bare `mj_step`s under the given generalized forces (one row of `dof()` entries per
    /// physics step). Never inlined, so an instruction counter can attribute its cost (the
    /// instruction benchmark reads this function's inclusive count).
    #[inline(never)]
    fn bare_replay_steps(&mut self, forces: &[f64]) {
        for row in forces.chunks_exact(self.dof()) {
            let qfrc = self.data.qfrc_applied_mut();
            for (i, &a) in self.dof_adr.iter().enumerate() {
                qfrc[a] = row[i];
            }
            self.data.step();
        }
    }

    /// Index of the MuJoCo dof of each arm joint.
    pub fn dof_addresses(&self) -> &[usize] {
        &self.dof_adr
    }

    /// MuJoCo's joint-space inertia and bias (qfrc_bias = C qd + G) at a state, on the
    /// plant's compiled model. Uses a scratch MjData; the plant's state is untouched.
    pub fn mass_and_bias(&self, q: &[f64], qd: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
        crate::util::validate::vector("q", q, Some(self.dof()), Sign::Any, Kind::State)?;
        crate::util::validate::vector("qd", qd, Some(self.dof()), Sign::Any, Kind::State)?;
        mass_and_bias(&self.model, &self.qpos_adr, &self.dof_adr, q, qd)
    }

    /// One control period with a computation delay: `applied` (the clipped command) enters
    /// the delay line, every physics step applies the command in effect then, and `applied`
    /// becomes the torque in effect at the period's start.
    pub(super) fn apply_delayed(&mut self, applied: &mut [f64]) -> Result<()> {
        let Some(line) = self.sampling.delay.as_mut() else {
            return Ok(());
        };
        line.issue(self.physics_step, applied);
        applied.copy_from_slice(line.at(self.physics_step));
        for _ in 0..self.substeps {
            let t = self.data.time();
            self.disturbance.eval(t, &mut self.xi);
            let Some(line) = self.sampling.delay.as_mut() else {
                return Ok(());
            };
            let tau = line.at(self.physics_step);
            for (i, &a) in self.dof_adr.iter().enumerate() {
                self.data.qfrc_applied_mut()[a] = tau[i] - self.xi[i];
            }
            self.data.step();
            self.physics_step += 1;
            self.check_health()?;
        }
        Ok(())
    }
}
