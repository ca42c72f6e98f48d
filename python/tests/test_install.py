"""The package as installed: from site-packages, on the mujoco wheel's own library."""
import os

import cobot_track as ct
import cobot_track._core as core


def test_the_module_is_installed_and_runs_on_the_mujoco_wheel():
    assert ct.mujoco_version() == "3.17.0"
    assert "site-packages" in core.__file__, core.__file__
    with open("/proc/self/maps") as f:
        libs = {line.split()[-1] for line in f if "libmujoco" in line}
    assert libs, "libmujoco is not loaded"
    site = os.path.dirname(os.path.dirname(core.__file__))
    assert all(os.path.dirname(p) == os.path.join(site, "mujoco") for p in libs), libs
    assert ct.PROTOCOL == "cobot-track/1"


def test_help_is_useful():
    assert "H(q)" in ct.Model.mass_matrix.__doc__
    assert "bit" in ct.Scenario.run.__doc__ or "same plant" in ct.Scenario.run.__doc__.lower()
    assert issubclass(ct.ConfigError, ValueError) and issubclass(ct.IoError, OSError)
    stubs = os.path.join(os.path.dirname(ct.__file__), "_core.pyi")
    assert os.path.isfile(stubs)
