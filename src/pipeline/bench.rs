//! `bench`: measured speed. Bare `mj_step` against the closed loop, learning throughput and
//! the wall time of the whole reproduction. Numbers are reported, never asserted.

use super::LoadOptions;
use std::path::Path;

use serde_json::json;

use crate::bail;
use crate::closed_loop::RunLog;
use crate::learning::Learner;
use crate::scenario::Scenario;
use crate::sim::Plant;
use crate::util::error::{Context, Error, Result};

/// Options of a bench run.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Repetitions of each timing (the best is reported).
    pub repeat: usize,
    /// Also time the whole reproduction (in a child process).
    pub reproduce: bool,
}

/// Best of `repeat` timings of `f`, in seconds.
fn best_of(repeat: usize, mut f: impl FnMut() -> Result<f64>) -> Result<f64> {
    let mut best = f64::INFINITY;
    for _ in 0..repeat.max(1) {
        best = best.min(f()?);
    }
    Ok(best)
}

/// Physics steps of one run of the scenario.
fn physics_steps(sc: &Scenario) -> usize {
    sc.steps() * sc.plant.substeps()
}

/// Closed loop of controller `k` with its full log against bare `mj_step` replaying the same
/// run. The two are timed in alternation, `repeat` pairs, so a slow spell of the machine hits
/// both halves of a pair alike: the ratio is the median of the pairs' ratios, the times the
/// best of each.
struct LoopTiming {
    /// Closed loop [s per physics step].
    closed: f64,
    /// Bare replay [s per physics step].
    bare: f64,
    /// Median over the pairs of closed / bare.
    ratio: f64,
    /// Whether the replay ended where the closed loop did, bit for bit (it should: same
    /// forces into a deterministic engine).
    same_path: bool,
}

fn time_loop(sc: &mut Scenario, k: usize, repeat: usize) -> Result<LoopTiming> {
    let (q0, qd0) = (sc.options.q0.clone(), sc.options.qd0.clone());
    let mut best = LoopTiming {
        closed: f64::INFINITY,
        bare: f64::INFINITY,
        ratio: f64::NAN,
        same_path: true,
    };
    let mut ratios = Vec::with_capacity(repeat.max(1));
    for _ in 0..repeat.max(1) {
        let mut log = RunLog::try_with_capacity(sc.plant.dof(), sc.steps())?;
        let t0 = std::time::Instant::now();
        sc.simulate(k, &mut log)?;
        let closed = t0.elapsed().as_secs_f64();
        let q_end = sc.plant.true_state().q;
        let steps = (log.len() * sc.plant.substeps()).max(1) as f64;
        let replay = sc.plant.time_replay(&q0, &qd0, &log.tau)?;
        let bare = replay.elapsed.as_secs_f64();
        best.closed = best.closed.min(closed / steps);
        best.bare = best.bare.min(bare / steps);
        best.same_path &= replay.q_end == q_end;
        ratios.push(closed / bare);
    }
    ratios.sort_by(f64::total_cmp);
    best.ratio = ratios[ratios.len() / 2];
    Ok(best)
}

/// Bare `mj_step` and the closed loop of PDR with its full log, per physics step.
fn closed_loop(sc: &mut Scenario, repeat: usize, out: &mut serde_json::Value) -> Result<()> {
    let pdr = sc
        .controller_index("PDR")
        .context("paper_sine.toml has no controller named PDR")?;
    let t = time_loop(sc, pdr, repeat)?;
    out["bare_us_per_step"] = json!(t.bare * 1e6);
    out["closed_loop_us_per_step"] = json!(t.closed * 1e6);
    out["closed_over_bare"] = json!(t.ratio);
    out["replay_same_path"] = json!(t.same_path);
    Ok(())
}

/// Simulated steps per second of extremum-seeking learning.
fn learning_rate(scenarios: &Path, load: &LoadOptions) -> Result<f64> {
    let sc = super::run::load_scenario(&scenarios.join("paper_learn.toml"), load)?;
    let per_iter = physics_steps(&sc);
    let mut learner = Learner::new(sc)?;
    let iters = 25;
    let t0 = std::time::Instant::now();
    for _ in 0..iters {
        learner.step()?;
    }
    Ok((iters * per_iter) as f64 / t0.elapsed().as_secs_f64())
}

/// Wall time of `cobot-track reproduce --no-video` in a child process.
fn reproduction_wall(scenarios: &Path, repeat: usize) -> Result<f64> {
    let exe =
        std::env::current_exe().map_err(|e| Error::msg(format!("finding the binary: {e}")))?;
    let tmp = std::env::temp_dir().join(format!("cobot-track-bench-{}", std::process::id()));
    let wall = best_of(repeat.min(2), || {
        let t0 = std::time::Instant::now();
        let st = std::process::Command::new(&exe)
            .args(["reproduce", "--no-video", "--force", "--out"])
            .arg(&tmp)
            .arg("--scenarios")
            .arg(scenarios)
            .stdout(std::process::Stdio::null())
            .status()
            .map_err(|e| Error::msg(format!("starting the reproduction: {e}")))?;
        if !st.success() {
            bail!("the reproduction failed");
        }
        Ok(t0.elapsed().as_secs_f64())
    });
    let _ = std::fs::remove_dir_all(&tmp);
    wall
}

/// `cobot-track bench` on the paper scenarios in `scenarios`: returns the figures as JSON.
pub fn bench(
    scenarios: &Path,
    opts: &BenchOptions,
    load: &LoadOptions,
) -> Result<serde_json::Value> {
    let mut sc = super::run::load_scenario(&scenarios.join("paper_sine.toml"), load)?;
    let mut out = json!({
        "plant": sc.plant.path().display().to_string(),
        "integrator": sc.config.plant.integrator.map_or("?", |i| i.name()),
        "timestep_s": sc.plant.timestep(),
        "steps_per_run": physics_steps(&sc),
    });
    closed_loop(&mut sc, opts.repeat, &mut out)?;
    out["learning_msteps_per_s"] = json!(learning_rate(scenarios, load)? / 1e6);
    if opts.reproduce {
        out["reproduce_wall_s"] = json!(reproduction_wall(scenarios, opts.repeat)?);
    }
    Ok(out)
}

/// Time per call of the nominal model torque `H a + C v + G + D qd` at seeded random
/// states, through the workspace the controllers use [ns].
fn model_torque_ns(sc: &Scenario, calls: usize) -> f64 {
    use crate::dynamics::{Dynamics, ModelTorqueArgs};
    use rand::Rng;
    let n = sc.nominal.dof();
    let mut rng = crate::util::seeds::rng(1, 0);
    let states: Vec<[Vec<f64>; 4]> = (0..64)
        .map(|_| std::array::from_fn(|_| (0..n).map(|_| rng.gen_range(-1.5..1.5)).collect()))
        .collect();
    let mut ws = sc.nominal.make_data();
    let mut tau = vec![0.0; n];
    let mut sink = 0.0;
    let t0 = std::time::Instant::now();
    for k in 0..calls {
        let [q, qd, v, a] = &states[k % states.len()];
        let x = ModelTorqueArgs { q, qd, v, a };
        sc.nominal.model_torque_into(&mut ws, x, &mut tau);
        sink += tau[0];
    }
    let ns = t0.elapsed().as_secs_f64() * 1e9 / calls as f64;
    std::hint::black_box(sink);
    ns
}

/// `cobot-track bench --scenario FILE`: per physics step, the closed loop of each controller
/// with the full log against bare `mj_step` replaying that run's generalized forces open loop
/// (the same trajectory, so the same physics work), timed in alternation; and the nominal
/// model torque per call.
pub fn bench_scenario(path: &Path, repeat: usize, load: &LoadOptions) -> Result<serde_json::Value> {
    let mut sc = super::run::load_scenario(path, load)?;
    let steps = physics_steps(&sc);
    let mut controllers = serde_json::Map::new();
    let mut bare_all = f64::INFINITY;
    for k in 0..sc.controllers.len() {
        let t = time_loop(&mut sc, k, repeat)?;
        bare_all = bare_all.min(t.bare);
        controllers.insert(
            sc.controllers[k].0.clone(),
            json!({"closed_loop_us_per_step": t.closed * 1e6, "bare_us_per_step": t.bare * 1e6,
                   "closed_over_bare": t.ratio, "replay_same_path": t.same_path}),
        );
    }
    let mt = (0..repeat.max(1))
        .map(|_| model_torque_ns(&sc, 200_000))
        .fold(f64::INFINITY, f64::min);
    Ok(json!({
        "scenario": sc.config.name,
        "plant": sc.plant.path().display().to_string(),
        "joints": sc.plant.dof(),
        "timestep_s": sc.plant.timestep(),
        "steps_per_run": steps,
        "bare_us_per_step": bare_all * 1e6,
        "controllers": controllers,
        "model_torque_ns_per_call": mt,
    }))
}

/// The figures of [`bench_scenario`] as a table.
pub fn bench_scenario_table(b: &serde_json::Value) -> String {
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let mut s = format!(
        "scenario {} ({} joints, plant {}, timestep {} s), {} physics steps per run\n",
        b["scenario"].as_str().unwrap_or("?"),
        b["joints"],
        b["plant"].as_str().unwrap_or("?"),
        f(&b["timestep_s"]),
        b["steps_per_run"]
    );
    s += &format!(
        "bare mj_step:                     {:>8.3} us/step\n",
        f(&b["bare_us_per_step"])
    );
    if let Some(obj) = b["controllers"].as_object() {
        for (name, c) in obj {
            s += &format!(
                "closed loop {:<12} + full log: {:>8.3} us/step  (bare replay {:.3} us; median ratio {:.3} x){}\n",
                name,
                f(&c["closed_loop_us_per_step"]),
                f(&c["bare_us_per_step"]),
                f(&c["closed_over_bare"]),
                if c["replay_same_path"] == json!(false) {
                    "  [replay left the closed loop's path]"
                } else {
                    ""
                }
            );
        }
    }
    s += &format!(
        "nominal model torque:             {:>8.1} ns/call\n",
        f(&b["model_torque_ns_per_call"])
    );
    s
}

/// The bench figures as the table `bench` prints.
pub fn bench_table(b: &serde_json::Value) -> String {
    let f = |k: &str| b[k].as_f64().unwrap_or(f64::NAN);
    let mut s = format!(
        "plant {} ({}, timestep {} s), {} physics steps per run\n",
        b["plant"].as_str().unwrap_or("?"),
        b["integrator"].as_str().unwrap_or("?"),
        f("timestep_s"),
        b["steps_per_run"]
    );
    s += &format!(
        "bare mj_step:                     {:>8.3} us/step\n",
        f("bare_us_per_step")
    );
    s += &format!(
        "closed loop, PDR + full log:      {:>8.3} us/step\n",
        f("closed_loop_us_per_step")
    );
    s += &format!(
        "closed loop / bare:               {:>8.3}\n",
        f("closed_over_bare")
    );
    s += &format!(
        "ES learning:                      {:>8.3} M simulated steps/s\n",
        f("learning_msteps_per_s")
    );
    if b.get("reproduce_wall_s").is_some() {
        s += &format!(
            "whole reproduction (wall):        {:>8.3} s\n",
            f("reproduce_wall_s")
        );
    }
    s
}
