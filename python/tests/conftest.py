import os
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(REPO, "examples", "python"))


def scenario_path(name):
    return os.path.join(REPO, "scenarios", name)


def short(name, duration, window=None, drop_controllers=False, extra=""):
    """The text of a repository scenario with a shorter duration (and steady-state window),
    optionally without its controllers, plus `extra`; load it with base_dir=scenarios/."""
    text = open(scenario_path(name)).read()
    if drop_controllers:
        text = text.split("[[controllers]]")[0]
    lines = []
    for line in text.splitlines():
        if line.startswith("duration"):
            line = f"duration = {duration}"
        elif line.startswith("steady_state_window"):
            line = f"steady_state_window = {window if window is not None else duration / 2}"
        lines.append(line)
    return "\n".join(lines) + "\n" + extra


@pytest.fixture
def repo():
    return REPO


@pytest.fixture
def scenarios_dir():
    return os.path.join(REPO, "scenarios")


def binary():
    """The cobot-track binary built from this repository."""
    b = os.environ.get("COBOT_TRACK_BIN") or os.path.join(REPO, "target", "release", "cobot-track")
    if not os.path.isfile(b):
        pytest.fail(f"the cobot-track binary is not at {b}: run `cargo build --release` (scripts/test-python.sh does)")
    return b
