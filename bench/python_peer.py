#!/usr/bin/env python3
"""Python peer of `cobot-track bench`: the PDR closed loop of paper_sine.toml in Python.

What is measured (all on the same perturbed MuJoCo 3.17 plant as the Rust binary, which
loads the very same libmujoco.so.3.17.0, taken from the PyPI wheel by scripts/setup.sh):

  * bare mj_step per step: `mujoco.mj_step` called from a Python loop on the perturbed
    two-link model (RK4, 1 ms), constant applied torque of 1 N m on both joints, from rest
    at q = 0, 10 000 steps: the work of `bench`'s bare figure. Also timed with the loop
    inside C (`mj_step(m, d, nstep)`), MuJoCo's physics cost without Python's call cost.
  * closed loop per step: the robust PD law of the paper (PDR, Eq. 22) on the nominal
    closed-form model, written with numpy the way a controls engineer would write it (a
    function per step computing H, C, G as numpy arrays), the sine disturbance Xi(t)
    entering as qfrc_applied = tau - Xi(t) at each physics step's start time, 10 s at
    1 ms, every step's t, q, qd, q_d, qd_d, tau logged into preallocated numpy arrays.

The Python bindings install a profiler clock in MuJoCo's global mjcb_time when they are
imported (so that MjData.timer is filled in); MuJoCo then reads the clock around every
pipeline stage, which on this small RK4 model costs about as much as the physics itself.
The Rust binary runs without it. Every Python figure is therefore taken twice: as imported
(what a Python user gets) and with mjcb_time cleared (through ctypes on the loaded
libmujoco), where the physics is the same on both sides.

It then runs `cobot-track bench --no-reproduce --json --repeat N` N times (the best of each
figure counts) and prints the sides
together: the speed ratio (Python closed loop / ours), its ceiling (Python closed loop /
our bare mj_step: our closed loop can never take less than our bare physics) and the
fraction of the ceiling reached. Finally it runs `cobot-track run scenarios/paper_sine.toml`
and compares the Python trajectory with PDR.csv step by step.

Run from anywhere (paths are taken relative to the repository):

    python3 -m venv .venv-peer
    .venv-peer/bin/pip install -r bench/requirements.txt
    cargo build --release
    .venv-peer/bin/python bench/python_peer.py [--binary PATH] [--repeat N] [--lyapunov]

Each timing is the best of N repetitions (default 3). Run on an otherwise idle machine.
"""

import argparse
import csv
import ctypes
import glob
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time

import mujoco
import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODEL = os.path.join(REPO, "models", "two_link.xml")
SCENARIO = os.path.join(REPO, "scenarios", "paper_sine.toml")

# ---- The scenario (scenarios/paper_sine.toml) ---------------------------------------
DT = 0.001  # s, physics timestep = control period
DURATION = 10.0  # s
MASS_SCALE = {"link1": 1.05, "link2": 1.3}
DAMPING = {"joint1": 0.4, "joint2": 0.4}  # N m s/rad
# Disturbance Xi(t) = a sin(w t) per joint: amplitude [N m], frequency [rad/s].
DIST_AMP = np.array([0.3, 0.1])
DIST_FREQ = np.array([3.0, 5.0])
# Reference q_d(t) = A sin(w t) on both joints.
REF_AMP = np.array([math.pi / 6, math.pi / 6])
REF_FREQ = np.array([math.pi / 2, math.pi / 2])

# ---- PDR gains (the scenario's PDR entry) --------------------------------------------
KP = np.diag([10.0, 10.0])
KD = np.diag([5.0, 5.0])
S = np.diag([5.0, 5.0])
KAPPA = 0.5
D0, D1 = 1.0, 0.5

# ---- Nominal closed-form model (paper Table 1): what the controller knows ----------
M1, M2 = 4.8152, 0.7134
L1, LC1, LC2 = 0.31, 0.132, 0.118
I1, I2 = 7.561, 0.116
S1, S2 = 0.2, 0.1
G = 9.81
D_NOM = np.diag([S1, S2])


def mass_matrix(q):
    c2 = np.cos(q[1])
    h22 = I2 + M2 * LC2**2
    h12 = I2 + M2 * (LC2**2 + L1 * LC2 * c2)
    h11 = I1 + I2 + M1 * LC1**2 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2)
    return np.array([[h11, h12], [h12, h22]])


def coriolis_matrix(q, qd):
    h = M2 * L1 * LC2 * np.sin(q[1])
    return np.array([[-h * qd[1], -h * (qd[0] + qd[1])], [h * qd[0], 0.0]])


def gravity(q):
    c12 = np.cos(q[0] + q[1])
    return np.array(
        [
            G * ((M1 * LC1 + M2 * L1) * np.cos(q[0]) + M2 * LC2 * c12),
            G * M2 * LC2 * c12,
        ]
    )


def pdr_torque(q, qd, q_d, qd_d, qdd_d):
    """Paper Eq. 22 on the nominal model."""
    e = q - q_d
    e_dot = qd - qd_d
    qd_r = qd_d - S @ e
    qdd_r = qdd_d - S @ e_dot
    s = e_dot + S @ e
    d = D0 + D1 * np.linalg.norm(qd)
    return (
        mass_matrix(q) @ qdd_r
        + coriolis_matrix(q, qd) @ qd_r
        + gravity(q)
        + D_NOM @ qd
        - KP @ e
        - KD @ e_dot
        - KAPPA * s * d**2
    )


def lyapunov(q, e, e_dot):
    """V = 1/2 s^T H s + 1/2 e^T (Kp + S Kd) e (paper Eq. 30), as the Rust log records."""
    s = e_dot + S @ e
    return 0.5 * s @ mass_matrix(q) @ s + 0.5 * e @ (KP + S @ KD) @ e


def reference(t):
    x = REF_FREQ * t
    s, c = np.sin(x), np.cos(x)
    return REF_AMP * s, REF_AMP * REF_FREQ * c, -REF_AMP * REF_FREQ**2 * s


def disturbance(t):
    return DIST_AMP * np.sin(DIST_FREQ * t)


# ---- MuJoCo's profiler clock -----------------------------------------------------------
class ProfilerClock:
    """The mjcb_time pointer of the libmujoco that the bindings loaded."""

    def __init__(self):
        here = os.path.dirname(mujoco.__file__)
        names = [os.path.join(here, f"libmujoco.so.{mujoco.__version__}")]
        names += sorted(glob.glob(os.path.join(here, "libmujoco*")))
        self.ptr = None
        for name in names:
            if os.path.exists(name):
                # dlopen of an already loaded path returns that library, not a second copy.
                self.ptr = ctypes.c_void_p.in_dll(ctypes.CDLL(name), "mjcb_time")
                break
        self.installed = self.ptr.value if self.ptr is not None else None

    def available(self):
        return self.ptr is not None

    def set(self, on):
        if self.ptr is not None:
            self.ptr.value = self.installed if on else None


# ---- Other load on the machine -------------------------------------------------------
class OtherLoad:
    """CPU cores that other processes used during a block (Linux /proc/stat; else None).

    Busy time of the whole machine minus this process's and its finished children's."""

    def __enter__(self):
        self.cores = None
        self._start = (time.perf_counter(), _machine_busy(), _own_cpu())
        return self

    def __exit__(self, *exc):
        t0, busy0, own0 = self._start
        busy1 = _machine_busy()
        if busy0 is not None and busy1 is not None:
            wall = time.perf_counter() - t0
            self.cores = max(0.0, (busy1 - busy0 - (_own_cpu() - own0)) / max(wall, 1e-9))
        return False


def _machine_busy():
    """Seconds of busy CPU time of the whole machine since boot, or None."""
    try:
        with open("/proc/stat") as f:
            v = [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    # user nice system idle iowait irq softirq steal ...: all but idle and iowait
    return (sum(v[:8]) - v[3] - v[4]) / os.sysconf("SC_CLK_TCK")


def _own_cpu():
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def load_note(loads):
    """One line on the other load seen during the measured blocks."""
    seen = [x for x in loads if x is not None]
    if not seen:
        return "other load on the machine: unknown (no /proc/stat)"
    worst = max(seen)
    line = f"other processes used up to {worst:.2f} of {os.cpu_count()} cores during the measurements"
    if worst > 0.25:
        line += " -- the figures may be disturbed; rerun on an idle machine"
    return line


# ---- The plant -----------------------------------------------------------------------
def load_plant():
    """The perturbed MuJoCo model, as the Rust plant builds it, and an MjData."""
    m = mujoco.MjModel.from_xml_path(MODEL)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_ACTUATION
    # The Rust plant switches off the stages that can do nothing on this model (no geom pair
    # can touch, no limit, equality or friction loss): the same physics, and the same work.
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    m.opt.timestep = DT
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    for body, k in MASS_SCALE.items():
        m.body(body).mass[0] *= k  # mass only; the rotational inertia is kept
    for joint, v in DAMPING.items():
        m.dof_damping[m.joint(joint).dofadr[0]] = v
    d = mujoco.MjData(m)
    mujoco.mj_setConst(m, d)  # derived constants after the changes, as the plant does
    return m, d


def reset(m, d):
    """At rest at q = 0, forward-computed (Plant::reset)."""
    mujoco.mj_resetData(m, d)
    d.qpos[:] = 0.0
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)


def time_bare(m, d, steps):
    """Seconds for `steps` mj_step calls from a Python loop (constant torque of 1 N m)."""
    reset(m, d)
    d.qfrc_applied[:] = 1.0
    step = mujoco.mj_step
    t0 = time.perf_counter()
    for _ in range(steps):
        step(m, d)
    return time.perf_counter() - t0


def time_bare_in_c(m, d, steps):
    """Seconds for the same steps with the loop inside MuJoCo (mj_step's nstep)."""
    reset(m, d)
    d.qfrc_applied[:] = 1.0
    t0 = time.perf_counter()
    mujoco.mj_step(m, d, nstep=steps)
    return time.perf_counter() - t0


def closed_loop(m, d, steps, with_v=False):
    """One PDR run with full logging; returns (seconds, log)."""
    log = {
        "t": np.empty(steps),
        "q": np.empty((steps, 2)),
        "qd": np.empty((steps, 2)),
        "q_d": np.empty((steps, 2)),
        "qd_d": np.empty((steps, 2)),
        "tau": np.empty((steps, 2)),
    }
    if with_v:
        log["v"] = np.empty(steps)
    reset(m, d)
    t0 = time.perf_counter()
    for k in range(steps):
        t = k * DT
        q = d.qpos.copy()
        qd = d.qvel.copy()
        q_d, qd_d, qdd_d = reference(t)
        tau = pdr_torque(q, qd, q_d, qd_d, qdd_d)
        # The disturbance is evaluated at the physics step's start time (MuJoCo's clock).
        d.qfrc_applied[:] = tau - disturbance(d.time)
        mujoco.mj_step(m, d)
        log["t"][k] = t
        log["q"][k] = q
        log["qd"][k] = qd
        log["q_d"][k] = q_d
        log["qd_d"][k] = qd_d
        log["tau"][k] = tau
        if with_v:
            log["v"][k] = lyapunov(q, q - q_d, qd - qd_d)
    elapsed = time.perf_counter() - t0
    if not np.isfinite(log["q"]).all():
        raise RuntimeError("the Python closed loop diverged (non-finite state)")
    return elapsed, log


def best_of(repeat, f):
    return min(f() for _ in range(repeat))


def measure(m, d, steps, repeat, with_v):
    """Python's bare (host loop, C loop) and closed-loop seconds per step, and one log."""
    closed_loop(m, d, 500, with_v)  # warm-up
    bare = best_of(repeat, lambda: time_bare(m, d, steps)) / steps
    bare_c = best_of(repeat, lambda: time_bare_in_c(m, d, steps)) / steps
    runs = [closed_loop(m, d, steps, with_v) for _ in range(repeat)]
    closed = min(r[0] for r in runs) / steps
    return {"bare": bare, "bare_c": bare_c, "closed": closed, "log": runs[0][1]}


# ---- Our side ------------------------------------------------------------------------
def run_ours(binary, args):
    try:
        p = subprocess.run(
            [binary, *args], cwd=REPO, capture_output=True, text=True, check=False
        )
    except OSError as e:
        sys.exit(f"error: cannot run {binary}: {e}")
    if p.returncode != 0:
        sys.exit(
            f"error: {binary} {' '.join(args)} exited with {p.returncode}:\n{p.stderr.strip()}"
        )
    return p.stdout


def read_trajectory(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    cols = ["t_s", "q1_rad", "q2_rad", "qd1_rad_per_s", "qd2_rad_per_s", "tau1_N_m",
            "tau2_N_m", "V_J"]
    return {c: np.array([float(r[c]) for r in rows]) for c in cols}


def main():
    ap = argparse.ArgumentParser(
        description="Time the PDR closed loop of paper_sine.toml in Python (numpy + MuJoCo) "
        "and compare it with `cobot-track bench`.",
    )
    ap.add_argument(
        "--binary",
        default=os.path.join(REPO, "target", "release", "cobot-track"),
        help="the cobot-track binary (default: target/release/cobot-track of this repository)",
    )
    ap.add_argument("--repeat", type=int, default=3,
                    help="repetitions per timing; the best counts (default 3)")
    ap.add_argument("--lyapunov", action="store_true",
                    help="also compute and log V (paper Eq. 30) every step, as our closed loop does")
    a = ap.parse_args()
    binary = os.path.abspath(a.binary)
    if not (os.path.isfile(binary) and os.access(binary, os.X_OK)):
        sys.exit(f"error: the binary {binary} is missing or not executable "
                 "(build it with cargo build --release)")
    if a.repeat < 1:
        sys.exit("error: --repeat must be at least 1")

    m, d = load_plant()
    steps = int(round(DURATION / DT))
    clock = ProfilerClock()
    print(f"MuJoCo {mujoco.__version__}, numpy {np.__version__}, Python {sys.version.split()[0]}")
    print(f"plant {os.path.relpath(MODEL, REPO)} perturbed as paper_sine.toml: RK4, "
          f"timestep {m.opt.timestep} s, {steps} physics steps per run, best of {a.repeat}")
    print("Python logs t, q, qd, q_d, qd_d, tau" + (" and V" if a.lyapunov else "")
          + " each step; ours logs t, q, qd, q_d, qd_d, tau_cmd, tau and V")

    loads = []
    cols = {}
    with OtherLoad() as load:
        cols["default"] = measure(m, d, steps, a.repeat, a.lyapunov)
    loads.append(load.cores)
    if clock.available() and clock.installed:
        clock.set(False)
        try:
            with OtherLoad() as load:
                cols["no clock"] = measure(m, d, steps, a.repeat, a.lyapunov)
            loads.append(load.cores)
        finally:
            clock.set(True)
    else:
        print("note: the bindings installed no profiler clock (mjcb_time is NULL); "
              "one Python column only")

    # Our figures: the best of `repeat` invocations, each itself the best of `repeat`
    # timings (one process alone swings by 10-20 % on a shared 2-core machine).
    with OtherLoad() as load:
        ours = [json.loads(run_ours(binary, ["bench", "--no-reproduce", "--json", "--repeat",
                                             str(a.repeat)])) for _ in range(a.repeat)]
    loads.append(load.cores)
    our_bare = min(o["bare_us_per_step"] for o in ours) * 1e-6
    our_closed = min(o["closed_loop_us_per_step"] for o in ours) * 1e-6

    us = 1e6
    names = list(cols)
    heads = {"default": "Python", "no clock": "Python"}
    subs = {"default": "as imported", "no clock": "mjcb_time off"}
    w = 44

    def row(label, vals, ours_val, fmt="{:>15.3f}"):
        line = f"{label:<{w}}" + "".join(fmt.format(v) for v in vals)
        return line + (f"{ours_val:>10.3f}" if isinstance(ours_val, float) else f"{ours_val:>10}")

    print()
    print(f"{'us per physics step':<{w}}" + "".join(f"{heads[n]:>15}" for n in names) + f"{'ours':>10}")
    print(f"{'':<{w}}" + "".join(f"{subs[n]:>15}" for n in names))
    print(row("bare mj_step (loop in the host language)", [cols[n]["bare"] * us for n in names], our_bare * us))
    print(row("bare mj_step (loop inside C, nstep)", [cols[n]["bare_c"] * us for n in names], "-"))
    print(row("closed loop, PDR + full log", [cols[n]["closed"] * us for n in names], our_closed * us))
    print(row("closed loop / bare (host-language loop)", [cols[n]["closed"] / cols[n]["bare"] for n in names],
              our_closed / our_bare))
    print()
    ratios = [cols[n]["closed"] / our_closed for n in names]
    ceilings = [cols[n]["closed"] / our_bare for n in names]
    print(row("speed ratio, Python closed loop / ours", ratios, "", "{:>14.2f}x"))
    print(row("ceiling, Python closed loop / our bare", ceilings, "", "{:>14.2f}x"))
    if "no clock" in cols:
        c = cols["no clock"]
        print(row("  cross-check: Python closed / Python bare", [c["closed"] / c["bare_c"]], "",
                  "{:>29.2f}x"))
    print(row("fraction of the ceiling reached", [r / c * 100 for r, c in zip(ratios, ceilings)], "",
              "{:>14.1f}%"))
    print()
    print("The ceiling holds because our closed loop can never take less than our bare")
    print("mj_step. Both sides run the same libmujoco.so.3.17.0; 'as imported' includes the")
    print("profiler clock that the Python bindings put in mjcb_time (ours has none), so only")
    print("the 'mjcb_time off' column compares equal physics.")
    print(load_note(loads))
    if our_closed < our_bare:
        print("warning: our closed loop timed faster than our bare mj_step: the machine is noisy, "
              "rerun with a larger --repeat on an idle machine")

    # ---- Same trajectory? -------------------------------------------------------------
    out = tempfile.mkdtemp(prefix="python-peer-")
    try:
        run_ours(binary, ["run", SCENARIO, "--out", out, "--force"])
        ref = read_trajectory(os.path.join(out, "PDR.csv"))
    finally:
        shutil.rmtree(out, ignore_errors=True)
    print()
    status = 0
    for n in names:
        log = cols[n]["log"]
        if len(ref["t_s"]) != steps:
            print(f"trajectory check FAILED: PDR.csv has {len(ref['t_s'])} rows, Python logged {steps}")
            return 1
        dq = np.max(np.abs(log["q"] - np.column_stack([ref["q1_rad"], ref["q2_rad"]])))
        dqd = np.max(np.abs(log["qd"] - np.column_stack([ref["qd1_rad_per_s"], ref["qd2_rad_per_s"]])))
        dtau = np.max(np.abs(log["tau"] - np.column_stack([ref["tau1_N_m"], ref["tau2_N_m"]])))
        dt = np.max(np.abs(log["t"] - ref["t_s"]))
        extra = ""
        if "v" in log:
            extra = f", max |dV| = {np.max(np.abs(log['v'] - ref['V_J'])):.3e} J"
        ok = dq < 1e-9
        status |= 0 if ok else 1
        print(f"trajectory ({subs[n]}) vs our PDR.csv, {steps} steps: max |dq| = {dq:.3e} rad, "
              f"max |dqd| = {dqd:.3e} rad/s, max |dtau| = {dtau:.3e} N m, max |dt| = {dt:.1e} s{extra}"
              + ("" if ok else "  <- MISMATCH"))
    print("trajectory check " + ("passed: the Python loop computes the same trajectory" if status == 0
                                 else "FAILED: the Python loop does not compute the same trajectory"))
    return status


if __name__ == "__main__":
    sys.exit(main())
