#!/usr/bin/env python3
"""An external controller that runs the Python twin of a scenario's built-in controller
(examples/python/laws.py: PD, PD+g, PDR, computed torque) on the scenario's nominal model,
over cobot-track's external protocol version 1 (docs/protocol.md). It shows a controller
process that needs the model: it loads it with the cobot_track package.

    [[controllers]]
    name = "PDR_EXT"
    type = "external"
    command = ["python3", "twin.py", "scenario.toml", "PDR"]   # scenario file, controller

Paths are relative to the scenario's folder (the process's working directory).
"""
import json
import os
import struct
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
import cobot_track as ct  # noqa: E402
from laws import from_settings  # noqa: E402


def main():
    inp, out = sys.stdin.buffer, sys.stdout.buffer
    hello = json.loads(inp.readline())
    try:
        sc = ct.load(sys.argv[1])
        law = from_settings(sc, sys.argv[2])
        if hello["n"] != sc.n:
            raise ValueError(f"the tool runs {hello['n']} joints, the scenario has {sc.n}")
    except Exception as e:  # refuse with the reason, as the protocol allows
        out.write((json.dumps({"ok": False, "error": str(e)}) + "\n").encode())
        out.flush()
        return 2
    out.write(b'{"ok": true}\n')
    out.flush()
    n = sc.n
    size = 8 * (1 + 5 * n)
    while True:
        data = inp.read(size)
        if not data:
            return 0
        x = np.frombuffer(data, dtype="<f8")
        q, qd, q_ref, qd_ref, qdd_ref = (x[1 + k * n:1 + (k + 1) * n].copy() for k in range(5))
        tau = np.asarray(law.torque(x[0], q, qd, q_ref, qd_ref, qdd_ref), dtype="<f8")
        out.write(tau.tobytes())
        out.flush()


if __name__ == "__main__":
    sys.exit(main())
