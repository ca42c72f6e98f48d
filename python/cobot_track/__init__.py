"""cobot_track: test robot-arm trajectory-tracking controllers, yours included, against a
perturbed MuJoCo plant, with the same metrics, checks, figures and tuning as the
``cobot-track`` command line.

    import cobot_track as ct
    sc = ct.load("scenarios/paper_sine.toml")
    r = sc.run("PD")                        # a built-in controller
    m = sc.nominal                          # what the controllers know
    def pd_g(t, q, qd, q_ref, qd_ref, qdd_ref):
        return m.gravity(q) - 10.0 * (q - q_ref) - 5.0 * (qd - qd_ref)
    r2 = sc.run("mine", controller=pd_g)    # yours, in the same loop
    r2.metrics                              # its entry of metrics.json

See docs/python.md for the whole API.
"""
from . import errors
from ._core import (
    PROTOCOL,
    Model,
    Plant,
    RunResult,
    Scenario,
    TuningProblem,
    __version__,
    load,
    loads,
    mujoco_version,
)
from .errors import (
    CheckFailed,
    ConfigError,
    ControllerError,
    DivergedError,
    Error,
    IoError,
    ModelError,
    StateError,
)


def __getattr__(name):
    # gymnasium is optional: TrackingEnv imports it only when asked for.
    if name == "TrackingEnv":
        from .env import TrackingEnv

        return TrackingEnv
    raise AttributeError(f"module 'cobot_track' has no attribute {name!r}")


__all__ = [
    "PROTOCOL",
    "CheckFailed",
    "ConfigError",
    "ControllerError",
    "DivergedError",
    "Error",
    "IoError",
    "Model",
    "ModelError",
    "Plant",
    "RunResult",
    "Scenario",
    "StateError",
    "TrackingEnv",
    "TuningProblem",
    "errors",
    "load",
    "loads",
    "mujoco_version",
]
