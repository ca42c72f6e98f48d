from ._core import (
    PROTOCOL as PROTOCOL,
    Model as Model,
    Plant as Plant,
    RunResult as RunResult,
    Scenario as Scenario,
    TuningProblem as TuningProblem,
    __version__ as __version__,
    load as load,
    loads as loads,
    mujoco_version as mujoco_version,
)
from .env import TrackingEnv as TrackingEnv
from .errors import (
    CheckFailed as CheckFailed,
    ConfigError as ConfigError,
    ControllerError as ControllerError,
    DivergedError as DivergedError,
    Error as Error,
    IoError as IoError,
    ModelError as ModelError,
    StateError as StateError,
)
from . import errors as errors
