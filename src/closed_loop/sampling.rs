//! Sampled-data effects between the arm and a digital controller (docs/sampled_data.md):
//! encoder quantisation of the sensed position, velocity from the differentiated position
//! through a first-order low-pass, and a computation delay on the commanded torque.
//!
//! Notation: T is the control period, dt the physics timestep, k the control sample.
//! - Quantiser (mid-tread, resolution `delta` = 2 pi / N rad for N counts/rev, 1 / N m for
//!   N counts/m): `q_s = delta round(q / delta)`, so `|q_s - q| <= delta / 2`.
//! - Velocity filter (the "dirty derivative" `w_c s / (s + w_c)`, `w_c = 2 pi f_c`): the
//!   backward difference `v_k = (q_s,k - q_s,k-1) / T` held over the period drives
//!   `y' = w_c (v - y)`, whose exact discretisation is `y_k = a y_k-1 + (1 - a) v_k`,
//!   `a = exp(-w_c T)`. Before the first sample `q_s,-1 = q_s,0` and `y_-1 = 0`: the
//!   estimate starts at rest.
//! - Delay line: a command issued at physics step i is applied from step i + d
//!   (`d = delay / dt`); until then the previous command is held, and zero before the first.
//!
//! MuJoCo-free: the plant owns one of each and calls them in its sense and apply.

use std::f64::consts::PI;

use crate::config::plant::{EncoderCounts, SamplingConfig, VelocitySource};
use crate::util::error::Result;
use crate::util::validate::{config, show};

/// Rounds positions to whole encoder counts, per joint (`delta = 0`: not quantised).
#[derive(Debug, Clone)]
pub struct Quantiser {
    /// Resolution per joint [rad or m]; 0 leaves the joint unquantised.
    delta: Vec<f64>,
}

impl Quantiser {
    /// From counts per revolution (`slide[j] == false`) or per metre (`slide[j] == true`).
    pub(crate) fn from_counts(counts: &[f64], slide: &[bool]) -> Self {
        let delta = counts
            .iter()
            .zip(slide)
            .map(|(&c, &s)| if s { 1.0 / c } else { 2.0 * PI / c })
            .collect();
        Quantiser { delta }
    }

    /// `q_s = delta round(q / delta)` for joint j.
    pub(crate) fn quantise(&self, j: usize, q: f64) -> f64 {
        let d = self.delta[j];
        if d > 0.0 {
            d * (q / d).round()
        } else {
            q
        }
    }
}

/// First-order low-pass of the backward difference of the sensed position, per joint.
#[derive(Debug, Clone)]
pub struct VelocityFilter {
    /// `a = exp(-2 pi f_c T)`.
    a: f64,
    period: f64,
    prev: Vec<f64>,
    y: Vec<f64>,
    started: bool,
}

impl VelocityFilter {
    /// A filter of cut-off `cutoff_hz` run once per `period` seconds, for `n` joints.
    pub fn new(cutoff_hz: f64, period: f64, n: usize) -> Self {
        VelocityFilter {
            a: (-2.0 * PI * cutoff_hz * period).exp(),
            period,
            prev: vec![0.0; n],
            y: vec![0.0; n],
            started: false,
        }
    }

    /// The pole `a` of the discrete filter.
    pub fn pole(&self) -> f64 {
        self.a
    }

    /// Back to rest: the next sample starts the difference afresh.
    pub fn reset(&mut self) {
        self.started = false;
        self.y.iter_mut().for_each(|v| *v = 0.0);
    }

    /// Takes the sensed positions of one control sample and writes the velocity estimate.
    pub fn update(&mut self, q_s: &[f64], qd_est: &mut [f64]) {
        if !self.started {
            self.prev.copy_from_slice(q_s);
            self.started = true;
        }
        for j in 0..q_s.len() {
            let v = (q_s[j] - self.prev[j]) / self.period;
            self.y[j] = self.a * self.y[j] + (1.0 - self.a) * v;
            self.prev[j] = q_s[j];
            qd_est[j] = self.y[j];
        }
    }
}

/// Commands in flight: each becomes the applied torque `delay_steps` physics steps after it
/// was issued. Preallocated: the hot path allocates nothing.
#[derive(Debug, Clone)]
pub struct DelayLine {
    n: usize,
    delay_steps: u64,
    /// Ring of pending commands (`n` values each) and the physics step each is due.
    slots: Vec<f64>,
    due: Vec<u64>,
    head: usize,
    len: usize,
    /// The torque in effect now.
    current: Vec<f64>,
}

impl DelayLine {
    /// A delay of `delay_steps` physics steps for commands issued every `substeps` steps.
    pub fn new(n: usize, delay_steps: u64, substeps: usize) -> Self {
        let cap = (delay_steps as usize).div_ceil(substeps.max(1)) + 1;
        DelayLine {
            n,
            delay_steps,
            slots: vec![0.0; cap * n],
            due: vec![0; cap],
            head: 0,
            len: 0,
            current: vec![0.0; n],
        }
    }

    /// Delay in physics steps.
    pub(crate) fn delay_steps(&self) -> u64 {
        self.delay_steps
    }

    /// Nothing in flight and zero torque in effect.
    pub fn reset(&mut self) {
        self.head = 0;
        self.len = 0;
        self.current.iter_mut().for_each(|v| *v = 0.0);
    }

    /// Issues `tau` at physics step `step`.
    pub fn issue(&mut self, step: u64, tau: &[f64]) {
        let cap = self.due.len();
        if self.len == cap {
            // Cannot happen with commands issued once per period; the oldest would be due.
            self.pop();
        }
        let slot = (self.head + self.len) % cap;
        self.slots[slot * self.n..(slot + 1) * self.n].copy_from_slice(tau);
        self.due[slot] = step + self.delay_steps;
        self.len += 1;
    }

    fn pop(&mut self) {
        let h = self.head;
        self.current
            .copy_from_slice(&self.slots[h * self.n..(h + 1) * self.n]);
        self.head = (h + 1) % self.due.len();
        self.len -= 1;
    }

    /// The torque in effect at physics step `step` (every command due by then has arrived).
    pub fn at(&mut self, step: u64) -> &[f64] {
        while self.len > 0 && self.due[self.head] <= step {
            self.pop();
        }
        &self.current
    }
}

/// The sampled-data effects of one plant, built from `[plant.sampling]`.
#[derive(Debug, Clone, Default)]
pub struct Sampling {
    pub quantiser: Option<Quantiser>,
    pub filter: Option<VelocityFilter>,
    pub delay: Option<DelayLine>,
}

impl Sampling {
    /// Checks and builds `[plant.sampling]` for an arm whose joint j is a slide when
    /// `slide[j]`, stepped every `dt` seconds, `substeps` steps per control period.
    /// `qd_noise`: whether `sensor_noise.qd_std` declares velocity noise (which a filtered
    /// velocity has no use for). Fails, naming the key, on a delay that is negative, not
    /// finite or not a whole number of physics steps; on encoder counts that are not finite
    /// and positive or not one per joint; and on a cut-off that is missing, not positive or
    /// not below the Nyquist rate of the control period.
    pub fn build(
        cfg: &SamplingConfig,
        dt: f64,
        substeps: usize,
        slide: &[bool],
        qd_noise: bool,
    ) -> Result<Sampling> {
        let n = slide.len();
        let period = dt * substeps as f64;
        let delay = match cfg.delay {
            None => None,
            Some(d) => Some(delay_steps(d, dt)?).filter(|&k| k > 0),
        };
        let quantiser = match &cfg.encoder_counts {
            None => None,
            Some(c) => Some(Quantiser::from_counts(&encoder_counts(c, n)?, slide)),
        };
        let filter = match (cfg.velocity, cfg.velocity_cutoff_hz) {
            (VelocitySource::Measured, None) => None,
            (VelocitySource::Measured, Some(_)) => {
                return Err(config(
                    "plant.sampling.velocity_cutoff_hz: applies only to velocity = \"filtered\" (the velocity is measured)",
                ))
            }
            (VelocitySource::Filtered, None) => {
                return Err(config(
                    "plant.sampling.velocity = \"filtered\" needs plant.sampling.velocity_cutoff_hz, the filter's cut-off [Hz]",
                ))
            }
            (VelocitySource::Filtered, Some(fc)) => {
                let nyquist = 0.5 / period;
                if !(fc.is_finite() && fc > 0.0 && fc < nyquist) {
                    return Err(config(format!(
                        "plant.sampling.velocity_cutoff_hz = {}: must be a finite number > 0 and below the Nyquist rate {} Hz of the control period {} s",
                        show(fc),
                        show(nyquist),
                        show(period)
                    )));
                }
                if qd_noise {
                    return Err(config(
                        "plant.perturbation.sensor_noise.qd_std: the velocity is filtered from the position (plant.sampling.velocity = \"filtered\"), so it has no velocity noise; put the noise on q_std",
                    ));
                }
                Some(VelocityFilter::new(fc, period, n))
            }
        };
        Ok(Sampling {
            quantiser,
            filter,
            delay: delay.map(|k| DelayLine::new(n, k, substeps)),
        })
    }

    /// Back to t = 0: nothing in flight, the filter at rest.
    pub fn reset(&mut self) {
        if let Some(f) = &mut self.filter {
            f.reset();
        }
        if let Some(d) = &mut self.delay {
            d.reset();
        }
    }

    /// Turns one sample of the (noisy) measurement into what the controller sees: `q`
    /// quantised in place, and `qd` replaced by the filter's estimate when filtered.
    pub fn sense(&mut self, q: &mut [f64], qd: &mut [f64]) {
        if let Some(qz) = &self.quantiser {
            for (j, v) in q.iter_mut().enumerate() {
                *v = qz.quantise(j, *v);
            }
        }
        if let Some(f) = &mut self.filter {
            f.update(q, qd);
        }
    }

    /// The delay in seconds for a timestep `dt` (0 without one).
    pub(crate) fn delay_s(&self, dt: f64) -> f64 {
        self.delay
            .as_ref()
            .map_or(0.0, |d| d.delay_steps() as f64 * dt)
    }
}

/// `plant.sampling.delay` in whole physics steps.
fn delay_steps(d: f64, dt: f64) -> Result<u64> {
    if !(d.is_finite() && d >= 0.0) {
        return Err(config(format!(
            "plant.sampling.delay = {}: must be a finite number >= 0 [s]",
            show(d)
        )));
    }
    let k = (d / dt).round();
    if (k * dt - d).abs() > 1e-9 * d.max(dt) {
        return Err(config(format!(
            "plant.sampling.delay = {}: must be a whole multiple of the timestep {} s",
            show(d),
            show(dt)
        )));
    }
    if k > 1e9 {
        return Err(config(format!(
            "plant.sampling.delay = {}: more than 1e9 physics steps of {} s",
            show(d),
            show(dt)
        )));
    }
    Ok(k as u64)
}

/// `plant.sampling.encoder_counts`, one finite positive number per joint.
fn encoder_counts(c: &EncoderCounts, n: usize) -> Result<Vec<f64>> {
    let key = "plant.sampling.encoder_counts";
    let v = match c {
        EncoderCounts::All(x) => vec![*x; n],
        EncoderCounts::PerJoint(v) => {
            if v.len() != n {
                return Err(config(format!(
                    "{key} has {} entries but the arm has {n} joints",
                    v.len()
                )));
            }
            v.clone()
        }
    };
    if let Some(j) = v.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
        let at = match c {
            EncoderCounts::All(_) => String::new(),
            EncoderCounts::PerJoint(_) => format!(" (joint {})", j + 1),
        };
        return Err(config(format!(
            "{key} = {}{at}: must be a finite number of counts > 0 (per revolution, or per metre for a slide joint)",
            show(v[j])
        )));
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_quantiser_rounds_to_the_nearest_count_within_half_a_count() {
        let q = Quantiser::from_counts(&[4.0, 1000.0, 0.0], &[false, true, false]);
        assert_eq!(q.delta[0], PI / 2.0);
        assert_eq!(q.quantise(0, 0.7), 0.0);
        assert_eq!(q.quantise(0, 0.8), PI / 2.0);
        assert_eq!(q.quantise(0, -2.3), -PI / 2.0);
        assert_eq!(q.quantise(0, -2.4), -PI);
        // 1000 counts per metre: whole millimetres (to rounding of 1e-3 k).
        assert!((q.quantise(1, 0.01234) - 0.012).abs() < 1e-15);
        assert!((q.quantise(1, -0.0126) + 0.013).abs() < 1e-15);
        let f = Quantiser::from_counts(&[131072.0], &[false]);
        for i in 0..1000 {
            let x = -3.0 + 0.006_123 * i as f64;
            let e = f.quantise(0, x) - x;
            assert!(e.abs() <= 0.5 * f.delta[0] * (1.0 + 1e-12), "{x}: {e}");
        }
    }

    #[test]
    fn the_filter_starts_at_rest_and_settles_on_a_ramps_slope() {
        let (t, fc) = (0.001, 50.0);
        let mut f = VelocityFilter::new(fc, t, 1);
        let a = (-2.0 * PI * fc * t).exp();
        assert_eq!(f.pole(), a);
        let mut y = [0.0];
        f.update(&[5.0], &mut y);
        assert_eq!(y[0], 0.0);
        // A ramp of slope 2: y_k = 2 (1 - a^k), the step response of the first-order filter.
        for k in 1..=400 {
            f.update(&[5.0 + 2.0 * t * k as f64], &mut y);
            let want = 2.0 * (1.0 - a.powi(k));
            assert!((y[0] - want).abs() < 1e-9, "k {k}: {} vs {want}", y[0]);
        }
        assert!((y[0] - 2.0).abs() < 1e-9);
        f.reset();
        f.update(&[-1.0], &mut y);
        assert_eq!(y[0], 0.0);
    }

    #[test]
    fn the_filter_attenuates_a_sine_at_its_cut_off_by_about_3_db() {
        let (t, fc) = (0.0005, 20.0);
        let mut f = VelocityFilter::new(fc, t, 1);
        let w = 2.0 * PI * fc;
        let mut y = [0.0];
        let mut peak: f64 = 0.0;
        for k in 0..20000 {
            f.update(&[(w * t * k as f64).sin()], &mut y);
            if k > 10000 {
                peak = peak.max(y[0].abs());
            }
        }
        // The true derivative's amplitude is w; the filter passes 1/sqrt(2) of it (a few %
        // off for the discretisation at 100 samples per cycle).
        let gain = peak / w;
        assert!((gain - 0.5f64.sqrt()).abs() < 0.03, "gain {gain}");
    }

    #[test]
    fn the_delay_line_holds_zero_then_each_command_for_its_delay() {
        // Commands every 2 steps, delayed 3 steps.
        let mut d = DelayLine::new(1, 3, 2);
        let mut seen = Vec::new();
        for step in 0..10u64 {
            if step % 2 == 0 {
                d.issue(step, &[10.0 + step as f64]);
            }
            seen.push(d.at(step)[0]);
        }
        assert_eq!(
            seen,
            [0.0, 0.0, 0.0, 10.0, 10.0, 12.0, 12.0, 14.0, 14.0, 16.0]
        );
        d.reset();
        assert_eq!(d.at(100)[0], 0.0);
        // Zero delay: a command is in effect at once.
        let mut z = DelayLine::new(2, 0, 1);
        z.issue(7, &[1.0, -1.0]);
        assert_eq!(z.at(7), [1.0, -1.0]);
    }

    #[test]
    fn a_delay_of_many_periods_keeps_every_command_in_flight() {
        let mut d = DelayLine::new(1, 50, 10);
        let mut got = Vec::new();
        for step in 0..200u64 {
            if step % 10 == 0 {
                d.issue(step, &[step as f64]);
            }
            got.push(d.at(step)[0]);
        }
        for (step, v) in got.iter().enumerate() {
            let want = if step < 50 {
                0.0
            } else {
                (((step - 50) / 10) * 10) as f64
            };
            assert_eq!(*v, want, "step {step}");
        }
    }
}
