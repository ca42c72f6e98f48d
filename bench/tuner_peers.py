#!/usr/bin/env python3
"""The PyPI tuners on the benchmark of `cobot-track study tuners` (docs/tuners.md).

Each peer learns the same gains on the same cost as the tool's own schemes: the cost of one
learning episode comes from the Python package (`cobot_track.load(path).tuning_problem()`),
which runs exactly what `cobot-track learn` runs for those gains. The peers:

  py-cmaes          cmaes.CMA (CyberAgent's `cmaes`), the default population, sigma0 0.25
  py-optuna-tpe     optuna's TPESampler
  py-optuna-cmaes   optuna's CmaEsSampler, sigma0 0.25
  py-skopt-gp       scikit-optimize's gp_minimize (Matern GP, expected improvement)

All of them search the same space as the tool's CMA-ES and Bayesian optimisation: the unit
cube of the log box, k_i = lower_i (upper_i / lower_i)^u_i, starting from the start gains,
which are scored first (episode 1), so the first cost is theirs for every scheme. A
diverged episode (a NaN cost or an exception) scores 10 times the first episode's cost, as
in the tool. Seeds 1..10, a budget of 300 episodes (`--quick`: seed 1, 20 episodes); the
committed `py-skopt-gp` rows ran with `--budget 30` (docs/tuners.md says why).

The output is a list of rows in the format of tuners.json (no held-out costs); merge them
with the tool's rows and render the table and figure:

    python3 -m venv bench/.venv-tuners
    bench/.venv-tuners/bin/pip install -r bench/requirements-tuners.txt <the cobot_track package>
    bench/.venv-tuners/bin/python bench/tuner_peers.py --out bench/results/tuners_peers.json
    cobot-track study tuners --from bench/results/tuners.json bench/results/tuners_peers.json \
        --out out/tuners-all

`--selftest` runs every peer on a pure-Python problem with the same contract (a quadratic
in log-gain space) instead of the package, to check this script without it.
"""

import argparse
import json
import math
import os
import sys
import time
import tomllib
import warnings
from pathlib import Path

# One BLAS/OpenMP thread per process: scikit-optimize's GP otherwise spreads each small
# linear-algebra call over every core, and on a shared 2-core machine a call to
# gp_minimize took 2 to 4 s instead of about 0.4 s. Set before numpy is first imported.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np

warnings.filterwarnings("ignore", category=FutureWarning)

ROOT = Path(__file__).resolve().parent.parent
ARMS = [
    ("paper-2link", "paper_learn.toml"),
    ("ur5e-class", "cobot_learn.toml"),
    ("arm7", "arm7_learn.toml"),
]
PEERS = ["py-cmaes", "py-optuna-tpe", "py-optuna-cmaes", "py-skopt-gp"]
SIGMA0 = 0.25
PENALTY = 10.0


def learning_box(problem, scenario=None):
    """The box the tool's schemes search: the problem's (`[learning.es] min, max`), else the
    scenario's `[learning] min, max`, else the default k0 / 10 to 10 k0.

    The package's `tuning_problem()` reports only `[learning.es]`'s box (empty lists when the
    scenario gives it in `[learning]`, as arm7_learn.toml does), hence the fallbacks."""
    x0 = np.asarray(problem.x0, dtype=float)
    lo = np.asarray(problem.lower, dtype=float)
    hi = np.asarray(problem.upper, dtype=float)
    if len(lo) == 0 and len(hi) == 0 and scenario is not None:
        learning = tomllib.loads(Path(scenario).read_text()).get("learning", {})
        lo = np.asarray(learning.get("min", []), dtype=float)
        hi = np.asarray(learning.get("max", []), dtype=float)
    if len(lo) == 0 and len(hi) == 0:
        lo, hi = x0 / 10.0, x0 * 10.0
    if lo.shape != x0.shape or hi.shape != x0.shape:
        raise ValueError(f"the box has {len(lo)} and {len(hi)} bounds for {len(x0)} gains")
    if not (np.all(np.isfinite(lo)) and np.all(lo > 0) and np.all(lo < hi)):
        raise ValueError("the box needs 0 < min < max, finite, for every gain")
    return lo, hi


class Episodes:
    """Scores points of the unit cube on a problem; keeps the best cost so far per episode."""

    def __init__(self, problem, budget, scenario=None):
        self.p = problem
        lo, hi = learning_box(problem, scenario)
        self.lo = np.log(lo)
        self.hi = np.log(hi)
        self.budget = budget
        self.costs = []
        self.best = []
        self.first = None
        self.seconds = 0.0  # in the episodes
        self.wall = 0.0  # the whole run, the tuner's own work included

    def u0(self):
        x0 = np.log(np.asarray(self.p.x0, dtype=float))
        return np.clip((x0 - self.lo) / (self.hi - self.lo), 0.0, 1.0)

    def gains(self, u):
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        return np.exp(self.lo + u * (self.hi - self.lo))

    def full(self):
        return len(self.costs) >= self.budget

    def __call__(self, u):
        """The cost of the gains at u (the penalty when the episode diverged)."""
        t0 = time.perf_counter()
        try:
            c = float(self.p.cost(self.gains(u)))
        except Exception:  # a diverged episode
            c = math.nan
        self.seconds += time.perf_counter() - t0
        ok = math.isfinite(c) and c >= 0.0
        if self.first is None:
            if not ok:
                raise RuntimeError("the start gains diverge: nothing to scale a penalty by")
            self.first = c
        scored = c if ok else PENALTY * self.first
        self.costs.append(scored)
        prev = self.best[-1] if self.best else math.inf
        self.best.append(min(prev, c) if ok else prev)
        return scored


def run_py_cmaes(ep, seed):
    from cmaes import CMA

    u0 = ep.u0()
    ep(u0)
    n = len(u0)
    opt = CMA(mean=u0, sigma=SIGMA0, bounds=np.array([[0.0, 1.0]] * n), seed=seed)
    while not ep.full():
        told = []
        for _ in range(opt.population_size):
            if ep.full():
                return
            x = opt.ask()
            told.append((x, ep(x)))
        opt.tell(told)


def run_optuna(ep, seed, kind):
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    u0 = ep.u0()
    n = len(u0)
    start = {f"u{i}": float(u0[i]) for i in range(n)}
    if kind == "tpe":
        sampler = optuna.samplers.TPESampler(seed=seed)
    else:
        sampler = optuna.samplers.CmaEsSampler(x0=start, sigma0=SIGMA0, seed=seed)
    study = optuna.create_study(sampler=sampler)
    study.enqueue_trial(start)

    def objective(trial):
        u = [trial.suggest_float(f"u{i}", 0.0, 1.0) for i in range(n)]
        return ep(u)

    study.optimize(objective, n_trials=ep.budget)


def run_skopt(ep, seed):
    from skopt import gp_minimize

    u0 = ep.u0()
    n = len(u0)
    if ep.budget < n + 1:
        raise ValueError(
            f"py-skopt-gp needs a budget of at least {n + 1} for {n} gains "
            f"(the start gains and {n} random points), not {ep.budget}"
        )
    gp_minimize(
        lambda u: ep(u),
        dimensions=[(0.0, 1.0)] * n,
        x0=[list(map(float, u0))],
        n_calls=ep.budget,
        n_initial_points=n,
        random_state=seed,
    )


RUNNERS = {
    "py-cmaes": run_py_cmaes,
    "py-optuna-tpe": lambda ep, s: run_optuna(ep, s, "tpe"),
    "py-optuna-cmaes": lambda ep, s: run_optuna(ep, s, "cmaes"),
    "py-skopt-gp": run_skopt,
}


def sig6(x):
    return float(f"{x:.6g}") if math.isfinite(x) else x


def episodes_to(best, start, frac):
    for i, b in enumerate(best):
        if b <= frac * start:
            return i + 1
    return None


def median_opt(values):
    """The median, None counting as larger than any (None when the middle is None)."""
    v = sorted(math.inf if x is None else float(x) for x in values)
    m = len(v) // 2
    x = v[m] if len(v) % 2 else 0.5 * (v[m - 1] + v[m])
    return x if math.isfinite(x) else None


def row(arm, peer, start, runs, budget):
    """A tuners.json row from the seeds' runs (the same medians as `study tuners`)."""
    finals = [r.best[-1] for r in runs]
    curves = np.array([np.array(r.best[:budget]) / start for r in runs])
    q = lambda p: [sig6(v) for v in np.quantile(curves, p, axis=0)]
    return {
        "arm": arm,
        "scheme": peer,
        "seeds": len(runs),
        "episodes_to_20pct": median_opt([episodes_to(r.best, start, 0.2) for r in runs]),
        "episodes_to_5pct": median_opt([episodes_to(r.best, start, 0.05) for r in runs]),
        "final_cost": median_opt(finals),
        "final_cost_rel": sig6(median_opt(finals) / start),
        "start_cost": start,
        "gains": len(runs[0].u0()),
        "budget": budget,
        "ms_per_episode": sig6(float(np.median([1e3 * r.wall / len(r.costs) for r in runs]))),
        "ms_per_episode_cost_only": sig6(
            float(np.median([1e3 * r.seconds / len(r.costs) for r in runs]))
        ),
        "curve": {"median": q(0.5), "q1": q(0.25), "q3": q(0.75)},
    }


def run_arm(arm, make_problem, peers, seeds, budget, log=print, on_row=None, scenario=None):
    """Rows of every peer on one arm; `make_problem()` returns a fresh problem.

    `on_row(row)` is called as each peer's row is done (to write results as they come)."""
    probe = make_problem()
    start = float(probe.cost(np.asarray(probe.x0, dtype=float)))
    rows = []
    for peer in peers:
        runs = []
        for seed in seeds:
            ep = Episodes(make_problem(), budget, scenario)
            t0 = time.perf_counter()
            RUNNERS[peer](ep, seed)
            ep.wall = time.perf_counter() - t0
            if len(ep.best) < budget:
                raise RuntimeError(f"{peer} stopped after {len(ep.best)} of {budget} episodes")
            ep.best = ep.best[:budget]
            runs.append(ep)
            log(f"{arm} {peer} seed {seed}: best {100 * ep.best[-1] / start:.2f} % of the start cost")
        rows.append(row(arm, peer, start, runs, budget))
        if on_row:
            on_row(rows[-1])
    return rows


class LogQuadratic:
    """A problem with the package's contract: 1 + sum (ln k_i - ln k*_i)^2 over a box."""

    def __init__(self, n=4):
        self.names = [f"{k}{j}" for j in range(1, n // 2 + 1) for k in ("kp", "kd")]
        self.x0 = np.ones(n)
        self.lower = np.full(n, 0.01)
        self.upper = np.full(n, 100.0)
        self.target = np.exp(np.linspace(-2.0, 3.0, n))

    def cost(self, x):
        x = np.asarray(x, dtype=float)
        if np.any(x > 90.0):
            return math.nan  # "diverges" near the upper corner
        return 1.0 + float(np.sum((np.log(x) - np.log(self.target)) ** 2))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", default=str(ROOT / "scenarios"))
    ap.add_argument("--out", default=str(ROOT / "bench/results/tuners_peers.json"))
    ap.add_argument("--quick", action="store_true", help="1 seed, 20 episodes")
    ap.add_argument("--seeds", type=int)
    ap.add_argument("--budget", type=int)
    ap.add_argument("--peers", default=",".join(PEERS))
    ap.add_argument("--arms", default=",".join(a for a, _ in ARMS))
    ap.add_argument("--selftest", action="store_true", help="a pure-Python problem, no package")
    a = ap.parse_args()
    nseeds = a.seeds if a.seeds is not None else (1 if a.quick else 10)
    budget = a.budget if a.budget is not None else (20 if a.quick else 300)
    if nseeds < 1 or budget < 1:
        sys.exit("--seeds and --budget must be at least 1")
    seeds = list(range(1, 1 + nseeds))
    peers = [p for p in a.peers.split(",") if p]
    bad = [p for p in peers if p not in RUNNERS]
    if bad or not peers:
        sys.exit(f"--peers: unknown {bad}; must be among {PEERS}")
    arms = [x for x in a.arms.split(",") if x]
    known = dict(ARMS)
    bad = [x for x in arms if x not in known]
    if bad or not arms:
        sys.exit(f"--arms: unknown {bad}; must be among {list(known)}")
    paths = {x: Path(a.scenarios) / known[x] for x in arms}
    missing = [str(p) for p in paths.values() if not p.is_file()]
    if missing and not a.selftest:
        sys.exit(f"--scenarios: no such scenario file: {', '.join(missing)}")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rows = []

    def write(new_row):
        """Rewrites --out with every row so far, so a stopped run leaves the finished rows."""
        rows.append(new_row)
        tmp = out.with_name(out.name + ".part")
        tmp.write_text(json.dumps(rows, indent=2) + "\n")
        tmp.replace(out)

    try:
        if a.selftest:
            run_arm("selftest", lambda: LogQuadratic(4), peers, seeds, budget, on_row=write)
        else:
            import cobot_track as ct

            for arm, path in paths.items():
                make = lambda path=path: ct.load(str(path)).tuning_problem(controller=None)
                run_arm(arm, make, peers, seeds, budget, on_row=write, scenario=path)
    except (ValueError, RuntimeError, OSError) as e:
        done = f" ({len(rows)} finished rows are in {out})" if rows else ""
        sys.exit(f"tuner_peers: {e}{done}")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
