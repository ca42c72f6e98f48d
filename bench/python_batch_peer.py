#!/usr/bin/env python3
"""Python batch peer of `cobot-track sweep`: many sampled plants at once with mujoco.batch.

What is measured: simulated physics steps per second of the PDR closed loop (paper Eq. 22,
the gains of paper_sweep.toml) on N sampled plants (default 256), 10 s at 1 ms with RK4,
run with MuJoCo's own Python batch API, `mujoco.batch.Batch` (MuJoCo 3.17):

  * one Batch of N simulations of the perturbed two-link model on T threads (default 2);
  * per-simulation model fields through Batch.expand: body_mass of link1 and link2 and
    dof_damping of both joints, then Batch.set_const() so the derived constants follow;
  * each control step (= one physics step), a numpy-vectorised PDR over all N plants at
    once, reading the bound qpos/qvel rows and writing qfrc_applied = tau - Xi(t), where
    Xi(t) has the sample's drawn amplitude on joint 1; then Batch.step();
  * the sweep's per-sample metrics for PDR accumulated on the fly (RMSE and steady-state
    max |e| per joint, effort), and checked against our samples.csv, so the peer is seen
    to simulate the same plants and compute the same trajectories.

The plants are the ones our sweep draws: the script runs `cobot-track sweep
scenarios/paper_sweep.toml --samples N --threads T` first and reads the drawn values of
each sample from its samples.csv. That sweep runs 4 controllers (PD, PDR, CT, PDRF) per
sample; its timing.json counts every controller's physics steps. For a like-for-like
figure the script also runs our sweep on a PDR-only copy of paper_sweep.toml (written to a
temporary folder; same samples, since a sample's draws depend only on the sweep seed and
its index). Both of our figures and the Python one are simulated physics steps per second
of wall time, and the set-up (model loading, per-sample fields) is inside each timing.

As in python_peer.py, the Python figures are taken with the profiler clock that the
Python bindings install in mjcb_time (as imported) and without it (cleared through
ctypes), since the batch's threads call the same mj_step.

Run from anywhere:

    python3 -m venv .venv-peer
    .venv-peer/bin/pip install -r bench/requirements.txt
    cargo build --release
    .venv-peer/bin/python bench/python_batch_peer.py [--binary PATH] [--samples 256]
        [--threads 2] [--repeat 3]

Each figure is the best of --repeat runs. Run on an otherwise idle machine.
"""

import argparse
import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib

import mujoco
import numpy as np
from mujoco import batch as mjbatch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import python_peer as peer  # noqa: E402  (the plant, the nominal model, the clock)

REPO = peer.REPO
SWEEP = os.path.join(REPO, "scenarios", "paper_sweep.toml")
# The sweep's parameters, in the order of samples.csv's value columns.
TARGETS = [
    "body.link2.mass_scale",
    "body.link1.mass_scale",
    "joint.joint1.damping",
    "joint.joint2.damping",
    "disturbance.0.amplitude",
]


# ---- PDR on N plants at once -----------------------------------------------------------
def sweep_gains(path):
    """PDR's gains and the scenario's timing from paper_sweep.toml."""
    with open(path, "rb") as f:
        sc = tomllib.load(f)
    pdr = [c for c in sc["controllers"] if c["name"] == "PDR"]
    if len(pdr) != 1:
        sys.exit(f"error: {path} has no single controller named PDR")
    c = pdr[0]
    p = sc["plant"]
    dist = sc["plant"]["perturbation"]["disturbance"]
    params = [x["target"] for x in sc["sweep"]["parameters"]]
    if params != TARGETS:
        sys.exit(f"error: {path} sweeps {params}; this peer knows {TARGETS}")
    if p.get("control_period", p["timestep"]) != p["timestep"] or p["integrator"] != "rk4":
        sys.exit("error: the peer expects one RK4 physics step per control period")
    return {
        "kp": np.array(c["kp"]), "kd": np.array(c["kd"]), "s": np.array(c["s"]),
        "kappa": c["kappa"], "d0": c["bound"]["d0"], "d1": c["bound"]["d1"],
        "dt": p["timestep"], "duration": sc["duration"],
        "ss_window": sc["metrics"]["steady_state_window"],
        "dist_amp": np.array([x["amplitude"] for x in dist]),
        "dist_freq": np.array([x["frequency"] for x in dist]),
        "ref_amp": np.array(sc["reference"]["amplitude"]),
        "ref_freq": np.array(sc["reference"]["frequency"]),
    }


def pdr_batch(g, q, qd, q_d, qd_d, qdd_d):
    """PDR (paper Eq. 22) on the nominal model for every plant: q, qd are (N, 2)."""
    e = q - q_d
    e_dot = qd - qd_d
    qd_r = qd_d - g["s"] * e
    qdd_r = qdd_d - g["s"] * e_dot
    s = e_dot + g["s"] * e
    d = g["d0"] + g["d1"] * np.linalg.norm(qd, axis=1)
    c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    c1, c12 = np.cos(q[:, 0]), np.cos(q[:, 0] + q[:, 1])
    n = len(q)
    P = peer
    H = np.empty((n, 2, 2))
    H[:, 0, 0] = P.I1 + P.I2 + P.M1 * P.LC1**2 + P.M2 * (P.L1**2 + P.LC2**2 + 2 * P.L1 * P.LC2 * c2)
    H[:, 0, 1] = H[:, 1, 0] = P.I2 + P.M2 * (P.LC2**2 + P.L1 * P.LC2 * c2)
    H[:, 1, 1] = P.I2 + P.M2 * P.LC2**2
    h = P.M2 * P.L1 * P.LC2 * s2
    C = np.zeros((n, 2, 2))
    C[:, 0, 0] = -h * qd[:, 1]
    C[:, 0, 1] = -h * (qd[:, 0] + qd[:, 1])
    C[:, 1, 0] = h * qd[:, 0]
    G = np.stack(
        [P.G * ((P.M1 * P.LC1 + P.M2 * P.L1) * c1 + P.M2 * P.LC2 * c12), P.G * P.M2 * P.LC2 * c12],
        axis=1,
    )
    damping = np.array([P.S1, P.S2])
    return (
        (H @ qdd_r[:, :, None])[:, :, 0]
        + (C @ qd_r[:, :, None])[:, :, 0]
        + G
        + damping * qd
        - g["kp"] * e
        - g["kd"] * e_dot
        - g["kappa"] * s * (d * d)[:, None]
    )


def run_batch(g, values, nthread):
    """One sweep of PDR over the plants in `values` (N, 5); returns (seconds, metrics)."""
    steps = int(round(g["duration"] / g["dt"]))
    dt = g["dt"]
    n = len(values)
    t0 = time.perf_counter()
    m, _ = peer.load_plant()
    b = mjbatch.Batch(m, n, nthread)
    mass = b.expand("body_mass")
    file_mass = mujoco.MjModel.from_xml_path(peer.MODEL).body_mass
    for body, col in (("link2", 0), ("link1", 1)):
        i = m.body(body).id
        mass[:, i] = file_mass[i] * values[:, col]
    damping = b.expand("dof_damping")
    damping[:, m.joint("joint1").dofadr[0]] = values[:, 2]
    damping[:, m.joint("joint2").dofadr[0]] = values[:, 3]
    b.set_const()
    b.reset()  # model defaults (at rest at q = 0) and mj_forward
    amp = np.tile(g["dist_amp"], (n, 1))
    amp[:, 0] = values[:, 4]
    qpos, qvel = b.bind("qpos"), b.bind("qvel")
    qfrc, clock = b.bind("qfrc_applied"), b.bind("time")
    sum_e2 = np.zeros((n, 2))
    ss_max = np.zeros((n, 2))
    effort = np.zeros(n)
    ss_from = steps * dt - g["ss_window"]
    for k in range(steps):
        t = k * dt
        x = g["ref_freq"] * t
        sn, cs = np.sin(x), np.cos(x)
        q_d = g["ref_amp"] * sn
        qd_d = g["ref_amp"] * g["ref_freq"] * cs
        qdd_d = -g["ref_amp"] * g["ref_freq"] ** 2 * sn
        tau = pdr_batch(g, qpos, qvel, q_d, qd_d, qdd_d)
        # Xi at each simulation's physics time, the start of this step.
        qfrc[:] = tau - amp * np.sin(g["dist_freq"] * clock[:, None])
        e = qpos - q_d
        sum_e2 += e * e
        if t >= ss_from:
            np.maximum(ss_max, np.abs(e), out=ss_max)
        effort += (tau * tau).sum(axis=1) * dt
        b.step()
    elapsed = time.perf_counter() - t0
    deg = 180.0 / math.pi
    metrics = {
        "rmse_deg": np.sqrt(sum_e2 / steps) * deg,
        "ss_max_abs_deg": ss_max * deg,
        "effort": effort,
        "finite": np.isfinite(qpos).all(axis=1),
    }
    return elapsed, n * steps, metrics


# ---- Our side ------------------------------------------------------------------------
def pdr_only(text):
    """paper_sweep.toml with every [[controllers]] block but PDR's removed, and the model
    paths made absolute (the copy lives in a temporary folder)."""
    lines = text.splitlines(keepends=True)
    out, block, keep = [], None, True

    def flush():
        if block is not None and keep:
            out.extend(block)

    for line in lines:
        head = line.strip()
        if head.startswith("["):
            flush()
            if head == "[[controllers]]":
                block, keep = [line], False
                continue
            block = None
        if block is not None:
            block.append(line)
            if re.match(r'\s*name\s*=\s*"PDR"\s*(#.*)?$', line):
                keep = True
        else:
            out.append(line)
    flush()
    text = "".join(out)
    models = os.path.join(REPO, "models")
    text = text.replace('"../models/', json.dumps(models + "/")[:-1])
    gains = os.path.join(REPO, "scenarios", "paper_gains.toml")
    text = text.replace('"paper_gains.toml"', json.dumps(gains))
    sc = tomllib.loads(text)
    if [c["name"] for c in sc["controllers"]] != ["PDR"]:
        raise ValueError("could not cut paper_sweep.toml down to PDR alone")
    return text


def run_sweep(binary, scenario, samples, threads, out):
    cmd = [binary, "sweep", scenario, "--samples", str(samples), "--out", out, "--force",
           "--threads", str(threads)]
    p = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, check=False)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited with {p.returncode}: {p.stderr.strip()}")
    with open(os.path.join(out, "timing.json")) as f:
        timing = json.load(f)
    with open(os.path.join(out, "samples.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    return timing, rows


def pdr_rows(rows, samples):
    rows = sorted((r for r in rows if r["controller"] == "PDR"), key=lambda r: int(r["sample"]))
    if [int(r["sample"]) for r in rows] != list(range(samples)):
        sys.exit("error: our samples.csv does not hold one PDR row per sample")
    values = np.array([[float(r[t]) for t in TARGETS] for r in rows])
    ref = {
        "rmse_deg": np.array([[float(r["rmse_deg_1"]), float(r["rmse_deg_2"])] for r in rows]),
        "ss_max_abs_deg": np.array(
            [[float(r["ss_max_abs_deg_1"]), float(r["ss_max_abs_deg_2"])] for r in rows]),
        "effort": np.array([float(r["effort"]) for r in rows]),
        "diverged": np.array([r["diverged"] == "1" for r in rows]),
    }
    return values, ref


def main():
    ap = argparse.ArgumentParser(
        description="Throughput of many PDR closed loops with mujoco.batch, against "
        "`cobot-track sweep` on the same sampled plants.",
    )
    ap.add_argument("--binary", default=os.path.join(REPO, "target", "release", "cobot-track"),
                    help="the cobot-track binary (default: target/release/cobot-track)")
    ap.add_argument("--samples", type=int, default=256, help="sampled plants (default 256)")
    ap.add_argument("--threads", type=int, default=2, help="threads on both sides (default 2)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per figure; the best counts")
    a = ap.parse_args()
    binary = os.path.abspath(a.binary)
    if not (os.path.isfile(binary) and os.access(binary, os.X_OK)):
        sys.exit(f"error: the binary {binary} is missing or not executable "
                 "(build it with cargo build --release)")
    if a.samples < 1 or a.threads < 1 or a.repeat < 1:
        sys.exit("error: --samples, --threads and --repeat must be at least 1")

    g = sweep_gains(SWEEP)
    steps = int(round(g["duration"] / g["dt"]))
    print(f"MuJoCo {mujoco.__version__}, numpy {np.__version__}, Python {sys.version.split()[0]}; "
          f"{os.cpu_count()} CPUs")
    print(f"{a.samples} sampled plants of {os.path.relpath(SWEEP, REPO)}, {a.threads} threads, "
          f"RK4 at {g['dt']} s, {g['duration']} s = {steps} physics steps per run, best of {a.repeat}")

    loads = []
    tmp = tempfile.mkdtemp(prefix="python-batch-peer-")
    try:
        # Our sweeps: the paper's (4 controllers) and a PDR-only copy.
        ours = {}
        with peer.OtherLoad() as load:
            best, rows = None, None
            for _ in range(a.repeat):
                timing, rows = run_sweep(binary, SWEEP, a.samples, a.threads,
                                         os.path.join(tmp, "sweep"))
                best = timing if best is None or timing["msteps_per_s"] > best["msteps_per_s"] else best
            ours["4 controllers"] = best
        loads.append(load.cores)
        values, ref = pdr_rows(rows, a.samples)
        try:
            with open(SWEEP) as f:
                only = pdr_only(f.read())
            path = os.path.join(tmp, "paper_sweep_pdr.toml")
            with open(path, "w") as f:
                f.write(only)
            with peer.OtherLoad() as load:
                best = None
                for _ in range(a.repeat):
                    timing, rows_pdr = run_sweep(binary, path, a.samples, a.threads,
                                                 os.path.join(tmp, "sweep_pdr"))
                    best = timing if best is None or timing["msteps_per_s"] > best["msteps_per_s"] else best
                ours["PDR only"] = best
            loads.append(load.cores)
            v2, _ = pdr_rows(rows_pdr, a.samples)
            if not np.array_equal(v2, values):
                print("note: the PDR-only sweep drew other plants than paper_sweep.toml; "
                      "its figure is left out")
                del ours["PDR only"]
        except (ValueError, RuntimeError, tomllib.TOMLDecodeError) as e:
            print(f"note: no PDR-only figure of ours ({e})")
    except RuntimeError as e:
        sys.exit(f"error: {e}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    # Python: mujoco.batch, with and without the bindings' profiler clock.
    clock = peer.ProfilerClock()
    configs = [("as imported", True)]
    if clock.available() and clock.installed:
        configs.append(("mjcb_time off", False))
    theirs = {}
    for name, on in configs:
        clock.set(on)
        try:
            run_batch(g, values[: min(8, len(values))], a.threads)  # warm-up
            with peer.OtherLoad() as load:
                runs = [run_batch(g, values, a.threads) for _ in range(a.repeat)]
            loads.append(load.cores)
        finally:
            clock.set(True)
        secs, nsteps, metrics = min(runs, key=lambda r: r[0])
        theirs[name] = (nsteps / secs, secs, metrics)

    print()
    print("Python: mujoco.batch.Batch (MuJoCo's own batch API): per-simulation body_mass and "
          "dof_damping (expand + set_const),")
    print(f"        {a.threads} batch threads, numpy-vectorised PDR over all {a.samples} plants "
          "per step, one Batch.step() per control step")
    print()
    print(f"{'simulated physics steps per second':<58}{'M steps/s':>10}{'wall s':>9}{'steps':>12}")
    for name, (rate, secs, _) in theirs.items():
        print(f"{'Python mujoco.batch, PDR, ' + name:<58}{rate / 1e6:>10.3f}{secs:>9.2f}"
              f"{a.samples * steps:>12}")
    for name, t in ours.items():
        print(f"{'ours, cobot-track sweep, ' + name:<58}{t['msteps_per_s']:>10.3f}"
              f"{t['seconds']:>9.2f}{t['simulated_steps']:>12}")
    print()
    print(f"{'ratio ours / Python':<34}" + "".join(f"{n:>18}" for n in theirs))
    for name, t in ours.items():
        print(f"{'  ' + name:<34}" + "".join(f"{t['msteps_per_s'] * 1e6 / r[0]:>17.2f}x"
                                             for r in theirs.values()))
    print()
    print("Both sides: the same plants (the values come from our samples.csv), the same")
    print("libmujoco.so.3.17.0, RK4 at 1 ms, one physics step per control step, steps counted")
    print("as simulated physics steps. Ours also builds each sample's plant from the XML, logs")
    print("every step (with V) and computes all metrics; the Python batch accumulates the")
    print("metrics checked below and keeps no log. With '4 controllers', ours also runs PD, CT")
    print("and PDRF (PD is cheaper per step than PDR); 'PDR only' is the like-for-like figure.")
    print(peer.load_note(loads))

    # ---- Same plants, same trajectories? ----------------------------------------------
    print()
    status = 0
    for name, (_, _, got) in theirs.items():
        worst = {}
        for key in ("rmse_deg", "ss_max_abs_deg", "effort"):
            rel = np.abs(got[key] - ref[key]) / np.maximum(np.abs(ref[key]), 1e-12)
            worst[key] = float(np.max(rel))
        fin = bool(got["finite"].all()) and not ref["diverged"].any()
        ok = fin and max(worst.values()) < 1e-9
        status |= 0 if ok else 1
        print(f"metrics ({name}) vs our samples.csv PDR rows, {a.samples} plants: max relative "
              f"difference rmse {worst['rmse_deg']:.1e}, ss max |e| {worst['ss_max_abs_deg']:.1e}, "
              f"effort {worst['effort']:.1e}" + ("" if ok else "  <- MISMATCH"))
    print("check " + ("passed: the batch simulates the same plants and trajectories" if status == 0
                      else "FAILED: the batch does not reproduce our PDR runs"))
    return status


if __name__ == "__main__":
    sys.exit(main())
