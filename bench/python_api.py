#!/usr/bin/env python3
"""Speed of the Python package and of external controllers (docs/python.md#speed).

Every figure is a wall time per control step, best of --repeat runs, measured in this one
process on whatever else the machine is doing (state the load beside the numbers):

1. callback overhead: a Python callback PDR (examples/python/laws.py) against the built-in
   PDR of the same scenario, on the paper arm (paper_sine) and the 7-DOF arm (arm7_sine);
2. a PD loop through cobot-track from Python (a Python callback PD, and the built-in PD)
   against the same PD in a pure-Python loop over the mujoco bindings on the same perturbed
   model (the loop bench/python_peer.py times, with PD instead of PDR): aim >= 3x faster;
3. the external controller's lock-step round trip (examples/external/pd.c) against the
   floor of the transport, a bare C pipe ping-pong of the same frame sizes (bench/pingpong.c)
   measured in the same run: aim <= 1.5x;
4. the gymnasium env's step against mujoco's own bare mj_step as imported: aim <= 2x.

Importing the mujoco Python bindings installs a profiler clock in MuJoCo's global mjcb_time,
which then slows every MuJoCo call in that process, cobot-track's included (it runs on the
same libmujoco). A cobot_track user does not import mujoco, so cobot-track's side is timed
in a child process that never imports it, and the peers in this one, as imported.

    pip install ./python gymnasium
    python bench/python_api.py [--repeat 3] [--steps 5000] [--json]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import cobot_track as ct

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(REPO, "examples", "python"))
from laws import from_settings  # noqa: E402


def text(path, duration, controllers=None):
    t = open(path).read()
    if controllers is not None:
        t = t.split("[[controllers]]")[0] + controllers
    out = []
    for line in t.splitlines():
        if line.startswith("duration"):
            line = f"duration = {duration}"
        elif line.startswith("steady_state_window"):
            line = f"steady_state_window = {max(duration / 2, 0.001)}"
        out.append(line)
    return "\n".join(out) + "\n"


def best(f, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def per_step_us(f, steps, repeat):
    return best(f, repeat) / steps * 1e6


def callback_overhead(args):
    rows = {}
    for label, path in [("paper arm (2 DOF)", "scenarios/paper_sine.toml"), ("7-DOF arm", "tests/scenarios/arm7_sine.toml")]:
        full = os.path.join(REPO, path)
        sc = ct.loads(text(full, args.steps / 1000.0), base_dir=os.path.dirname(full))
        mine = from_settings(sc, "PDR")
        builtin = per_step_us(lambda: sc.run("PDR"), sc.steps, args.repeat)
        python = per_step_us(lambda: sc.run("PDR_py", controller=mine), sc.steps, args.repeat)
        rows[label] = {"builtin_pdr_us": builtin, "python_pdr_us": python, "overhead_us": python - builtin}
    return rows


def python_pd_peer(steps):
    """PD on the perturbed two-link model in a pure-Python loop over the mujoco bindings."""
    import mujoco

    m = mujoco.MjModel.from_xml_path(os.path.join(REPO, "models", "two_link.xml"))
    m.opt.timestep = 0.001
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    m.body_mass[1] *= 1.05
    m.body_mass[2] *= 1.3
    m.dof_damping[:] = [0.4, 0.4]
    d = mujoco.MjData(m)
    amp, w = np.pi / 6, np.pi / 2
    kp, kd = 10.0, 5.0
    log = np.zeros((steps, 7))
    for k in range(steps):
        t = k * 0.001
        q_ref, qd_ref = amp * np.sin(w * t), amp * w * np.cos(w * t)
        q, qd = d.qpos.copy(), d.qvel.copy()
        tau = -kp * (q - q_ref) - kd * (qd - qd_ref)
        d.qfrc_applied[:] = tau - np.array([0.3 * np.sin(3.0 * t), 0.1 * np.sin(5.0 * t)])
        mujoco.mj_step(m, d)
        log[k, 0] = t
        log[k, 1:3], log[k, 3:5], log[k, 5:7] = q, qd, tau
    return log


def pd_loop(args):
    full = os.path.join(REPO, "scenarios", "paper_sine.toml")
    sc = ct.loads(text(full, args.steps / 1000.0), base_dir=os.path.dirname(full))

    def pd(t, q, qd, q_ref, qd_ref, qdd_ref):
        return -10.0 * (q - q_ref) - 5.0 * (qd - qd_ref)

    ours_cb = per_step_us(lambda: sc.run("pd", controller=pd), sc.steps, args.repeat)
    ours_builtin = per_step_us(lambda: sc.run("PD"), sc.steps, args.repeat)
    return {"cobot_track_python_callback_us": ours_cb, "cobot_track_builtin_us": ours_builtin}


def external_round_trip(args):
    tmp = tempfile.mkdtemp()
    exe, pp = os.path.join(tmp, "pd_controller"), os.path.join(tmp, "pingpong")
    subprocess.run(["cc", "-O2", "-ffp-contract=off", "-o", exe, os.path.join(REPO, "examples", "external", "pd.c")], check=True)
    subprocess.run(["cc", "-O2", "-o", pp, os.path.join(REPO, "bench", "pingpong.c")], check=True)
    full = os.path.join(REPO, "scenarios", "paper_sine.toml")
    ctrls = f"""
[[controllers]]
name = "PD"
type = "pd"
kp = [10.0, 10.0]
kd = [5.0, 5.0]
[[controllers]]
name = "PD_C"
type = "external"
command = ["{exe}", "10,10", "5,5"]
"""
    sc = ct.loads(text(full, args.steps / 1000.0, ctrls), base_dir=os.path.dirname(full))
    builtin = per_step_us(lambda: sc.run("PD"), sc.steps, args.repeat)
    # Process start-up and handshake, timed on a one-step run, are taken out.
    sc1 = ct.loads(text(full, 0.002, ctrls), base_dir=os.path.dirname(full))
    start = best(lambda: sc1.run("PD_C"), args.repeat)
    ext = (best(lambda: sc.run("PD_C"), args.repeat) - start) / sc.steps * 1e6
    floors = [float(subprocess.run([pp, "2", str(args.steps)], check=True, capture_output=True, text=True).stdout) / 1000.0 for _ in range(args.repeat)]
    floor = min(floors)
    rt = ext - builtin
    return {"builtin_pd_us": builtin, "external_pd_us": ext, "round_trip_us": rt, "pipe_floor_us": floor, "ratio_to_floor": rt / floor}


def env_step(args):
    import gymnasium  # noqa: F401

    env = ct.TrackingEnv(os.path.join(REPO, "scenarios", "paper_sine.toml"))
    env.reset(seed=0)
    a = np.zeros(2)
    n = min(args.steps, env.scenario.steps - 1)

    def steps():
        env.reset(seed=0)
        for _ in range(n):
            env.step(a)

    return {"env_step_us": per_step_us(steps, n, args.repeat)}


def bare_mj_step(args):
    import mujoco

    n = args.steps
    m = mujoco.MjModel.from_xml_path(os.path.join(REPO, "models", "two_link.xml"))
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    d = mujoco.MjData(m)

    def bare():
        for _ in range(n):
            mujoco.mj_step(m, d)

    return per_step_us(bare, n, args.repeat)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--ours", action="store_true", help="only cobot-track's side (the child process)")
    args = ap.parse_args()
    if args.ours:
        assert "mujoco" not in sys.modules
        ours = {
            "callback_overhead": callback_overhead(args),
            "pd_loop": pd_loop(args),
            "external_round_trip": external_round_trip(args),
            "env_step": env_step(args),
        }
        assert "mujoco" not in sys.modules
        print(json.dumps(ours))
        return
    child = subprocess.run(
        [sys.executable, os.path.abspath(__file__), "--ours", "--repeat", str(args.repeat), "--steps", str(args.steps)],
        check=True, capture_output=True, text=True,
    )
    res = json.loads(child.stdout.strip().splitlines()[-1])
    res["load_average"] = os.getloadavg()[0]
    p = res["pd_loop"]
    p["pure_python_mujoco_us"] = per_step_us(lambda: python_pd_peer(args.steps), args.steps, args.repeat)
    p["speedup_callback"] = p["pure_python_mujoco_us"] / p["cobot_track_python_callback_us"]
    p["speedup_builtin"] = p["pure_python_mujoco_us"] / p["cobot_track_builtin_us"]
    g = res["env_step"]
    g["bare_mj_step_us"] = bare_mj_step(args)
    g["ratio"] = g["env_step_us"] / g["bare_mj_step_us"]
    if args.json:
        print(json.dumps(res, indent=2))
        return
    print(f"load average (1 min): {res['load_average']:.2f}")
    for k, v in res["callback_overhead"].items():
        print(f"Python callback PDR vs built-in PDR, {k}: {v['python_pdr_us']:.2f} vs {v['builtin_pdr_us']:.2f} us/step (+{v['overhead_us']:.2f} us)")
    p = res["pd_loop"]
    print(f"PD loop: pure Python over mujoco {p['pure_python_mujoco_us']:.2f} us/step; cobot-track with a Python callback {p['cobot_track_python_callback_us']:.2f} ({p['speedup_callback']:.1f}x faster), built-in {p['cobot_track_builtin_us']:.2f} ({p['speedup_builtin']:.1f}x)")
    e = res["external_round_trip"]
    print(f"external C controller: round trip {e['round_trip_us']:.2f} us/step; bare pipe ping-pong {e['pipe_floor_us']:.2f} us ({e['ratio_to_floor']:.2f}x the floor)")
    g = res["env_step"]
    print(f"gymnasium env step {g['env_step_us']:.2f} us vs bare mj_step as imported {g['bare_mj_step_us']:.2f} us ({g['ratio']:.2f}x)")


if __name__ == "__main__":
    main()
