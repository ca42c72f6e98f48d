"""Ctrl-C interrupts a long run cleanly: KeyboardInterrupt, the interpreter goes on."""
import os
import signal
import subprocess
import sys
import time

import pytest

from conftest import REPO

SCRIPT = r"""
import signal, sys, time
# A process started in the background may inherit SIGINT ignored: restore Python's own.
signal.signal(signal.SIGINT, signal.default_int_handler)
import numpy as np
sys.path.insert(0, {tests!r})
import cobot_track as ct
from conftest import short
sc = ct.loads(short("paper_sine.toml", 600.0), base_dir={scen!r})
kind = sys.argv[1]
print("ready", flush=True)
t0 = time.time()
try:
    if kind == "python":
        sc.run("mine", controller=lambda t, q, qd, *a: -10.0 * q - 5.0 * qd)
    else:
        sc.run("PDR")
    print("finished", flush=True)
except KeyboardInterrupt:
    print("interrupted after %.1f s" % (time.time() - t0), flush=True)
    # The scenario still works after the interruption.
    short_sc = ct.loads(short("paper_sine.toml", 0.1), base_dir={scen!r})
    print("after", len(short_sc.run("PD")), flush=True)
"""


@pytest.mark.parametrize("kind", ["python", "builtin"])
def test_ctrl_c_interrupts_a_long_run(tmp_path, kind):
    script = tmp_path / "long.py"
    script.write_text(SCRIPT.format(tests=os.path.dirname(__file__), scen=os.path.join(REPO, "scenarios")))
    p = subprocess.Popen([sys.executable, str(script), kind], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(0.5)
    p.send_signal(signal.SIGINT)
    try:
        out, err = p.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        p.kill()
        pytest.fail("the run did not stop on SIGINT")
    assert p.returncode == 0, err
    assert "interrupted after" in out and "after 100" in out, (out, err)
