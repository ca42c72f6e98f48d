#!/usr/bin/env python3
"""An external controller in Python (standard library only): traditional PD,
tau = -Kp e - Kd e_dot, with e = q - q_ref and e_dot = qd - qd_ref, over cobot-track's
external protocol version 1 (docs/protocol.md).

Use it from a scenario:

    [[controllers]]
    name = "PD_PY"
    type = "external"
    command = ["python3", "pd.py", "10,10", "5,5"]    # kp list, kd list

It reads the handshake line, answers {"ok": true}, then answers every frame of 1 + 5 N
little-endian f64 (t, q, qd, q_ref, qd_ref, qdd_ref) with N f64 (tau), until its stdin
closes.
"""
import json
import struct
import sys


def main():
    inp, out = sys.stdin.buffer, sys.stdout.buffer
    hello = json.loads(inp.readline())
    kp = [float(v) for v in sys.argv[1].split(",")]
    kd = [float(v) for v in sys.argv[2].split(",")]
    n = hello["n"]
    if hello.get("protocol") != "cobot-track/1" or len(kp) != n or len(kd) != n:
        out.write(b'{"ok": false, "error": "needs cobot-track/1 and one kp, kd per joint"}\n')
        out.flush()
        return 2
    out.write(b'{"ok": true}\n')
    out.flush()
    frame = struct.Struct("<%dd" % (1 + 5 * n))
    answer = struct.Struct("<%dd" % n)
    while True:
        data = inp.read(frame.size)
        if not data:
            return 0  # stdin closed: the run is over
        if len(data) != frame.size:
            return 1
        x = frame.unpack(data)
        q, qd, q_ref, qd_ref = (x[1 + k * n:1 + (k + 1) * n] for k in range(4))
        tau = [-kp[i] * (q[i] - q_ref[i]) - kd[i] * (qd[i] - qd_ref[i]) for i in range(n)]
        out.write(answer.pack(*tau))
        out.flush()


if __name__ == "__main__":
    sys.exit(main())
