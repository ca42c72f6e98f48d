//! The closed loop: every control period the controller reads the (noisy) measurement and the
//! reference, and its torque is held on the plant for one period (zero-order hold).

use serde::{Deserialize, Serialize};

use super::{Plant, State};
use crate::control::{Controller, Sample};
use crate::reference::Trajectory;
use crate::util::error::{DivergenceReason, Error, Result};

/// What one control step did. `q`, `qd` are the true state at `t`; `tau_cmd` is what the
/// controller asked for, `tau` what the plant applied over [t, t + period).
#[derive(Debug)]
pub struct StepRecord<'a> {
    pub t: f64,
    pub q: &'a [f64],
    pub qd: &'a [f64],
    pub q_ref: &'a [f64],
    pub qd_ref: &'a [f64],
    pub tau_cmd: &'a [f64],
    pub tau: &'a [f64],
    /// Lyapunov function of paper Eq. 30, for controllers that define it.
    pub lyapunov: Option<f64>,
}

/// Receives every control step (a log, a cost accumulator, ...).
pub trait Observer {
    fn record(&mut self, r: &StepRecord);
    /// Whether the records need the Lyapunov function (it costs a mass-matrix evaluation).
    fn wants_lyapunov(&self) -> bool {
        true
    }
}

/// Run settings.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub duration: f64,
    pub q0: Vec<f64>,
    pub qd0: Vec<f64>,
    /// A joint position beyond this magnitude counts as divergence [rad or m].
    pub angle_limit: f64,
}

/// Where and why a run stopped early; `reason` is a [`DivergenceReason`]'s message (the
/// text the metrics files and the Python front carry).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Divergence {
    pub time: f64,
    pub reason: String,
}

/// A simulator warning that did not stop the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimWarning {
    pub time: f64,
    pub warning: String,
}

/// How a run ended.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub steps: usize,
    pub diverged: Option<Divergence>,
    pub warnings: Vec<SimWarning>,
}

/// Number of control steps in `duration`.
pub(crate) fn step_count(duration: f64, period: f64) -> usize {
    (duration / period).round() as usize
}

/// Runs one closed loop from the initial state for `opts.duration`. Divergence ends the run
/// early and is reported in the outcome; other failures are errors.
pub fn simulate(
    plant: &mut dyn Plant,
    ctrl: &mut dyn Controller,
    reference: &dyn Trajectory,
    opts: &RunOptions,
    obs: &mut dyn Observer,
) -> Result<RunOutcome> {
    let n = plant.dof();
    if reference.dof() != n {
        return Err(Error::Config(format!(
            "the reference has {} joints but the plant has {n}",
            reference.dof()
        )));
    }
    plant.reset(&opts.q0, &opts.qd0)?;
    let period = plant.control_period();
    ctrl.start(period)?;
    let outcome = closed_loop(plant, ctrl, reference, opts, obs);
    // The controller ends with the run, however it ended (a process is reaped either way).
    let finished = ctrl.finish();
    let outcome = outcome?;
    finished?;
    Ok(outcome)
}

/// The loop of [`simulate`], on a reset plant and a started controller.
fn closed_loop(
    plant: &mut dyn Plant,
    ctrl: &mut dyn Controller,
    reference: &dyn Trajectory,
    opts: &RunOptions,
    obs: &mut dyn Observer,
) -> Result<RunOutcome> {
    let n = plant.dof();
    let period = plant.control_period();
    let steps = step_count(opts.duration, period);
    let mut x = Sample::zeros(n);
    let (mut qr, mut qdr, mut qddr) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut applied = vec![0.0; n];
    let mut tau = vec![0.0; n];
    let zero = State {
        q: vec![0.0; n],
        qd: vec![0.0; n],
    };
    let (mut truth, mut m) = (zero.clone(), zero);
    let want_v = obs.wants_lyapunov();
    for k in 0..steps {
        let t = k as f64 * period;
        plant.sense(&mut truth, &mut m);
        if let Some(j) = truth.q.iter().position(|q| q.abs() > opts.angle_limit) {
            return Ok(RunOutcome {
                steps: k,
                warnings: warnings(plant),
                diverged: Some(Divergence {
                    time: t,
                    reason: DivergenceReason::AngleLimit {
                        joint: j + 1,
                        position: truth.q[j],
                        limit: opts.angle_limit,
                    }
                    .to_string(),
                }),
            });
        }
        reference.eval(t, &mut qr, &mut qdr, &mut qddr);
        if qr.iter().chain(&qdr).chain(&qddr).any(|v| !v.is_finite()) {
            return Ok(RunOutcome {
                steps: k,
                warnings: warnings(plant),
                diverged: Some(Divergence {
                    time: t,
                    reason: DivergenceReason::NonFiniteReference {
                        keys: reference.keys_to_check(),
                    }
                    .to_string(),
                }),
            });
        }
        x.t = t;
        x.q.copy_from_slice(&m.q);
        x.qd.copy_from_slice(&m.qd);
        x.q_ref.copy_from_slice(&qr);
        x.qd_ref.copy_from_slice(&qdr);
        x.qdd_ref.copy_from_slice(&qddr);
        ctrl.try_torque(&x, &mut tau)?;
        let v = if want_v { ctrl.lyapunov(&x) } else { None };
        if let Err(e) = plant.apply(&tau, &mut applied) {
            return match e {
                Error::Diverged { time, reason } => Ok(RunOutcome {
                    steps: k,
                    warnings: warnings(plant),
                    diverged: Some(Divergence {
                        time,
                        reason: reason.to_string(),
                    }),
                }),
                other => Err(other),
            };
        }
        obs.record(&StepRecord {
            t,
            q: &truth.q,
            qd: &truth.qd,
            q_ref: &qr,
            qd_ref: &qdr,
            tau_cmd: &tau,
            tau: &applied,
            lyapunov: v,
        });
    }
    Ok(RunOutcome {
        steps,
        diverged: None,
        warnings: warnings(plant),
    })
}

fn warnings(plant: &mut dyn Plant) -> Vec<SimWarning> {
    plant
        .take_warnings()
        .into_iter()
        .map(|(time, warning)| SimWarning { time, warning })
        .collect()
}

/// What a joint moves in: an angle (revolute) or a length (prismatic). Sets the units of
/// CSV headers, metrics keys and figure axes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JointUnit {
    #[default]
    Angle,
    Length,
}

impl JointUnit {
    /// SI unit of a position: rad or m.
    pub(crate) fn si(self) -> &'static str {
        match self {
            JointUnit::Angle => "rad",
            JointUnit::Length => "m",
        }
    }

    /// The unit errors are reported in: deg or mm.
    pub fn display(self) -> &'static str {
        match self {
            JointUnit::Angle => "deg",
            JointUnit::Length => "mm",
        }
    }

    /// Factor from the SI unit to the display unit.
    pub(crate) fn display_scale(self) -> f64 {
        match self {
            JointUnit::Angle => 180.0 / std::f64::consts::PI,
            JointUnit::Length => 1000.0,
        }
    }

    /// Unit of the generalised force: N_m or N (file-name safe).
    pub fn force(self) -> &'static str {
        match self {
            JointUnit::Angle => "N_m",
            JointUnit::Length => "N",
        }
    }
}

/// The whole record of a run, one row per control step.
#[derive(Debug, Clone, Default)]
pub struct RunLog {
    pub n: usize,
    /// Unit of each joint (empty: every joint an angle).
    pub units: Vec<JointUnit>,
    pub t: Vec<f64>,
    /// Row-major per step: n entries each.
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub q_ref: Vec<f64>,
    pub qd_ref: Vec<f64>,
    pub tau_cmd: Vec<f64>,
    pub tau: Vec<f64>,
    pub lyapunov: Vec<Option<f64>>,
}

impl RunLog {
    pub fn new(n: usize) -> Self {
        RunLog {
            n,
            ..Default::default()
        }
    }

    /// Bytes of a log of `steps` rows of `n` joints: six joint vectors, the time and the
    /// Lyapunov value per row.
    pub fn bytes(n: usize, steps: usize) -> u64 {
        let row = 6 * n as u64 * 8 + 8 + std::mem::size_of::<Option<f64>>() as u64;
        row.saturating_mul(steps as u64)
    }

    /// [`RunLog::with_capacity`], failing with an error naming the bytes when memory cannot
    /// be had, instead of aborting the process.
    pub(crate) fn try_with_capacity(n: usize, steps: usize) -> Result<Self> {
        let oom = |_| {
            Error::Config(format!(
                "a run log of {steps} control steps x {n} joints needs {} MiB, which cannot be \
                 allocated; shorten the run or lengthen plant.control_period",
                Self::bytes(n, steps) >> 20
            ))
        };
        let mut log = RunLog::new(n);
        let rows = n.checked_mul(steps).ok_or(()).map_err(oom)?;
        for v in [
            &mut log.q,
            &mut log.qd,
            &mut log.q_ref,
            &mut log.qd_ref,
            &mut log.tau_cmd,
            &mut log.tau,
        ] {
            v.try_reserve_exact(rows).map_err(|_| oom(()))?;
        }
        log.t.try_reserve_exact(steps).map_err(|_| oom(()))?;
        log.lyapunov.try_reserve_exact(steps).map_err(|_| oom(()))?;
        Ok(log)
    }

    /// A log with room for `steps` rows, so that recording never reallocates.
    pub fn with_capacity(n: usize, steps: usize) -> Self {
        let v = || Vec::with_capacity(n * steps);
        RunLog {
            n,
            units: Vec::new(),
            t: Vec::with_capacity(steps),
            q: v(),
            qd: v(),
            q_ref: v(),
            qd_ref: v(),
            tau_cmd: v(),
            tau: v(),
            lyapunov: Vec::with_capacity(steps),
        }
    }

    pub fn len(&self) -> usize {
        self.t.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Joint `j`'s channel of a row-major signal.
    pub fn joint<'a>(&self, sig: &'a [f64], j: usize) -> impl Iterator<Item = f64> + 'a {
        let n = self.n;
        sig.iter().skip(j).step_by(n).copied()
    }

    /// Unit of joint j.
    pub fn unit(&self, j: usize) -> JointUnit {
        self.units.get(j).copied().unwrap_or_default()
    }

    /// Tracking error of joint j at each step.
    pub fn error(&self, j: usize) -> Vec<f64> {
        self.joint(&self.q, j)
            .zip(self.joint(&self.q_ref, j))
            .map(|(a, b)| a - b)
            .collect()
    }

    /// CSV with a header row naming SI units, per joint (rad or m, N m or N).
    pub fn to_csv(&self) -> String {
        let n = self.n;
        let mut cols = vec!["t_s".to_string()];
        for (sig, what) in [
            ("q", 0),
            ("qd", 1),
            ("q_ref", 0),
            ("qd_ref", 1),
            ("e", 0),
            ("tau_cmd", 2),
            ("tau", 2),
        ] {
            for j in 0..n {
                let u = self.unit(j);
                let unit = match what {
                    0 => u.si().to_string(),
                    1 => format!("{}_per_s", u.si()),
                    _ => u.force().to_string(),
                };
                cols.push(format!("{sig}{}_{unit}", j + 1));
            }
        }
        cols.push("V_J".into());
        let mut out = cols.join(",");
        out.push('\n');
        let mut row = Vec::with_capacity(cols.len());
        for k in 0..self.len() {
            row.clear();
            row.push(self.t[k].to_string());
            let r = k * n..(k + 1) * n;
            for sig in [&self.q, &self.qd, &self.q_ref, &self.qd_ref] {
                row.extend(sig[r.clone()].iter().map(|v| v.to_string()));
            }
            row.extend((0..n).map(|j| (self.q[k * n + j] - self.q_ref[k * n + j]).to_string()));
            for sig in [&self.tau_cmd, &self.tau] {
                row.extend(sig[r.clone()].iter().map(|v| v.to_string()));
            }
            row.push(self.lyapunov[k].map(|v| v.to_string()).unwrap_or_default());
            out.push_str(&row.join(","));
            out.push('\n');
        }
        out
    }
}

impl Observer for RunLog {
    fn record(&mut self, r: &StepRecord) {
        self.t.push(r.t);
        self.q.extend_from_slice(r.q);
        self.qd.extend_from_slice(r.qd);
        self.q_ref.extend_from_slice(r.q_ref);
        self.qd_ref.extend_from_slice(r.qd_ref);
        self.tau_cmd.extend_from_slice(r.tau_cmd);
        self.tau.extend_from_slice(r.tau);
        self.lyapunov.push(r.lyapunov);
    }
}
