"""Type stubs of cobot_track's native module (docs/python.md)."""
import os
from typing import Any, Callable, Optional, Protocol, Sequence, Union

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
ArrayLike = Union[Sequence[float], npt.NDArray[Any]]
PathLike = Union[str, os.PathLike[str]]

PROTOCOL: str
__version__: str

class TorqueFn(Protocol):
    def __call__(self, t: float, q: Array, qd: Array, q_ref: Array, qd_ref: Array, qdd_ref: Array) -> ArrayLike: ...

class ControllerObject(Protocol):
    def torque(self, t: float, q: Array, qd: Array, q_ref: Array, qd_ref: Array, qdd_ref: Array) -> ArrayLike: ...

def load(path: PathLike) -> Scenario:
    """Loads a scenario file; relative paths in it resolve beside it."""

def loads(text: str, base_dir: Optional[PathLike] = None) -> Scenario:
    """Loads a scenario from TOML text; relative paths resolve against base_dir (default: the current folder)."""

def mujoco_version() -> str:
    """The MuJoCo version the module runs on."""

class Model:
    """The nominal model H(q) qdd + C(q, qd) qd + G(q) + D qd = tau (what the controllers know)."""
    @property
    def n(self) -> int: ...
    @property
    def joints(self) -> list[str]: ...
    @property
    def damping(self) -> Array:
        """Diagonal of the nominal viscous damping D, (N,)."""
    def mass_matrix(self, q: ArrayLike) -> Array:
        """H(q), (N, N)."""
    def coriolis(self, q: ArrayLike, qd: ArrayLike) -> Array:
        """C(q, qd), (N, N)."""
    def gravity(self, q: ArrayLike) -> Array:
        """G(q), (N,)."""
    def bias(self, q: ArrayLike, qd: ArrayLike) -> Array:
        """C(q, qd) qd + G(q), (N,)."""
    def model_torque(self, q: ArrayLike, qd: ArrayLike, v: ArrayLike, a: ArrayLike) -> Array:
        """H(q) a + C(q, qd) v + G(q) + D qd, (N,), in one pass."""

class RunResult:
    """One controller's run; arrays have one row per control step."""
    name: str
    t: Array
    q: Array
    qd: Array
    q_ref: Array
    qd_ref: Array
    qdd_ref: Array
    tau: Array
    tau_cmd: Array
    e: Array
    V: Optional[Array]
    metrics: dict[str, Any]
    diverged: Optional[dict[str, Any]]
    def __len__(self) -> int: ...
    def to_csv(self) -> str:
        """The CSV `cobot-track run` writes for this controller."""

class Plant:
    """A perturbed MuJoCo plant of a scenario, stepped one control period at a time."""
    sample: Optional[int]
    @property
    def n(self) -> int: ...
    @property
    def control_period(self) -> float: ...
    @property
    def time(self) -> float: ...
    @property
    def steps(self) -> int: ...
    @property
    def torque_limits(self) -> Array: ...
    @property
    def applied(self) -> Array: ...
    def reset(self, q0: Optional[ArrayLike] = None, qd0: Optional[ArrayLike] = None) -> tuple[float, Array, Array]:
        """Back to t = 0 (the scenario's initial state unless given); returns the measured (t, q, qd)."""
    def step(self, tau: ArrayLike) -> tuple[float, Array, Array]:
        """Holds tau for one control period; returns the measured (t, q, qd). Raises DivergedError."""
    def step_observed(self, tau: ArrayLike, velocity_weight: float) -> tuple[float, Array, float, bool]:
        """One step for environments: (t, concat(q, qd, q_ref, qd_ref, e), reward, beyond the angle limit)."""
    def observe(self) -> tuple[float, Array]: ...
    def true_state(self) -> tuple[Array, Array]: ...
    def reference(self, t: float) -> tuple[Array, Array, Array]: ...

class TuningProblem:
    """The scenario's [learning] problem: x = (kp1, kd1, kp2, kd2, ...)."""
    episodes: int
    @property
    def names(self) -> list[str]: ...
    @property
    def x0(self) -> Array: ...
    @property
    def lower(self) -> Array: ...
    @property
    def upper(self) -> Array: ...
    @property
    def controller(self) -> str: ...
    def cost(self, x: ArrayLike) -> float:
        """One learning episode's cost, as `cobot-track learn` computes it; NaN if a run diverged; ValueError for an invalid x."""

class Scenario:
    """A scenario: arm, nominal model, perturbed plant, reference and controllers."""
    @property
    def name(self) -> str: ...
    @property
    def controllers(self) -> list[str]: ...
    @property
    def joints(self) -> list[str]: ...
    @property
    def n(self) -> int: ...
    @property
    def control_period(self) -> float: ...
    @property
    def duration(self) -> float: ...
    @property
    def steps(self) -> int: ...
    @property
    def angle_limit(self) -> float: ...
    @property
    def initial(self) -> tuple[Array, Array]: ...
    @property
    def torque_limits(self) -> Array: ...
    @property
    def dir(self) -> str: ...
    @property
    def nominal(self) -> Model: ...
    def controller_settings(self, name: str) -> dict[str, Any]: ...
    def reference(self, t: float) -> tuple[Array, Array, Array]: ...
    def run(self, name: Optional[str] = None, *, controller: Union[TorqueFn, ControllerObject, None] = None) -> RunResult:
        """A built-in controller by name, or yours with controller= (named `name`, default "python")."""
    def run_all(self) -> list[RunResult]: ...
    def save(self, out: PathLike, results: Sequence[RunResult], force: bool = False) -> str:
        """Writes a run folder (metrics.json, CSVs, figures, report) as `cobot-track run` does."""
    def check(self, results: Sequence[RunResult], baseline: PathLike) -> str:
        """Compares with baseline/<name>.json as `cobot-track check` does; raises CheckFailed."""
    def plant(self, sample: Optional[int] = None) -> Plant: ...
    def tuning_problem(self, controller: Optional[str] = None) -> TuningProblem: ...
    def tune(
        self,
        factory: Callable[[Array], Union[TorqueFn, ControllerObject]],
        x0: Sequence[float],
        lower: Sequence[float],
        upper: Sequence[float],
        *,
        iterations: int = 50,
        es: Optional[dict[str, Any]] = None,
        names: Optional[Sequence[str]] = None,
    ) -> dict[str, Any]:
        """Tunes your controller's parameters with the built-in extremum seeker on the learning cost."""
