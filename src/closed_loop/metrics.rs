//! Tracking metrics per joint.
//!
//! Integrals use the control period as the step (the torque is held over each period, so the
//! effort integral is exact for the applied torque). Step metrics follow python-control's
//! `step_info` definitions, with the final value taken as the step target (what the
//! controller was asked to reach) and the response measured from the step's start value:
//! rise time from 10 % to 90 % of the step, settling time when the response enters and stays
//! within 2 % of the step size around the target (from the step time), overshoot as the peak
//! beyond the target in percent of the step.

use serde::{Deserialize, Serialize};

use crate::closed_loop::RunLog;
use crate::reference::StepInfo;

/// Metrics of one joint. The `*_deg` fields are in the joint's display unit and the `*_rad`
/// fields in its SI unit: deg and rad for a revolute joint, mm and m for a prismatic one
/// (metrics.json names them `*_mm` and `*_m` there).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointMetrics {
    pub rmse_deg: f64,
    pub rmse_rad: f64,
    pub max_abs_deg: f64,
    pub max_abs_rad: f64,
    /// Mean |e| over the steady-state window.
    pub ss_mean_abs_deg: f64,
    pub ss_mean_abs_rad: f64,
    /// Max |e| over the steady-state window.
    pub ss_max_abs_deg: f64,
    pub ss_max_abs_rad: f64,
    /// Integral of |e| dt [rad s].
    pub iae: f64,
    /// Integral of t |e| dt [rad s^2].
    pub itae: f64,
    pub settling_time_s: Option<f64>,
    pub rise_time_s: Option<f64>,
    pub overshoot_pct: Option<f64>,
    /// Integral of tau^2 dt [N^2 m^2 s], applied torque.
    pub effort: f64,
    /// Peak |tau| [N m], applied torque.
    pub peak_torque: f64,
    /// Time during which the torque limit clipped the command [s].
    pub saturation_time_s: f64,
}

/// Step-response figures of one signal (python-control's step_info definitions, see the
/// module doc). `t` and `y` start at the step time.
pub(crate) fn step_response(
    t: &[f64],
    y: &[f64],
    t_step: f64,
    y0: f64,
    target: f64,
) -> (Option<f64>, Option<f64>, Option<f64>) {
    let a = target - y0;
    if a == 0.0 || t.is_empty() {
        return (None, None, None);
    }
    let sg = a.signum();
    let frac = |v: f64| sg * (v - y0) / a.abs();
    let idx: Vec<usize> = (0..t.len()).filter(|&k| t[k] >= t_step).collect();
    if idx.is_empty() {
        return (None, None, None);
    }
    let first_at = |level: f64| idx.iter().copied().find(|&k| frac(y[k]) >= level);
    let rise = match (first_at(0.1), first_at(0.9)) {
        (Some(lo), Some(hi)) => Some(t[hi] - t[lo]),
        _ => None,
    };
    let band = 0.02 * a.abs();
    let settling = match idx.iter().rev().find(|&&k| (y[k] - target).abs() > band) {
        None => Some(0.0),
        Some(&last) if last + 1 < t.len() => Some(t[last + 1] - t_step),
        Some(_) => None,
    };
    let peak = idx
        .iter()
        .map(|&k| frac(y[k]))
        .fold(f64::NEG_INFINITY, f64::max);
    let overshoot = Some(((peak - 1.0) * 100.0).max(0.0));
    (rise, settling, overshoot)
}

/// Metrics of every joint of a run. `ss_window` is the length of the final window [s].
pub(crate) fn joint_metrics(
    log: &RunLog,
    period: f64,
    ss_window: f64,
    step: Option<&StepInfo>,
) -> Vec<JointMetrics> {
    let len = log.len();
    let t_end = len as f64 * period;
    let ss_from = t_end - ss_window;
    (0..log.n)
        .map(|j| {
            let e = log.error(j);
            let tau: Vec<f64> = log.joint(&log.tau, j).collect();
            let cmd: Vec<f64> = log.joint(&log.tau_cmd, j).collect();
            let count = len.max(1) as f64;
            let rmse = (e.iter().map(|v| v * v).sum::<f64>() / count).sqrt();
            let max_abs = e.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let ss: Vec<f64> = (0..len)
                .filter(|&k| log.t[k] >= ss_from)
                .map(|k| e[k].abs())
                .collect();
            let ss_mean = if ss.is_empty() {
                f64::NAN
            } else {
                ss.iter().sum::<f64>() / ss.len() as f64
            };
            // NaN, like the mean, when the window holds no sample (not a zero error).
            let ss_max = if ss.is_empty() {
                f64::NAN
            } else {
                ss.iter().fold(0.0f64, |m, v| m.max(*v))
            };
            let iae = e.iter().map(|v| v.abs() * period).sum();
            let itae = e
                .iter()
                .zip(&log.t)
                .map(|(v, t)| t * v.abs() * period)
                .sum();
            let effort = tau.iter().map(|v| v * v * period).sum();
            let peak = tau.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let sat = tau.iter().zip(&cmd).filter(|(a, c)| a != c).count() as f64 * period;
            let (rise, settle, over) = match step {
                Some(s) => {
                    let y: Vec<f64> = log.joint(&log.q, j).collect();
                    step_response(&log.t, &y, s.time, s.start[j], s.target[j])
                }
                None => (None, None, None),
            };
            let deg = log.unit(j).display_scale();
            JointMetrics {
                rmse_deg: rmse * deg,
                rmse_rad: rmse,
                max_abs_deg: max_abs * deg,
                max_abs_rad: max_abs,
                ss_mean_abs_deg: ss_mean * deg,
                ss_mean_abs_rad: ss_mean,
                ss_max_abs_deg: ss_max * deg,
                ss_max_abs_rad: ss_max,
                iae,
                itae,
                settling_time_s: settle,
                rise_time_s: rise,
                overshoot_pct: over,
                effort,
                peak_torque: peak,
                saturation_time_s: sat,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log_of(e: &[f64], tau: &[f64], period: f64) -> RunLog {
        let mut log = RunLog::new(1);
        for (k, (&ek, &tk)) in e.iter().zip(tau).enumerate() {
            log.t.push(k as f64 * period);
            log.q.push(ek);
            log.q_ref.push(0.0);
            log.qd.push(0.0);
            log.qd_ref.push(0.0);
            log.tau.push(tk.clamp(-1.0, 1.0));
            log.tau_cmd.push(tk);
            log.lyapunov.push(None);
        }
        log
    }

    #[test]
    fn sine_error_has_the_textbook_rms_and_integrals() {
        // e = A sin(2 pi t) over whole periods: RMS = A / sqrt 2, IAE = 2 A / pi per second.
        let dt = 1e-4;
        let n = 20000; // 2 s
        let a = 0.01;
        let e: Vec<f64> = (0..n)
            .map(|k| a * (std::f64::consts::TAU * k as f64 * dt).sin())
            .collect();
        let tau: Vec<f64> = (0..n).map(|k| if k < n / 4 { 2.0 } else { 0.5 }).collect();
        let m = &joint_metrics(&log_of(&e, &tau, dt), dt, 1.0, None)[0];
        assert!((m.rmse_rad - a / 2f64.sqrt()).abs() < 1e-8);
        assert!((m.rmse_deg - m.rmse_rad.to_degrees()).abs() < 1e-12);
        assert!((m.max_abs_rad - a).abs() < 1e-8);
        assert!((m.iae - 2.0 * 2.0 * a / std::f64::consts::PI).abs() < 1e-6);
        // ITAE of |sin| over [0, 2]: mean |sin| (2/pi) times integral of t (= 2).
        assert!((m.itae - a * 2.0 / std::f64::consts::PI * 2.0).abs() < 1e-5);
        assert!((m.ss_mean_abs_rad - 2.0 * a / std::f64::consts::PI).abs() < 1e-6);
        // The command 2.0 was clipped to 1.0 for the first quarter: effort 0.5 * 1 + 1.5 * 0.25.
        assert!((m.effort - (0.5 * 1.0 + 1.5 * 0.25)).abs() < 1e-9);
        assert_eq!(m.peak_torque, 1.0);
        assert!((m.saturation_time_s - 0.5).abs() < 1e-9);
        assert_eq!(m.settling_time_s, None);
    }

    #[test]
    fn an_empty_steady_state_window_has_no_error_not_a_zero_one() {
        // A run with no sample (stopped at its first step) has nothing to measure there.
        let m = &joint_metrics(&log_of(&[], &[], 1e-3), 1e-3, 1.0, None)[0];
        assert!(m.ss_max_abs_deg.is_nan() && m.ss_max_abs_rad.is_nan());
        assert!(m.ss_mean_abs_deg.is_nan() && m.ss_mean_abs_rad.is_nan());
        let v = serde_json::to_value(m).unwrap();
        assert!(v["ss_max_abs_deg"].is_null() && v["ss_mean_abs_rad"].is_null());
    }

    #[test]
    fn first_order_step_response() {
        // y = 1 - exp(-t / T): rise 10-90 % = T ln 9, 2 % settling = T ln 50, no overshoot.
        let dt = 1e-4;
        let tc = 0.2;
        let t: Vec<f64> = (0..30000).map(|k| k as f64 * dt).collect();
        let y: Vec<f64> = t.iter().map(|t| 1.0 - (-t / tc).exp()).collect();
        let (rise, settle, over) = step_response(&t, &y, 0.0, 0.0, 1.0);
        assert!((rise.unwrap() - tc * 9f64.ln()).abs() < 2e-4);
        assert!((settle.unwrap() - tc * 50f64.ln()).abs() < 2e-4);
        assert_eq!(over, Some(0.0));
    }

    #[test]
    fn second_order_overshoot() {
        // Underdamped: overshoot = 100 exp(-zeta pi / sqrt(1 - zeta^2)).
        let (wn, z) = (10.0f64, 0.3f64);
        let wd = wn * (1.0 - z * z).sqrt();
        let dt = 1e-5;
        let t: Vec<f64> = (0..300000).map(|k| k as f64 * dt).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| {
                1.0 - (-z * wn * t).exp()
                    * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin())
            })
            .collect();
        // Negative step from 1 to 0.5 exercises the sign handling.
        let y2: Vec<f64> = y.iter().map(|v| 1.0 - 0.5 * v).collect();
        let want = 100.0 * (-z * std::f64::consts::PI / (1.0 - z * z).sqrt()).exp();
        let (_, settle, over) = step_response(&t, &y2, 0.0, 1.0, 0.5);
        assert!((over.unwrap() - want).abs() < 1e-3, "{over:?} vs {want}");
        assert!(settle.unwrap() > 0.0 && settle.unwrap() < 2.0);
    }
}
