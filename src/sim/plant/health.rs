//! Divergence and warnings: MuJoCo's warning counters read after each physics step.

use mujoco_rs::mujoco_c::mjtWarning;

use crate::util::error::{DivergenceReason, Error, Result};

use super::MujocoPlant;

/// Warnings that do not stop a run but are reported with the time they were raised.
const NOTED: [(mjtWarning, &str); 3] = [
    (mjtWarning::mjWARN_CONTACTFULL, "contact buffer full"),
    (mjtWarning::mjWARN_CNSTRFULL, "constraint buffer full"),
    (mjtWarning::mjWARN_BADCTRL, "invalid control"),
];

const WATCHED: [(mjtWarning, &str); 4] = [
    (
        mjtWarning::mjWARN_BADQACC,
        "unstable accelerations (NaN, Inf or huge value in qacc)",
    ),
    (
        mjtWarning::mjWARN_BADQVEL,
        "unstable velocities (NaN, Inf or huge value in qvel)",
    ),
    (
        mjtWarning::mjWARN_BADQPOS,
        "unstable positions (NaN, Inf or huge value in qpos)",
    ),
    (
        mjtWarning::mjWARN_INERTIA,
        "a body's inertia is not positive definite",
    ),
];

impl MujocoPlant {
    pub(super) fn check_health(&mut self) -> Result<()> {
        let t = self.data.time();
        let w = self.data.warning();
        for (kind, what) in NOTED {
            let k = kind as usize;
            if w[k].number > self.warnings_seen[k] {
                self.warnings_seen[k] = w[k].number;
                self.noted.push((t, format!("MuJoCo warning: {what}")));
            }
        }
        for (kind, what) in WATCHED {
            let k = kind as usize;
            if w[k].number > self.warnings_seen[k] {
                self.warnings_seen[k] = w[k].number;
                return Err(Error::Diverged {
                    time: t,
                    reason: DivergenceReason::MujocoWarning(what),
                });
            }
        }
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        if qpos.iter().chain(qvel.iter()).any(|v| !v.is_finite()) {
            return Err(Error::Diverged {
                time: t,
                reason: DivergenceReason::NonFiniteState,
            });
        }
        Ok(())
    }
}
