"""A gymnasium environment on any scenario: the arm must track the scenario's reference.

- observation: ``concat(q, qd, q_ref, qd_ref, e)`` (5 N,), float64, measured state (with
  the scenario's sensor noise), the reference at the same instant, ``e = q - q_ref``;
- action: the joint torques (N,), a ``Box`` with the plant's torque limits (infinite where
  the model declares none); the plant applies them clipped to those limits, held for one
  control period;
- reward: minus the tracking cost of the step, ``-dt * sum_i (e_i^2 + w_v * e_dot_i^2)``
  at the new state [rad^2 s], with ``w_v = velocity_weight`` (default 0);
- one episode: the scenario's duration (``truncated`` at its last control step);
  ``terminated`` when the simulation diverges or a joint passes the scenario's angle
  limit, with a reward of ``-divergence_penalty`` for that step;
- ``reset(seed=...)``: with ``randomize=True`` (the default when the scenario has a
  ``[sweep]``) draws a plant from the scenario's ``[sweep]`` (domain randomisation) with
  the environment's seeded generator, so the same seed gives the same plant and the same
  episode; otherwise keeps the scenario's own plant, reset to its initial state and seeds.
"""
import os

import gymnasium
import numpy as np
from gymnasium import spaces

from ._core import Scenario, load
from .errors import ConfigError, DivergedError, StateError


class TrackingEnv(gymnasium.Env):
    """Tracking the scenario's reference on its perturbed MuJoCo plant (see the module doc)."""

    metadata = {"render_modes": []}

    def __init__(self, scenario, *, randomize=None, velocity_weight=0.0, divergence_penalty=100.0):
        if isinstance(scenario, (str, os.PathLike)):
            scenario = load(scenario)
        if not isinstance(scenario, Scenario):
            raise ConfigError(f"TrackingEnv: give a scenario file or a cobot_track.Scenario, not a {type(scenario).__name__}")
        self.scenario = scenario
        has_sweep = self._has_sweep()
        if randomize and not has_sweep:
            raise ConfigError(f"TrackingEnv(randomize=True): scenario {scenario.name!r} has no [sweep] to draw plants from")
        self.randomize = has_sweep if randomize is None else bool(randomize)
        if not (np.isfinite(velocity_weight) and velocity_weight >= 0):
            raise ConfigError(f"TrackingEnv: velocity_weight = {velocity_weight}: must be a number >= 0")
        self.velocity_weight = float(velocity_weight)
        if not (np.isfinite(divergence_penalty) and divergence_penalty >= 0):
            raise ConfigError(f"TrackingEnv: divergence_penalty = {divergence_penalty}: must be a finite number >= 0")
        self.divergence_penalty = float(divergence_penalty)
        n = scenario.n
        self.n = n
        self.dt = scenario.control_period
        limits = np.asarray(scenario.torque_limits, dtype=np.float64)
        self.action_space = spaces.Box(low=-limits, high=limits, shape=(n,), dtype=np.float64)
        self.observation_space = spaces.Box(low=-np.inf, high=np.inf, shape=(5 * n,), dtype=np.float64)
        self._own = None
        self._plant = None
        self._k = 0
        self._steps = scenario.steps
        self.sample = None

    def _has_sweep(self):
        try:
            self.scenario.plant(sample=0)
            return True
        except ConfigError:
            return False

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if self.randomize:
            self.sample = int(self.np_random.integers(0, 2**31 - 1))
            self._plant = self.scenario.plant(sample=self.sample)
        else:
            if self._own is None:
                self._own = self.scenario.plant()
            self._plant = self._own
            self.sample = None
        self._plant.reset()
        self._k = 0
        t, obs = self._plant.observe()
        return obs, {"t": t, "sample": self.sample}

    def step(self, action):
        if self._plant is None:
            raise ConfigError("TrackingEnv.step() before reset()")
        tau = np.asarray(action, dtype=np.float64)
        if tau.size != self.n:
            raise StateError(f"TrackingEnv.step(): the action has {tau.size} torques; the arm has {self.n} joints")
        tau = tau.reshape(self.n)
        self._k += 1
        try:
            t, obs, reward, beyond = self._plant.step_observed(tau, self.velocity_weight)
        except DivergedError as e:
            obs = np.zeros(5 * self.n)
            return obs, -self.divergence_penalty, True, False, {"diverged": str(e)}
        if beyond:
            return obs, -self.divergence_penalty, True, False, {"t": t, "diverged": "angle limit"}
        return obs, reward, False, self._k >= self._steps, {"t": t}
