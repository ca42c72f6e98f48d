//! The plant the closed loop runs: reset, sense and apply.

use crate::closed_loop::disturbance::{normal, rng};
use crate::sim::{Plant, State};
use crate::util::error::{DivergenceReason, Error, Result};
use crate::util::seeds::STREAM_SENSOR;
use crate::util::validate::{Kind, Sign};

use super::{MujocoPlant, WARNINGS};

impl Plant for MujocoPlant {
    fn dof(&self) -> usize {
        self.joints.len()
    }

    fn joint_names(&self) -> &[String] {
        &self.joints
    }

    fn control_period(&self) -> f64 {
        self.timestep() * self.substeps as f64
    }

    fn time(&self) -> f64 {
        self.data.time()
    }

    fn reset(&mut self, q0: &[f64], qd0: &[f64]) -> Result<()> {
        crate::util::validate::vector("q0", q0, Some(self.dof()), Sign::Any, Kind::State)?;
        crate::util::validate::vector("qd0", qd0, Some(self.dof()), Sign::Any, Kind::State)?;
        self.data.reset();
        self.data.qpos_mut().copy_from_slice(&self.hold_qpos);
        self.data.ctrl_mut().copy_from_slice(&self.hold_ctrl);
        for (i, &a) in self.qpos_adr.iter().enumerate() {
            self.data.qpos_mut()[a] = q0[i];
        }
        for (i, &a) in self.dof_adr.iter().enumerate() {
            self.data.qvel_mut()[a] = qd0[i];
        }
        self.data.forward();
        self.warnings_seen = [0; WARNINGS];
        self.noted.clear();
        self.noise = rng(self.config.seed, STREAM_SENSOR);
        self.sampling.reset();
        self.physics_step = 0;
        Ok(())
    }

    fn true_state(&self) -> State {
        State {
            q: self.qpos_adr.iter().map(|&a| self.data.qpos()[a]).collect(),
            qd: self.dof_adr.iter().map(|&a| self.data.qvel()[a]).collect(),
        }
    }

    fn sense(&mut self, truth: &mut State, measured: &mut State) {
        let (qpos, qvel) = (self.data.qpos(), self.data.qvel());
        let n = self.qpos_adr.len();
        let (tq, tqd) = (&mut truth.q[..n], &mut truth.qd[..n]);
        let (mq, mqd) = (&mut measured.q[..n], &mut measured.qd[..n]);
        for i in 0..n {
            tq[i] = qpos[self.qpos_adr[i]];
            tqd[i] = qvel[self.dof_adr[i]];
            mq[i] = tq[i];
            mqd[i] = tqd[i];
        }
        for i in 0..n {
            if self.q_std[i] > 0.0 {
                mq[i] += self.q_std[i] * normal(&mut self.noise);
            }
            if self.qd_std[i] > 0.0 {
                mqd[i] += self.qd_std[i] * normal(&mut self.noise);
            }
        }
        self.sampling.sense(mq, mqd);
    }

    fn apply(&mut self, tau: &[f64], applied: &mut [f64]) -> Result<()> {
        if let Some(i) = tau.iter().position(|v| !v.is_finite()) {
            return Err(Error::Diverged {
                time: self.data.time(),
                reason: DivergenceReason::NonFiniteTorque { joint: i + 1 },
            });
        }
        for i in 0..tau.len() {
            let lim = self.torque_limit[i];
            applied[i] = tau[i].clamp(-lim, lim);
        }
        if self.sampling.delay.is_some() {
            return self.apply_delayed(applied);
        }
        for _ in 0..self.substeps {
            if !self.disturbance.is_empty() {
                self.disturbance.eval(self.data.time(), &mut self.xi);
            }
            let qfrc = self.data.qfrc_applied_mut();
            for ((&a, &tau), &xi) in self.dof_adr.iter().zip(&*applied).zip(&self.xi) {
                qfrc[a] = tau - xi;
            }
            self.data.step();
            self.check_health()?;
        }
        Ok(())
    }

    fn take_warnings(&mut self) -> Vec<(f64, String)> {
        std::mem::take(&mut self.noted)
    }
}
