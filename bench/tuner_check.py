#!/usr/bin/env python3
"""The tool's CMA-ES and Bayesian optimisation checked against PyPI's on sphere and Rosenbrock.

CMA-ES (`cobot-track study functions --scheme cmaes`) against CyberAgent's `cmaes` package,
in 4 and 14 dimensions, with the same start (every coordinate 3), sigma0 (2), box
[-5, 5]^n and population (the default 4 + floor(3 ln n), which both use): the median over
10 seeds of the evaluations until the best value reaches 1e-8 must be within 25 % of the
peer's. A seed that never reaches it within the budget counts as infinitely many.

Bayesian optimisation (`--scheme bo`) against scikit-optimize's `gp_minimize` and optuna's
TPE on the same functions, box and dimensions, 50 evaluations (10 of them random), 5 seeds:
the median best value is reported beside the peers'; the check is that it is no worse than
the better peer's by more than a factor of 3 (a sanity check of the GP and the acquisition,
not a race).

The script builds its own venv in bench/.venv-tuners (git-ignored) from
bench/requirements-tuners.txt when it is missing, and runs itself inside it:

    cargo build --release
    python3 bench/tuner_check.py [--binary target/release/cobot-track] [--quick]

It exits 1 when a check fails. `--quick`: 4 dimensions only, 3 seeds.
"""

import argparse
import json
import math
import os
import subprocess
import sys
from pathlib import Path

# One BLAS/OpenMP thread per process: scikit-optimize's GP otherwise spreads each small
# linear-algebra call over every core, and on a shared 2-core machine a call to
# gp_minimize took 2 to 4 s instead of about 0.4 s. Set before numpy is first imported.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

ROOT = Path(__file__).resolve().parent.parent
VENV = ROOT / "bench" / ".venv-tuners"
X0, SIGMA0, LO, HI, TARGET = 3.0, 2.0, -5.0, 5.0, 1e-8


def ensure_venv():
    py = VENV / "bin" / "python"
    if Path(sys.prefix).resolve() == VENV.resolve():
        return
    if not py.exists():
        subprocess.check_call([sys.executable, "-m", "venv", str(VENV)])
        subprocess.check_call(
            [str(VENV / "bin" / "pip"), "install", "-q", "-r",
             str(ROOT / "bench" / "requirements-tuners.txt")]
        )
    os.execv(str(py), [str(py), *sys.argv])


def sphere(x):
    return float(sum(v * v for v in x))


def rosenbrock(x):
    return float(sum(100.0 * (x[i + 1] - x[i] ** 2) ** 2 + (1 - x[i]) ** 2 for i in range(len(x) - 1)))


FUNCTIONS = {"sphere": sphere, "rosenbrock": rosenbrock}


def median(v):
    v = sorted(v)
    m = len(v) // 2
    return v[m] if len(v) % 2 else 0.5 * (v[m - 1] + v[m])


def peer_cmaes(f, n, seeds, budget):
    import numpy as np
    from cmaes import CMA

    evals = []
    for seed in seeds:
        opt = CMA(mean=np.full(n, X0), sigma=SIGMA0, bounds=np.array([[LO, HI]] * n), seed=seed)
        k, best, hit = 0, math.inf, None
        while hit is None and k < budget:
            told = []
            for _ in range(opt.population_size):
                x = opt.ask()
                v = f(x)
                k += 1
                best = min(best, v)
                if hit is None and best <= TARGET:
                    hit = k
                told.append((x, v))
            opt.tell(told)
        evals.append(hit if hit is not None else math.inf)
    return median(evals), opt.population_size


def peer_bo(f, n, seeds, budget, kind):
    import numpy as np

    bests = []
    for seed in seeds:
        if kind == "skopt":
            from skopt import gp_minimize

            r = gp_minimize(lambda x: f(x), [(LO, HI)] * n, n_calls=budget,
                            n_initial_points=10, random_state=seed)
            bests.append(float(r.fun))
        else:
            import optuna

            optuna.logging.set_verbosity(optuna.logging.WARNING)
            s = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=seed))
            s.optimize(lambda t: f(np.array([t.suggest_float(f"x{i}", LO, HI) for i in range(n)])),
                       n_trials=budget)
            bests.append(float(s.best_value))
    return median(bests)


def ours(binary, scheme, fname, n, seeds, budget, initial=10):
    cmd = [binary, "study", "functions", "--scheme", scheme, "--function", fname,
           "--dim", str(n), "--seeds", str(len(seeds)), "--budget", str(budget),
           "--target", str(TARGET), "--x0", str(X0), "--sigma0", str(SIGMA0),
           "--lower", str(LO), "--upper", str(HI), "--initial", str(initial)]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def main():
    sys.stdout.reconfigure(line_buffering=True)
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--binary", default=str(ROOT / "target" / "release" / "cobot-track"))
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", choices=["cmaes", "bo"], help="run one of the two checks")
    a = ap.parse_args()
    ensure_venv()
    dims = [4] if a.quick else [4, 14]
    cma_seeds = list(range(1, 4 if a.quick else 11))
    bo_seeds = list(range(1, 4 if a.quick else 6))
    failed = []
    print("CMA-ES: median evaluations to f <= 1e-8 (x0 = 3, sigma0 = 2, box [-5, 5])")
    for fname, f in FUNCTIONS.items():
        for n in dims if a.only != "bo" else []:
            budget = 20000 if n == 4 else 200000
            peer, lam = peer_cmaes(f, n, cma_seeds, budget)
            me = ours(a.binary, "cmaes", fname, n, cma_seeds, budget)
            mine = me["median_evals_to_target"] or math.inf
            rel = (mine - peer) / peer if math.isfinite(peer) else math.nan
            ok = math.isfinite(rel) and abs(rel) <= 0.25
            print(f"  {fname:10s} n={n:2d} lambda={lam:2d}: ours {mine:8.0f}  cmaes {peer:8.0f}  "
                  f"({100 * rel:+.1f} %) {'ok' if ok else 'FAIL'}")
            if not ok:
                failed.append(f"cmaes {fname} {n}")
    print("Bayesian optimisation: median best value after 50 evaluations (10 random)")
    for fname, f in FUNCTIONS.items():
        for n in dims if a.only != "cmaes" else []:
            sk = peer_bo(f, n, bo_seeds, 50, "skopt")
            tpe = peer_bo(f, n, bo_seeds, 50, "tpe")
            me = ours(a.binary, "bo", fname, n, bo_seeds, 50)["median_best"]
            ok = me <= 3.0 * min(sk, tpe)
            print(f"  {fname:10s} n={n:2d}: ours {me:10.4g}  gp_minimize {sk:10.4g}  "
                  f"optuna-tpe {tpe:10.4g} {'ok' if ok else 'FAIL'}")
            if not ok:
                failed.append(f"bo {fname} {n}")
    if failed:
        print("failed: " + ", ".join(failed))
        sys.exit(1)
    print("all checks passed")


if __name__ == "__main__":
    main()
