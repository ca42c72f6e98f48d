"""The built-in control laws written in Python from their documented formulas
(docs/control.md) on the scenario's nominal model: PD (with or without gravity
compensation), the paper's robust PD (PDR, Eq. 22) and computed torque. They reproduce the
built-in controllers of the same gains bit for bit: the arithmetic is done in the same
order, elementwise, with the model's own one-pass torque.

    import cobot_track as ct
    from laws import from_settings
    sc = ct.load("scenarios/paper_sine.toml")
    mine = from_settings(sc, "PDR")             # a Python PDR with the scenario's PDR gains
    r = sc.run("PDR_py", controller=mine)

Notation: e = q - q_ref, e_dot = qd - qd_ref, S = diag(s).
"""
import math

import numpy as np


def per_joint(v, n):
    """A number for every joint, or a list of one per joint, as an array."""
    a = np.asarray(v, dtype=np.float64)
    return np.full(n, float(a)) if a.ndim == 0 else a


class Pd:
    """Traditional PD: tau = -Kp e - Kd e_dot (+ G(q) with gravity compensation)."""

    def __init__(self, model, kp, kd, gravity_compensation=False):
        self.model, self.g = model, gravity_compensation
        self.kp, self.kd = per_joint(kp, model.n), per_joint(kd, model.n)

    def torque(self, t, q, qd, q_ref, qd_ref, qdd_ref):
        pd = -self.kp * (q - q_ref) - self.kd * (qd - qd_ref)
        return self.model.gravity(q) + pd if self.g else pd


class Pdr:
    """The paper's robust PD (Eq. 22):

    tau = H(q) qdd_r + C(q, qd) qd_r + G(q) + D qd - Kp e - Kd e_dot - kappa s d^2

    with qd_r = qd_ref - S e, qdd_r = qdd_ref - S e_dot, s = e_dot + S e and the bound
    d_i = d0_i + d1_i |qd| + d2_i |qd|^2 (|qd| the Euclidean norm)."""

    def __init__(self, model, kp, kd, s, kappa, d0, d1=0.0, d2=0.0):
        n = model.n
        self.model = model
        self.kp, self.kd, self.s = per_joint(kp, n), per_joint(kd, n), per_joint(s, n)
        self.kappa = per_joint(kappa, n)
        self.d0, self.d1, self.d2 = per_joint(d0, n), per_joint(d1, n), per_joint(d2, n)

    def torque(self, t, q, qd, q_ref, qd_ref, qdd_ref):
        e, ed = q - q_ref, qd - qd_ref
        qd_r, qdd_r = qd_ref - self.s * e, qdd_ref - self.s * ed
        s = ed + self.s * e
        # |qd| summed in joint order, as the library does (bit-identical for N < 8).
        v = math.sqrt(sum(x * x for x in qd))
        d = self.d0 + self.d1 * v + self.d2 * v * v
        tau = self.model.model_torque(q, qd, qd_r, qdd_r)
        return tau - (self.kp * e + self.kd * ed + self.kappa * s * d * d)


class ComputedTorque:
    """Computed torque: tau = H(q) (qdd_ref - Kd e_dot - Kp e) + C(q, qd) qd + G(q) + D qd."""

    def __init__(self, model, kp, kd):
        self.model = model
        self.kp, self.kd = per_joint(kp, model.n), per_joint(kd, model.n)

    def torque(self, t, q, qd, q_ref, qd_ref, qdd_ref):
        a = qdd_ref - self.kd * (qd - qd_ref) - self.kp * (q - q_ref)
        return self.model.model_torque(q, qd, qd, a)


def from_settings(sc, name):
    """The Python twin of the scenario's built-in controller `name` (pd, pdr or
    computed_torque with coefficient bounds), with its resolved gains."""
    c = sc.controller_settings(name)
    m = sc.nominal
    if c["type"] == "pd":
        return Pd(m, c["kp"], c["kd"], c.get("gravity_compensation", False))
    if c["type"] == "pdr":
        b = c["bound"]
        if not isinstance(b, dict) or "d0" not in b:
            raise ValueError(f"{name}: only a bound of coefficients {{ d0, d1, d2 }} has a Python twin here")
        return Pdr(m, c["kp"], c["kd"], c["s"], c["kappa"], b["d0"], b.get("d1", 0.0), b.get("d2", 0.0))
    if c["type"] == "computed_torque":
        return ComputedTorque(m, c["kp"], c["kd"])
    raise ValueError(f"{name}: no Python twin for a controller of type {c['type']!r}")
