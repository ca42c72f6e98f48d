#!/usr/bin/env python3
"""Instructions per call of Pinocchio's rnea from Python, for scripts/bench-instructions.sh.

Run under callgrind twice with the same N: `rnea` (N calls of pinocchio.rnea on the 7-DOF
test arm at seeded random states) and `noop` (the same loop calling a Python function of
the same five arguments that does nothing), and a third time with `trivial` (the loop
calling pinocchio.neutral(model), a binding call that does almost no work). The difference
of the totals divided by N is rnea's cost per call less the loop's (noop), or less a trivial
binding call as well (trivial); start-up and imports cancel out.

    valgrind --tool=callgrind .venv-pin/bin/python bench/pinocchio_instructions.py rnea 20000
"""
import os
import sys

import numpy as np
import pinocchio as pin

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
URDF = os.path.join(REPO, "tests", "models", "arm7.urdf")


def noop(model, data, q, v, a):
    return None


def trivial(model, data, q, v, a):
    return pin.neutral(model)


def main():
    mode, n = sys.argv[1], int(sys.argv[2])
    model = pin.buildModelFromUrdf(URDF)
    data = model.createData()
    rng = np.random.default_rng(1)
    states = [tuple(rng.uniform(-1.5, 1.5, model.nv) for _ in range(3)) for _ in range(64)]
    f = {"rnea": pin.rnea, "noop": noop, "trivial": trivial}[mode]
    for k in range(n):
        q, v, a = states[k % 64]
        f(model, data, q, v, a)


if __name__ == "__main__":
    main()
