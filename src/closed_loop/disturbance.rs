//! Deterministic disturbance torques Xi(t) and seeded sensor noise.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

pub(crate) use crate::util::seeds::{rng, STREAM_DISTURBANCE};

use crate::config::plant::DisturbanceConfig;

/// One precomputed sine term `a sin(w t + phi)` (a constant is `w = 0`, `phi = pi/2`).
#[derive(Debug, Clone, Copy)]
struct Term {
    joint: usize,
    a: f64,
    w: f64,
    phi: f64,
}

/// Sum of sine terms per joint, fixed at build time from the configuration and the seed.
#[derive(Debug, Clone, Default)]
pub struct Disturbance {
    terms: Vec<Term>,
}

impl Disturbance {
    /// `joint_index` maps a joint name to its index (the caller has checked the names).
    pub fn new(cfg: &[DisturbanceConfig], joint_index: impl Fn(&str) -> usize, seed: u64) -> Self {
        let mut r = rng(seed, STREAM_DISTURBANCE);
        let mut terms = Vec::new();
        for c in cfg {
            let joint = joint_index(c.joint());
            match *c {
                DisturbanceConfig::Constant { value, .. } => terms.push(Term {
                    joint,
                    a: value,
                    w: 0.0,
                    phi: std::f64::consts::FRAC_PI_2,
                }),
                DisturbanceConfig::Sine {
                    amplitude,
                    frequency,
                    phase,
                    ..
                } => terms.push(Term {
                    joint,
                    a: amplitude,
                    w: frequency,
                    phi: phase,
                }),
                DisturbanceConfig::Noise {
                    std,
                    cutoff_hz,
                    components,
                    ..
                } => {
                    let a = std * (2.0 / components as f64).sqrt();
                    for _ in 0..components {
                        let f: f64 = 1.0 - r.gen::<f64>(); // (0, 1]
                        let phi = r.gen::<f64>() * std::f64::consts::TAU;
                        terms.push(Term {
                            joint,
                            a,
                            w: std::f64::consts::TAU * cutoff_hz * f,
                            phi,
                        });
                    }
                }
            }
        }
        Disturbance { terms }
    }

    /// Writes Xi(t) into `out` (zeroed first).
    pub fn eval(&self, t: f64, out: &mut [f64]) {
        out.iter_mut().for_each(|x| *x = 0.0);
        for term in &self.terms {
            out[term.joint] += term.a * (term.w * t + term.phi).sin();
        }
    }

    pub fn is_empty(&self) -> bool {
        self.terms.is_empty()
    }

    /// Bound on |Xi_j| per joint: the sum of the term amplitudes.
    pub fn bound(&self, n: usize) -> Vec<f64> {
        let mut b = vec![0.0; n];
        for t in &self.terms {
            b[t.joint] += t.a.abs();
        }
        b
    }
}

/// A standard normal sample (Box-Muller), from a seeded stream.
pub fn normal(r: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - r.gen::<f64>();
    let u2: f64 = r.gen::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sine_and_constant_add_on_their_joint() {
        let cfg = vec![
            DisturbanceConfig::Constant {
                joint: "b".into(),
                value: 0.5,
            },
            DisturbanceConfig::Sine {
                joint: "b".into(),
                amplitude: 2.0,
                frequency: 3.0,
                phase: 0.0,
            },
        ];
        let d = Disturbance::new(&cfg, |n| if n == "a" { 0 } else { 1 }, 0);
        let mut out = [0.0; 2];
        d.eval(0.7, &mut out);
        assert_eq!(out[0], 0.0);
        assert!((out[1] - (0.5 + 2.0 * (2.1f64).sin())).abs() < 1e-12);
        assert_eq!(d.bound(2), vec![0.0, 2.5]);
    }

    #[test]
    fn noise_has_the_declared_spread_and_is_seeded() {
        let cfg = vec![DisturbanceConfig::Noise {
            joint: "a".into(),
            std: 0.3,
            cutoff_hz: 5.0,
            components: 64,
        }];
        let d1 = Disturbance::new(&cfg, |_| 0, 7);
        let d2 = Disturbance::new(&cfg, |_| 0, 7);
        let d3 = Disturbance::new(&cfg, |_| 0, 8);
        let mut sum2 = 0.0;
        let n = 20000;
        let (mut a, mut b, mut c) = ([0.0], [0.0], [0.0]);
        let mut differs = false;
        for k in 0..n {
            let t = k as f64 * 0.01;
            d1.eval(t, &mut a);
            d2.eval(t, &mut b);
            d3.eval(t, &mut c);
            assert_eq!(a[0].to_bits(), b[0].to_bits());
            differs |= a[0] != c[0];
            sum2 += a[0] * a[0];
        }
        assert!(differs);
        let rms = (sum2 / n as f64).sqrt();
        assert!((rms - 0.3).abs() < 0.03, "rms {rms}");
    }
}
