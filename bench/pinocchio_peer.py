#!/usr/bin/env python3
"""Cross-check of cobot-track's nominal dynamics against Pinocchio, and Pinocchio's timings.

For each URDF given, draws N random states (q, qd, v, a; seeded) and runs the binary once for
the whole set, `cobot-track model --urdf FILE --states STATES.json` (STATES.json a JSON array
of {"q", "qd", "v", "a"}; one JSON array on stdout, one object a state; --chunk splits the set
over several runs), then compares each state with Pinocchio on the same file:

    H             against crba(q), made symmetric (Pinocchio fills the upper triangle only)
    C             against computeCoriolisMatrix(q, qd)
    G             against computeGeneralizedGravity(q)
    bias          against rnea(q, qd, 0) = C(q, qd) qd + G
    model_torque  the binary's one-pass H(q) a + C(q, qd) v + G(q) + D qd, against
                  crba(q) a + computeCoriolisMatrix(q, qd) v + computeGeneralizedGravity(q)

v is drawn independently of qd, so the model torque's C(q, qd) v is checked with v != qd.
Pinocchio is also checked against itself: crba a + C qd + G against rnea(q, qd, a).

Each difference is relative to the largest absolute entry of Pinocchio's matrix or vector at
that state; the worst over the states is reported per quantity and model, then in a summary
table and a last line with the worst over all models. The exit status is 1 when any worst
relative difference exceeds --tol (default 1e-9), 2 on a setup error.

Conventions that matter:
  * Joints are matched by name (the JSON's "joints" against the Pinocchio model's joint
    names), never by position.
  * Continuous joints are stored by Pinocchio as a (cos q, sin q) pair (nq = 2, nv = 1):
    our angle q is converted to that pair; velocities map one to one.
  * Armature: URDF has no field for it, Pinocchio's URDF model has none (model.armature is
    zero, and is set to zero here to be sure) and neither has our URDF nominal model; the
    binary is run without --armature.
  * Damping: Pinocchio reads the URDF's <dynamics damping> into model.damping, but rnea does
    not use it; our bias and model torque have no damping either (it is the separate D term).
  * Gravity: Pinocchio's default, 9.81 m/s^2 along -z, as the nominal model's.
  * The states are written as JSON with Python's float repr, which round-trips exactly; the
    binary's echo of q, qd, v and a is checked to be the very same numbers.

--time times Pinocchio's rnea, crba and computeCoriolisMatrix from Python with timeit (best
of --repeat repeats, nanoseconds per call), beside two reference costs that are in every
figure: an empty Python function called with the same arguments, and a trivial Pinocchio
call (isNormalized(model, q), which converts the arguments and does almost no work). It
needs no binary and times nothing of ours.

scripts/pinocchio-check.sh makes the venv (.venv-pin), installs
bench/requirements-pinocchio.txt, builds the binary if missing and runs the check on the
four models below. By hand, from anywhere (paths are taken as given):

    python3 -m venv .venv-pin
    .venv-pin/bin/pip install -r bench/requirements-pinocchio.txt
    cargo build --release
    .venv-pin/bin/python bench/pinocchio_peer.py models/two_link.urdf \\
        tests/models/spatial4.urdf models/ur5e_class.urdf tests/models/arm7.urdf \\
        [--n 1000] [--seed 1] [--bin target/release/cobot-track] [--chunk 0] [--time]

The binary is --bin, else $COBOT_TRACK_BIN, else target/release/cobot-track of this
repository. --model-torque is accepted and ignored (the model torque is always checked).
"""

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
import timeit
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_BIN = os.path.join(REPO, "target", "release", "cobot-track")

QUANTITIES = ["H", "C", "G", "bias", "model_torque"]
SELF_CHECK = "pin: crba a + C qd + G vs rnea"


class SetupError(Exception):
    pass


# ---------------------------------------------------------------------------------------------
# The URDF's moving joints (type and limits), to draw states inside the joints' ranges.


def urdf_joints(path):
    """{name: (type, lower, upper)} of the URDF's revolute, continuous and prismatic joints."""
    root = ET.parse(path).getroot()
    out = {}
    for j in root.findall("joint"):
        kind = j.get("type")
        if kind not in ("revolute", "continuous", "prismatic"):
            continue
        lim = j.find("limit")
        lo = float(lim.get("lower", "-inf")) if lim is not None else -math.inf
        hi = float(lim.get("upper", "inf")) if lim is not None else math.inf
        if kind == "continuous":
            lo, hi = -math.inf, math.inf
        out[j.get("name")] = (kind, lo, hi)
    return out


def draw_states(joint_names, joints, n, rng, qd_max, qdd_max):
    """n states (q, qd, v, a) in our joint order: angles in [-pi, pi] intersected with the
    joint's range, prismatic positions in [-0.5, 0.5] m intersected with its range; qd and v
    (drawn independently) in [-qd_max, qd_max], a in [-qdd_max, qdd_max]."""
    lo = np.empty(len(joint_names))
    hi = np.empty(len(joint_names))
    for i, name in enumerate(joint_names):
        kind, a, b = joints[name]
        span = 0.5 if kind == "prismatic" else math.pi
        lo[i], hi[i] = max(a, -span), min(b, span)
    nj = len(joint_names)
    states = []
    for _ in range(n):
        q = rng.uniform(lo, hi)
        qd = rng.uniform(-qd_max, qd_max, nj)
        v = rng.uniform(-qd_max, qd_max, nj)
        a = rng.uniform(-qdd_max, qdd_max, nj)
        states.append((q, qd, v, a))
    return states


# ---------------------------------------------------------------------------------------------
# Our side: the cobot-track binary, one run for a whole set of states.


def csv(v):
    # repr of a Python float round-trips exactly, so the binary sees the very same numbers.
    return ",".join(repr(float(x)) for x in v)


def floats(v):
    return [float(x) for x in v]


def run_states(binary, urdf, states):
    """`cobot-track model --urdf URDF --states FILE` on [(q, qd, v, a), ...]: the list of the
    JSON objects it prints, one a state, with the echo of the state checked."""
    payload = [
        {"q": floats(q), "qd": floats(qd), "v": floats(v), "a": floats(a)}
        for q, qd, v, a in states
    ]
    with tempfile.TemporaryDirectory(prefix="pinocchio-peer-") as tmp:
        path = os.path.join(tmp, "states.json")
        with open(path, "w") as f:
            json.dump(payload, f)  # json writes floats with repr: exact round trip
        cmd = [binary, "model", "--urdf", urdf, "--states", path]
        p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise SetupError(f"{' '.join(cmd[:4])} --states ... failed ({p.returncode}): "
                         f"{p.stderr.strip()}")
    try:
        out = json.loads(p.stdout)
    except json.JSONDecodeError as e:
        raise SetupError(f"the binary's output is not JSON ({e}): {p.stdout[:200]!r}")
    if not isinstance(out, list) or len(out) != len(payload):
        raise SetupError(f"the binary printed {len(out) if isinstance(out, list) else 'no'} "
                         f"states for {len(payload)} given")
    for k, (d, s) in enumerate(zip(out, payload)):
        missing = [key for key in ("joints", "H", "C", "G", "bias", "model_torque")
                   if key not in d]
        if missing:
            raise SetupError(f"state {k}: the binary printed no {', '.join(missing)}")
        if any(d.get(key) != s[key] for key in ("q", "qd", "v", "a")):
            raise SetupError(f"state {k}: the binary echoed a different state than it was given")
    return out


def ours_dynamics(binary, urdf, states, chunk):
    """H, C, G, bias and model torque of our nominal model at each state, in our joint order;
    one run of the binary per `chunk` states (all in one run when chunk <= 0)."""
    size = chunk if chunk > 0 else max(len(states), 1)
    out = []
    for i in range(0, len(states), size):
        for d in run_states(binary, urdf, states[i:i + size]):
            out.append({
                "joints": d["joints"],
                "H": np.array(d["H"], dtype=float),
                "C": np.array(d["C"], dtype=float),
                "G": np.array(d["G"], dtype=float),
                "bias": np.array(d["bias"], dtype=float),
                "model_torque": np.array(d["model_torque"], dtype=float),
            })
    return out


def our_joint_names(binary, urdf, n_hint):
    z = np.zeros(n_hint)
    return run_states(binary, urdf, [(z, z, z, z)])[0]["joints"]


# ---------------------------------------------------------------------------------------------
# Pinocchio's side.


class PinSide:
    """Pinocchio's model of a URDF, with the map from our joint order to its q and v."""

    def __init__(self, urdf, joint_names):
        self.model = pin.buildModelFromUrdf(urdf)
        self.data = self.model.createData()
        m = self.model
        # Nominal model: no armature (Pinocchio's URDF reader sets none; make sure).
        m.armature[:] = 0.0
        g = np.array(m.gravity.linear)
        if not np.allclose(g, [0.0, 0.0, -9.81], rtol=0, atol=1e-15):
            raise SetupError(f"Pinocchio's gravity is {g}, expected (0, 0, -9.81)")
        pin_names = [m.names[j] for j in range(1, m.njoints)]
        if sorted(pin_names) != sorted(joint_names):
            raise SetupError(
                f"joint names differ: cobot-track {joint_names}, Pinocchio {pin_names}"
            )
        if m.nv != len(joint_names):
            raise SetupError(f"Pinocchio nv = {m.nv}, cobot-track has {len(joint_names)} joints")
        self.iq, self.nq, self.iv = [], [], []
        for name in joint_names:
            jm = m.joints[m.getJointId(name)]
            if jm.nv != 1 or jm.nq not in (1, 2):
                raise SetupError(f"joint '{name}': nq = {jm.nq}, nv = {jm.nv} not handled")
            self.iq.append(jm.idx_q)
            self.nq.append(jm.nq)
            self.iv.append(jm.idx_v)
        self.iv = np.array(self.iv)
        self.kinds = sorted({m.joints[j].shortname() for j in range(1, m.njoints)})

    def q(self, q_ours):
        """Our joint coordinates -> Pinocchio's configuration vector (cos, sin for nq = 2)."""
        qp = pin.neutral(self.model)
        for x, i, n in zip(q_ours, self.iq, self.nq):
            if n == 1:
                qp[i] = x
            else:
                qp[i], qp[i + 1] = math.cos(x), math.sin(x)
        return qp

    def v(self, v_ours):
        vp = np.zeros(self.model.nv)
        vp[self.iv] = v_ours
        return vp

    def mat(self, a):
        """A Pinocchio nv x nv matrix in our joint order."""
        return a[np.ix_(self.iv, self.iv)]

    def vec(self, a):
        return a[self.iv]

    def dynamics(self, q, qd, v, a):
        m, d = self.model, self.data
        qp, qdp, vp, ap = self.q(q), self.v(qd), self.v(v), self.v(a)
        M = pin.crba(m, d, qp).copy()
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(m, d, qp, qdp).copy()
        G = pin.computeGeneralizedGravity(m, d, qp).copy()
        bias = pin.rnea(m, d, qp, qdp, np.zeros(m.nv)).copy()
        out = {"H": self.mat(M), "C": self.mat(C), "G": self.vec(G), "bias": self.vec(bias)}
        # The controllers' model torque includes the URDF's viscous damping D qd (Pinocchio
        # reads it into model.damping).
        out["model_torque"] = self.vec(M @ ap + C @ vp + G + np.asarray(m.damping) * qdp)
        # Pinocchio against itself: crba a + C(q, qd) qd + G must equal rnea(q, qd, a).
        out["self"] = self.vec(M @ ap + C @ qdp + G)
        out["self_rnea"] = self.vec(pin.rnea(m, d, qp, qdp, ap).copy())
        return out


# ---------------------------------------------------------------------------------------------
# The comparison.


def rel_diff(ours, ref):
    scale = float(np.max(np.abs(ref))) if ref.size else 0.0
    err = float(np.max(np.abs(ours - ref))) if ref.size else 0.0
    return (err / scale if scale > 0 else err), scale


class Worst:
    def __init__(self):
        self.rel, self.abs, self.scale, self.state = 0.0, 0.0, 0.0, None

    def add(self, ours, ref, k):
        rel, scale = rel_diff(ours, ref)
        if self.state is None or rel > self.rel:
            self.rel, self.scale, self.state = rel, scale, k
            self.abs = rel * scale if scale > 0 else rel


def check_model(args, urdf):
    """Checks one URDF; returns ({quantity: Worst}, [failed quantities])."""
    joints = urdf_joints(urdf)
    names = our_joint_names(args.bin, urdf, len(joints))
    side = PinSide(urdf, names)
    rng = np.random.default_rng(args.seed)
    states = draw_states(names, joints, args.n, rng, args.qd_max, args.qdd_max)

    t0 = time.perf_counter()
    ours = ours_dynamics(args.bin, urdf, states, args.chunk)
    t_ours = time.perf_counter() - t0
    runs = 0 if not states else -(-len(states) // (args.chunk if args.chunk > 0 else len(states)))

    worst = {k: Worst() for k in QUANTITIES + [SELF_CHECK]}
    t0 = time.perf_counter()
    for k, ((q, qd, v, a), o) in enumerate(zip(states, ours)):
        if o["joints"] != names:
            raise SetupError("the binary's joint order changed between states")
        p = side.dynamics(q, qd, v, a)
        for name in QUANTITIES:
            worst[name].add(o[name], p[name], k)
        worst[SELF_CHECK].add(p["self"], p["self_rnea"], k)
    t_pin = time.perf_counter() - t0

    print(f"{urdf}: {len(names)} joints ({', '.join(names)})")
    print(f"  Pinocchio nq = {side.model.nq}, nv = {side.model.nv}; joint models: "
          f"{', '.join(side.kinds)}")
    print(f"  {args.n} states (seed {args.seed}); binary {t_ours:.2f} s in {runs} "
          f"run{'s' if runs != 1 else ''}, Pinocchio {t_pin:.3f} s")
    print(f"  {'quantity':<32} {'worst rel diff':>14} {'abs':>10} {'max|pin|':>10} {'state':>6}")
    failed = []
    for name, w in worst.items():
        flag = ""
        if w.rel > args.tol:
            flag = "  FAIL"
            failed.append(name)
        state = "-" if w.state is None else w.state
        print(f"  {name:<32} {w.rel:>14.3e} {w.abs:>10.2e} {w.scale:>10.3g} {state:>6}{flag}")
    if failed:
        k = worst[failed[0]].state
        if k is not None:
            q, qd, v, a = states[k]
            print(f"  worst state of {failed[0]}: --q {csv(q)} --qd {csv(qd)} "
                  f"--v {csv(v)} --a {csv(a)}")
    print()
    return worst, failed


def summary(args, results, failed):
    """The table of worst relative differences per model and quantity, and the last line."""
    width = max([len("model")] + [len(u) for u, _ in results])
    print(f"worst relative difference against Pinocchio ({args.n} states a model, "
          f"tolerance {args.tol:g}):")
    print(f"  {'model':<{width}} " + " ".join(f"{q:>12}" for q in QUANTITIES))
    for urdf, worst in results:
        print(f"  {urdf:<{width}} " + " ".join(f"{worst[q].rel:>12.1e}" for q in QUANTITIES))
    overall = {q: max(w[q].rel for _, w in results) for q in QUANTITIES}
    verdict = "passed" if not failed else "FAILED (" + "; ".join(failed) + ")"
    print(f"pinocchio cross-check: {len(results)} model{'s' if len(results) != 1 else ''} x "
          f"{args.n} states, worst relative difference "
          + ", ".join(f"{q} {overall[q]:.1e}" for q in QUANTITIES) + f": {verdict}")


# ---------------------------------------------------------------------------------------------
# Timings.


def best_ns(stmt, env, repeat):
    t = timeit.Timer(stmt, globals=env)
    number, _ = t.autorange()  # calls per repeat so that one repeat takes >= 0.2 s
    return min(t.repeat(repeat=repeat, number=number)) / number * 1e9


def noop(*_args):
    pass


def time_model(args, urdf):
    joints = urdf_joints(urdf)
    names = list(joints)  # the URDF's order; no binary needed here
    side = PinSide(urdf, names)
    rng = np.random.default_rng(args.seed)
    q, qd, _, qdd = draw_states(names, joints, 1, rng, args.qd_max, args.qdd_max)[0]
    env = {
        "pin": pin, "noop": noop, "model": side.model, "data": side.data,
        "q": side.q(q), "v": side.v(qd), "a": side.v(qdd),
    }
    rows = [
        ("rnea(q, v, a)", "pin.rnea(model, data, q, v, a)"),
        ("crba(q)", "pin.crba(model, data, q)"),
        ("computeCoriolisMatrix(q, v)", "pin.computeCoriolisMatrix(model, data, q, v)"),
        ("computeGeneralizedGravity(q)", "pin.computeGeneralizedGravity(model, data, q)"),
        ("overhead: isNormalized(q)", "pin.isNormalized(model, q)"),
        ("overhead: empty Python function", "noop(model, data, q, v, a)"),
    ]
    print(f"{urdf}: nq = {side.model.nq}, nv = {side.model.nv}; ns a call from Python, "
          f"best of {args.repeat}")
    for label, stmt in rows:
        print(f"  {label:<34} {best_ns(stmt, env, args.repeat):>10.0f} ns")
    print()


# ---------------------------------------------------------------------------------------------


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("urdf", nargs="+", help="URDF files to check")
    ap.add_argument("--bin", default=os.environ.get("COBOT_TRACK_BIN", DEFAULT_BIN),
                    help="cobot-track binary (default: $COBOT_TRACK_BIN, else "
                         "target/release/cobot-track)")
    ap.add_argument("--n", type=int, default=1000, help="random states per model (default 1000)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--tol", type=float, default=1e-9,
                    help="largest worst relative difference accepted (default 1e-9)")
    ap.add_argument("--qd-max", type=float, default=2.0,
                    help="|qd| and |v| bound of the draws [rad/s]")
    ap.add_argument("--qdd-max", type=float, default=5.0, help="|a| bound of the draws")
    ap.add_argument("--chunk", type=int, default=0,
                    help="states per run of the binary (default 0: all of a model in one run)")
    ap.add_argument("--model-torque", action="store_true",
                    help="ignored, kept for compatibility: the model torque is always checked")
    ap.add_argument("--time", action="store_true",
                    help="time Pinocchio's rnea, crba and computeCoriolisMatrix instead")
    ap.add_argument("--repeat", type=int, default=7, help="timing repeats (default 7)")
    args = ap.parse_args()
    if args.n < 1:
        ap.error("--n must be at least 1")

    print(f"Pinocchio {pin.__version__}, numpy {np.__version__}, Python "
          f"{sys.version.split()[0]}")
    try:
        if args.time:
            for urdf in args.urdf:
                time_model(args, urdf)
            return 0
        if not (os.path.isfile(args.bin) and os.access(args.bin, os.X_OK)):
            raise SetupError(f"no cobot-track binary at {args.bin} (--bin or $COBOT_TRACK_BIN)")
        print(f"binary: {args.bin}; tolerance {args.tol:g} (relative to max|Pinocchio|)\n")
        t0 = time.perf_counter()
        results, failed = [], []
        for urdf in args.urdf:
            worst, bad = check_model(args, urdf)
            results.append((urdf, worst))
            failed += [f"{urdf}: {q}" for q in bad]
        print(f"total {time.perf_counter() - t0:.1f} s\n")
    except SetupError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    summary(args, results, failed)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
