//! Reference trajectories with analytic position, velocity and acceleration.

use crate::util::error::{Error, Result};
use crate::util::validate::{self, Sign};

pub(crate) use crate::config::reference::Pose;
pub use crate::config::reference::ReferenceConfig;
#[cfg(test)]
use crate::config::reference::{SineComponent, Waypoint};

/// A joint-space reference `q_ref(t)` with its first two derivatives.
pub trait Trajectory: Send + Sync {
    fn dof(&self) -> usize;
    /// Writes `q_ref(t)`, `qd_ref(t)`, `qdd_ref(t)`.
    fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]);
    /// For steps: (step time, initial value, target) per joint, for step metrics.
    fn step_info(&self) -> Option<StepInfo> {
        None
    }
    /// Which keys to check when the reference evaluates to a non-finite value, in the terms
    /// of its declaration (a quintic has no frequencies).
    fn keys_to_check(&self) -> &'static str {
        "its values"
    }
    /// Where the arm starts by default: `q_ref(0)`, or a step's start value.
    fn initial_position(&self) -> Vec<f64> {
        let n = self.dof();
        let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        self.eval(0.0, &mut q, &mut qd, &mut qdd);
        q
    }
}

/// What step metrics need to know about a step reference.
#[derive(Debug, Clone, PartialEq)]
pub struct StepInfo {
    pub time: f64,
    pub start: Vec<f64>,
    pub target: Vec<f64>,
}

fn err(msg: String) -> Error {
    Error::Config(msg)
}

fn vec_n(key: &str, v: &[f64], n: usize) -> Result<Vec<f64>> {
    validate::joints(key, v, n, Sign::Any)
}

fn opt_n(key: &str, v: &Option<Vec<f64>>, n: usize) -> Result<Vec<f64>> {
    match v {
        Some(v) => vec_n(key, v, n),
        None => Ok(vec![0.0; n]),
    }
}

/// A pose that the scenario has resolved to joint values.
fn pose_n(key: &str, v: &Option<Pose>, n: usize) -> Result<Vec<f64>> {
    match v {
        Some(Pose::Values(v)) => vec_n(key, v, n),
        Some(Pose::Keyframe(name)) => Err(err(format!(
            "{key} = \"{name}\": a keyframe needs the plant's model file (build the reference through a scenario)"
        ))),
        None => Ok(vec![0.0; n]),
    }
}

fn time(key: &str, t: f64) -> Result<f64> {
    if !t.is_finite() || t < 0.0 {
        return Err(err(format!("{key} = {t}: must be a finite time >= 0")));
    }
    Ok(t)
}

/// Normalised rest-to-rest quintic on [0, 1]: s, ds/du, d2s/du2.
fn quintic01(u: f64) -> (f64, f64, f64) {
    let u = u.clamp(0.0, 1.0);
    let (u2, u3) = (u * u, u * u * u);
    (
        u3 * (10.0 - 15.0 * u + 6.0 * u2),
        30.0 * u2 * (1.0 - 2.0 * u + u2),
        60.0 * u * (1.0 - 3.0 * u + 2.0 * u2),
    )
}

/// Quintic profile of the blend over [t0, t1] at time t: (s, ds/dt, d2s/dt2).
fn profile(t: f64, t0: f64, t1: f64) -> (f64, f64, f64) {
    let dt = t1 - t0;
    if t <= t0 {
        (0.0, 0.0, 0.0)
    } else if t >= t1 {
        (1.0, 0.0, 0.0)
    } else {
        let (s, ds, dds) = quintic01((t - t0) / dt);
        (s, ds / dt, dds / (dt * dt))
    }
}

/// Writes `a + (b - a) s` and its derivatives for a profile `(s, ds, dds)`.
fn blend(p: (f64, f64, f64), a: &[f64], b: &[f64], q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
    let (s, ds, dds) = p;
    for j in 0..q.len() {
        let d = b[j] - a[j];
        q[j] = a[j] + d * s;
        qd[j] = d * ds;
        qdd[j] = d * dds;
    }
}

/// A step of `amplitude` from `start` at `time`, sharp or blended by a rest-to-rest quintic
/// over `smoothing` seconds.
pub struct Step {
    info: StepInfo,
    smoothing: f64,
}

impl Step {
    /// Checks the lengths (one entry per joint), that every value is finite and that the
    /// times are >= 0.
    pub fn new(start: Vec<f64>, amplitude: &[f64], time_s: f64, smoothing: f64) -> Result<Self> {
        let n = start.len();
        let start = vec_n("step start", &start, n)?;
        let a = vec_n("step amplitude", amplitude, n)?;
        let target = start.iter().zip(&a).map(|(s, a)| s + a).collect();
        Ok(Step {
            info: StepInfo {
                time: time("step time", time_s)?,
                start,
                target,
            },
            smoothing: time("step smoothing", smoothing)?,
        })
    }
}

impl Trajectory for Step {
    fn keys_to_check(&self) -> &'static str {
        "its start, amplitude, time and smoothing"
    }
    fn dof(&self) -> usize {
        self.info.start.len()
    }
    fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        let i = &self.info;
        if self.smoothing > 0.0 {
            let p = profile(t, i.time, i.time + self.smoothing);
            blend(p, &i.start, &i.target, q, qd, qdd);
        } else {
            let after = t >= i.time;
            for j in 0..q.len() {
                q[j] = if after { i.target[j] } else { i.start[j] };
                qd[j] = 0.0;
                qdd[j] = 0.0;
            }
        }
    }
    fn step_info(&self) -> Option<StepInfo> {
        Some(self.info.clone())
    }
    fn initial_position(&self) -> Vec<f64> {
        self.info.start.clone()
    }
}

/// `q_ref_j(t) = offset_j + sum_k a_kj sin(w_kj t + p_kj)`: one sine or a sum of sines per
/// joint.
pub struct Sines {
    offset: Vec<f64>,
    /// Every component of every joint, joint by joint (`per_joint` components each).
    terms: Vec<SineTerm>,
    per_joint: usize,
}

/// One component `a sin(w t + p)` of one joint, with the products its derivatives use
/// (`a w` and `a w w`, formed left to right as the derivative formulas would form them).
#[derive(Debug, Clone, Copy)]
struct SineTerm {
    a: f64,
    w: f64,
    p: f64,
    aw: f64,
    aww: f64,
}

impl Sines {
    /// One sine per joint: amplitude [rad], frequency [rad/s], phase [rad] per joint.
    pub fn sine(
        offset: Vec<f64>,
        amplitude: &[f64],
        frequency: &[f64],
        phase: &[f64],
    ) -> Result<Self> {
        Self::sum(
            offset,
            &[(amplitude.to_vec(), frequency.to_vec(), phase.to_vec())],
        )
    }

    /// A sum of sines: each component's (amplitude, frequency, phase), one entry per joint.
    pub fn sum(offset: Vec<f64>, components: &[(Vec<f64>, Vec<f64>, Vec<f64>)]) -> Result<Self> {
        let n = offset.len();
        if components.is_empty() {
            return Err(err("a sum of sines needs at least one component".into()));
        }
        let offset = vec_n("sine offset", &offset, n)?;
        let mut comps = Vec::with_capacity(components.len());
        for (a, w, p) in components {
            comps.push((
                vec_n("sine amplitude", a, n)?,
                vec_n("sine frequency", w, n)?,
                vec_n("sine phase", p, n)?,
            ));
        }
        Ok(Self::new(offset, &comps))
    }

    /// From the offset and each component's (amplitude, frequency, phase) per joint.
    fn new(offset: Vec<f64>, comps: &[(Vec<f64>, Vec<f64>, Vec<f64>)]) -> Self {
        let mut terms = Vec::with_capacity(offset.len() * comps.len());
        for j in 0..offset.len() {
            for (a, w, p) in comps {
                let (a, w, p) = (a[j], w[j], p[j]);
                terms.push(SineTerm {
                    a,
                    w,
                    p,
                    aw: a * w,
                    aww: a * w * w,
                });
            }
        }
        Sines {
            offset,
            terms,
            per_joint: comps.len(),
        }
    }
}

impl Trajectory for Sines {
    fn keys_to_check(&self) -> &'static str {
        "its amplitudes, frequencies, phases and offset"
    }
    fn dof(&self) -> usize {
        self.offset.len()
    }
    fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        let joints = self.terms.chunks_exact(self.per_joint);
        for ((((terms, off), q), qd), qdd) in joints
            .zip(&self.offset)
            .zip(q.iter_mut())
            .zip(qd.iter_mut())
            .zip(qdd.iter_mut())
        {
            *q = *off;
            *qd = 0.0;
            *qdd = 0.0;
            for c in terms {
                let (s, co) = (c.w * t + c.p).sin_cos();
                *q += c.a * s;
                *qd += c.aw * co;
                *qdd -= c.aww * s;
            }
        }
    }
}

/// Waypoints `(time, q)` joined by rest-to-rest quintics, held before the first and after the
/// last; two waypoints are a quintic point-to-point move.
pub struct Waypoints {
    /// (time, q) in increasing time.
    points: Vec<(f64, Vec<f64>)>,
}

impl Waypoints {
    /// Checks that there is at least one point, the times are finite, >= 0 and increasing,
    /// and every `q` has the first one's length with finite entries.
    pub fn new(points: Vec<(f64, Vec<f64>)>) -> Result<Self> {
        let n = points.first().map_or(0, |(_, q)| q.len());
        let points = checked_points("waypoints", points.iter().map(|(t, q)| (*t, q)), n)?;
        Ok(Waypoints { points })
    }

    /// A rest-to-rest quintic from `from` at `t0` to `to` at `t1 > t0`.
    pub fn quintic(from: Vec<f64>, to: Vec<f64>, t0: f64, t1: f64) -> Result<Self> {
        Self::new(vec![(t0, from), (t1, to)])
    }
}

/// Checks waypoints `(time, q)` named `key[i]`: at least one, times finite, >= 0 and
/// increasing, each `q` of `n` finite entries.
fn checked_points<'a>(
    key: &str,
    points: impl ExactSizeIterator<Item = (f64, &'a Vec<f64>)>,
    n: usize,
) -> Result<Vec<(f64, Vec<f64>)>> {
    if points.len() == 0 {
        return Err(err(format!("{key} is empty")));
    }
    let mut out: Vec<(f64, Vec<f64>)> = Vec::with_capacity(points.len());
    for (i, (t, q)) in points.enumerate() {
        let pk = format!("{key}[{i}]");
        let t = time(&format!("{pk}.time"), t)?;
        if let Some((prev, _)) = out.last() {
            if t <= *prev {
                return Err(err(format!(
                    "{pk}.time = {t}: waypoint times must increase"
                )));
            }
        }
        out.push((t, vec_n(&format!("{pk}.q"), q, n)?));
    }
    Ok(out)
}

impl Trajectory for Waypoints {
    fn keys_to_check(&self) -> &'static str {
        "its poses and times (from, to, t0, t1; or the waypoints' q and time)"
    }
    fn dof(&self) -> usize {
        self.points[0].1.len()
    }
    fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        let p = &self.points;
        let k = p.iter().rposition(|(tk, _)| *tk <= t).unwrap_or(0);
        let next = (k + 1).min(p.len() - 1);
        if next == k {
            blend((0.0, 0.0, 0.0), &p[k].1, &p[k].1, q, qd, qdd);
        } else {
            blend(
                profile(t, p[k].0, p[next].0),
                &p[k].1,
                &p[next].1,
                q,
                qd,
                qdd,
            );
        }
    }
}

impl ReferenceConfig {
    /// Checks the declaration against an arm of `n` joints and builds the trajectory.
    pub fn build(&self, n: usize) -> Result<Box<dyn Trajectory>> {
        let k = "reference";
        Ok(match self {
            ReferenceConfig::Step {
                amplitude,
                start,
                time: t,
                smoothing,
            } => {
                let a = vec_n(&format!("{k}.amplitude"), amplitude, n)?;
                let s = pose_n(&format!("{k}.start"), start, n)?;
                let target = s.iter().zip(&a).map(|(s, a)| s + a).collect();
                Box::new(Step {
                    info: StepInfo {
                        time: time(&format!("{k}.time"), *t)?,
                        start: s,
                        target,
                    },
                    smoothing: time(&format!("{k}.smoothing"), *smoothing)?,
                })
            }
            ReferenceConfig::Sine {
                amplitude,
                frequency,
                phase,
                offset,
            } => Box::new(Sines::new(
                pose_n(&format!("{k}.offset"), offset, n)?,
                &[(
                    vec_n(&format!("{k}.amplitude"), amplitude, n)?,
                    vec_n(&format!("{k}.frequency"), frequency, n)?,
                    opt_n(&format!("{k}.phase"), phase, n)?,
                )],
            )),
            ReferenceConfig::SumOfSines { components, offset } => {
                if components.is_empty() {
                    return Err(err(format!("{k}.components is empty")));
                }
                let mut comps = Vec::new();
                for (i, c) in components.iter().enumerate() {
                    let ck = format!("{k}.components[{i}]");
                    comps.push((
                        vec_n(&format!("{ck}.amplitude"), &c.amplitude, n)?,
                        vec_n(&format!("{ck}.frequency"), &c.frequency, n)?,
                        opt_n(&format!("{ck}.phase"), &c.phase, n)?,
                    ));
                }
                Box::new(Sines::new(
                    pose_n(&format!("{k}.offset"), offset, n)?,
                    &comps,
                ))
            }
            ReferenceConfig::Quintic { from, to, t0, t1 } => {
                let (t0, t1) = (
                    time(&format!("{k}.t0"), *t0)?,
                    time(&format!("{k}.t1"), *t1)?,
                );
                if t1 <= t0 {
                    return Err(err(format!("{k}.t1 = {t1} must be later than t0 = {t0}")));
                }
                Box::new(Waypoints {
                    points: vec![
                        (t0, vec_n(&format!("{k}.from"), from, n)?),
                        (t1, vec_n(&format!("{k}.to"), to, n)?),
                    ],
                })
            }
            ReferenceConfig::Waypoints { points } => Box::new(Waypoints {
                points: checked_points(
                    &format!("{k}.points"),
                    points.iter().map(|p| (p.time, &p.q)),
                    n,
                )?,
            }),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval(r: &dyn Trajectory, t: f64) -> (f64, f64, f64) {
        let (mut q, mut qd, mut qdd) = ([0.0], [0.0], [0.0]);
        r.eval(t, &mut q, &mut qd, &mut qdd);
        (q[0], qd[0], qdd[0])
    }

    /// Velocity and acceleration agree with central differences of the position.
    fn check_derivatives(r: &dyn Trajectory, ts: &[f64]) {
        let h = 1e-5;
        for &t in ts {
            let (_, v, a) = eval(r, t);
            let (qp, vp, _) = eval(r, t + h);
            let (qm, vm, _) = eval(r, t - h);
            assert!((v - (qp - qm) / (2.0 * h)).abs() < 1e-6, "velocity at {t}");
            assert!(
                (a - (vp - vm) / (2.0 * h)).abs() < 1e-5,
                "acceleration at {t}"
            );
        }
    }

    /// The public constructors give the same trajectory, bit for bit, as the declaration.
    #[test]
    fn the_constructors_equal_the_declarations() {
        let same = |a: &dyn Trajectory, b: &dyn Trajectory| {
            for t in [0.0, 0.37, 1.0, 2.5, 9.0] {
                let (x, y) = (eval(a, t), eval(b, t));
                assert_eq!(
                    (x.0.to_bits(), x.1.to_bits(), x.2.to_bits()),
                    (y.0.to_bits(), y.1.to_bits(), y.2.to_bits()),
                    "at t = {t}"
                );
            }
        };
        let decl = ReferenceConfig::Sine {
            amplitude: vec![0.5],
            frequency: vec![1.5],
            phase: Some(vec![0.2]),
            offset: Some(Pose::Values(vec![0.1])),
        };
        let ours = Sines::sine(vec![0.1], &[0.5], &[1.5], &[0.2]).unwrap();
        same(&*decl.build(1).unwrap(), &ours);
        let decl = ReferenceConfig::Step {
            amplitude: vec![0.4],
            start: Some(Pose::Values(vec![-0.2])),
            time: 0.5,
            smoothing: 0.3,
        };
        let ours = Step::new(vec![-0.2], &[0.4], 0.5, 0.3).unwrap();
        same(&*decl.build(1).unwrap(), &ours);
        let decl = ReferenceConfig::Quintic {
            from: vec![0.0],
            to: vec![1.0],
            t0: 0.5,
            t1: 2.0,
        };
        let ours = Waypoints::quintic(vec![0.0], vec![1.0], 0.5, 2.0).unwrap();
        same(&*decl.build(1).unwrap(), &ours);
    }

    #[test]
    fn the_constructors_check_lengths_values_and_times() {
        let e = |r: Result<()>| r.unwrap_err().to_string();
        let msg = e(Sines::sine(vec![0.0, 0.0], &[0.5], &[1.0, 1.0], &[0.0, 0.0]).map(|_| ()));
        assert!(msg.contains("sine amplitude"), "{msg}");
        let msg = e(Step::new(vec![0.0], &[f64::NAN], 0.0, 0.0).map(|_| ()));
        assert!(msg.contains("step amplitude"), "{msg}");
        let msg = e(Step::new(vec![0.0], &[1.0], -1.0, 0.0).map(|_| ()));
        assert!(msg.contains("step time"), "{msg}");
        let msg = e(Waypoints::quintic(vec![0.0], vec![1.0], 2.0, 1.0).map(|_| ()));
        assert!(msg.contains("must increase"), "{msg}");
        let msg = e(Waypoints::new(vec![(0.0, vec![0.0]), (1.0, vec![0.0, 1.0])]).map(|_| ()));
        assert!(msg.contains("waypoints[1].q"), "{msg}");
        assert!(Waypoints::new(vec![]).is_err());
        assert!(Sines::sum(vec![0.0], &[]).is_err());
    }

    #[test]
    fn sine_and_sum_of_sines_are_analytic() {
        let r = ReferenceConfig::Sine {
            amplitude: vec![0.5],
            frequency: vec![1.5],
            phase: Some(vec![0.2]),
            offset: Some(Pose::Values(vec![0.1])),
        }
        .build(1)
        .unwrap();
        assert!((eval(&*r, 1.0).0 - (0.1 + 0.5 * (1.7f64).sin())).abs() < 1e-15);
        check_derivatives(&*r, &[0.0, 0.3, 2.0]);
        let r = ReferenceConfig::SumOfSines {
            components: vec![
                SineComponent {
                    amplitude: vec![0.3],
                    frequency: vec![2.0],
                    phase: None,
                },
                SineComponent {
                    amplitude: vec![0.1],
                    frequency: vec![7.0],
                    phase: Some(vec![1.0]),
                },
            ],
            offset: None,
        }
        .build(1)
        .unwrap();
        check_derivatives(&*r, &[0.1, 0.9, 3.3]);
    }

    #[test]
    fn quintic_and_waypoints_are_rest_to_rest() {
        let r = ReferenceConfig::Quintic {
            from: vec![0.0],
            to: vec![1.0],
            t0: 1.0,
            t1: 3.0,
        }
        .build(1)
        .unwrap();
        assert_eq!(eval(&*r, 0.5), (0.0, 0.0, 0.0));
        assert_eq!(eval(&*r, 3.5), (1.0, 0.0, 0.0));
        assert!((eval(&*r, 2.0).0 - 0.5).abs() < 1e-15);
        check_derivatives(&*r, &[1.3, 2.0, 2.7]);
        let r = ReferenceConfig::Waypoints {
            points: vec![
                Waypoint {
                    time: 0.0,
                    q: vec![0.0],
                },
                Waypoint {
                    time: 1.0,
                    q: vec![1.0],
                },
                Waypoint {
                    time: 3.0,
                    q: vec![-1.0],
                },
            ],
        }
        .build(1)
        .unwrap();
        assert_eq!(eval(&*r, 1.0).0, 1.0);
        assert_eq!(eval(&*r, 5.0), (-1.0, 0.0, 0.0));
        check_derivatives(&*r, &[0.5, 1.5, 2.9]);
    }

    #[test]
    fn step_with_and_without_smoothing() {
        let r = ReferenceConfig::Step {
            amplitude: vec![0.2],
            start: None,
            time: 0.5,
            smoothing: 0.0,
        }
        .build(1)
        .unwrap();
        assert_eq!(eval(&*r, 0.49).0, 0.0);
        assert_eq!(eval(&*r, 0.5), (0.2, 0.0, 0.0));
        let info = r.step_info().unwrap();
        assert_eq!((info.time, info.target.clone()), (0.5, vec![0.2]));
        let r = ReferenceConfig::Step {
            amplitude: vec![0.2],
            start: Some(Pose::Values(vec![0.1])),
            time: 0.0,
            smoothing: 0.4,
        }
        .build(1)
        .unwrap();
        assert!((eval(&*r, 0.2).0 - 0.2).abs() < 1e-15);
        check_derivatives(&*r, &[0.1, 0.3]);
    }

    #[test]
    fn bad_declarations_name_the_key() {
        let e = ReferenceConfig::Sine {
            amplitude: vec![0.5],
            frequency: vec![1.0, 2.0],
            phase: None,
            offset: None,
        }
        .build(1)
        .err()
        .unwrap();
        assert!(
            e.to_string().contains("reference.frequency has 2 entries"),
            "{e}"
        );
        let e = ReferenceConfig::Quintic {
            from: vec![0.0],
            to: vec![f64::NAN],
            t0: 0.0,
            t1: 1.0,
        }
        .build(1)
        .err()
        .unwrap();
        assert!(e.to_string().contains("reference.to, joint 1 = NaN"), "{e}");
    }
}
