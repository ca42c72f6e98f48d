"""Your controller in the loop: a Python computed-torque law on the 6-DOF cobot, run on
the scenario's perturbed plant beside the built-in controllers, written as a run folder.

    python examples/python/your_controller.py [OUT_FOLDER]
"""
import os
import sys

import numpy as np

import cobot_track as ct

here = os.path.dirname(os.path.abspath(__file__))
sc = ct.load(os.path.join(here, "..", "..", "scenarios", "cobot_sine.toml"))
m = sc.nominal                                  # what the controllers know
kp, kd = 64.0, 16.0                             # W = 8 rad/s, zeta = 1 on every joint


def computed_torque(t, q, qd, q_ref, qd_ref, qdd_ref):
    a = qdd_ref - kd * (qd - qd_ref) - kp * (q - q_ref)
    return m.mass_matrix(q) @ a + m.bias(q, qd) + m.damping * qd


mine = sc.run("mine", controller=computed_torque)
ct_builtin = sc.run("CT")
for r in (mine, ct_builtin):
    print(r.name, "rmse [deg] per joint:", [round(j["rmse_deg"], 4) for j in r.metrics["joints"]])
if len(sys.argv) > 1:
    print("wrote", sc.save(sys.argv[1], [mine, ct_builtin], force=False))
