"""The exceptions cobot_track raises: every one is a :class:`Error`, and also the Python
built-in exception that fits (``ValueError`` for bad input, ``OSError`` for files,
``RuntimeError`` for a run that failed), so ``except ValueError`` works as expected.
The message is the tool's own, as the command line prints it."""


class Error(Exception):
    """Base class of every cobot_track error."""


class ConfigError(Error, ValueError):
    """A scenario, a setting or an argument is invalid (the message names the key)."""


class ModelError(Error, ValueError):
    """A model file (URDF, MJCF) is malformed or cannot be loaded."""


class StateError(Error, ValueError):
    """A state or vector has the wrong length or is not finite."""


class IoError(Error, OSError):
    """A file cannot be read or written."""


class ControllerError(Error, RuntimeError):
    """Your controller failed during a run: it raised (the original exception is the
    ``__cause__``), returned a torque of the wrong length or not finite, or, for an
    external process, hung, died or wrote a malformed frame."""


class DivergedError(Error, RuntimeError):
    """The simulation diverged where a result cannot be given (e.g. a plant step)."""


class CheckFailed(Error, AssertionError):
    """Metrics left their golden file's tolerances (``Scenario.check``)."""
