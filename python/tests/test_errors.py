"""Bad input: one clear exception with the tool's message, never a crash, no file changed."""
import os

import numpy as np
import pytest

import cobot_track as ct
from conftest import scenario_path, short


@pytest.fixture
def sc(scenarios_dir):
    return ct.loads(short("paper_sine.toml", 0.2), base_dir=scenarios_dir)


def test_bad_scenarios():
    with pytest.raises(OSError) as e:
        ct.load("/nonexistent/scenario.toml")
    assert isinstance(e.value, ct.IoError) and "scenario.toml" in str(e.value)
    with pytest.raises(ValueError) as e:
        ct.loads("name = 'x'\nduration = [")
    assert isinstance(e.value, ct.ConfigError) and "<string>:2" in str(e.value)
    with pytest.raises(ct.ConfigError, match="duration"):
        ct.loads(short("paper_sine.toml", -1.0), base_dir=os.path.dirname(scenario_path("paper_sine.toml")))
    # Relative model paths resolve against base_dir: elsewhere they are missing.
    with pytest.raises(ct.Error, match="two_link"):
        ct.loads(short("paper_sine.toml", 1.0), base_dir="/")


def test_unknown_controller_and_missing_arguments(sc):
    with pytest.raises(ct.ConfigError, match="no controller named .nope."):
        sc.run("nope")
    with pytest.raises(ct.ConfigError, match="give a controller name"):
        sc.run()
    with pytest.raises(ct.ConfigError, match="names output files"):
        sc.run("bad name/..", controller=lambda *a: np.zeros(2))


def zero(*_):
    return np.zeros(2)


@pytest.mark.parametrize(
    "fn,needle",
    [
        (lambda *a: np.zeros(3), "returned 3 torques at t = 0 s; the arm has 2 joints"),
        (lambda *a: [1.0], "returned 1 torques"),
        (lambda t, *a: np.array([np.nan, 0.0]) if t > 0.05 else np.zeros(2), "not finite at t = 0.051 s: joint 1 = NaN"),
        (lambda *a: "torque", "returned a str"),
        (lambda *a: np.zeros((2, 1)), "returned a ndarray"),
        (lambda t, q, qd, q_ref, qd_ref, qdd_ref: 1 / 0, "raised ZeroDivisionError at t = 0 s"),
        (lambda t: np.zeros(2), "raised TypeError"),
    ],
)
def test_bad_controllers_raise_a_controller_error(sc, fn, needle):
    with pytest.raises(ct.ControllerError) as e:
        sc.run("mine", controller=fn)
    assert needle in str(e.value), str(e.value)
    assert "controller mine" in str(e.value)
    # The scenario stays usable.
    assert len(sc.run("PD")) == sc.steps


def test_a_raising_controller_keeps_its_exception_as_the_cause(sc):
    def boom(*_):
        raise KeyError("gain table")

    with pytest.raises(ct.ControllerError) as e:
        sc.run("mine", controller=boom)
    assert isinstance(e.value.__cause__, KeyError)


def test_an_object_without_torque_is_refused(sc):
    class NoTorque:
        def reset(self):
            pass

    with pytest.raises(TypeError, match="neither callable nor has a torque"):
        sc.run("mine", controller=NoTorque())
    with pytest.raises(TypeError):
        sc.run("mine", controller=42)


@pytest.mark.parametrize(
    "command,extra,needle",
    [
        ('["no-such-program-xyz"]', "", "cannot start `no-such-program-xyz`"),
        ('["sh", "-c", "read l; sleep 30"]', "start_timeout = 0.3", "did not answer the handshake within 0.3 s"),
        ('["sh", "-c", "read l; echo \'{\\"ok\\": true}\'; sleep 30"]', "timeout = 0.3", "did not answer within 0.3 s"),
        ('["sh", "-c", "read l; echo \'{\\"ok\\": true}\'; exit 7"]', "", "exited with status 7"),
        ('["sh", "-c", "read l; echo garbage"]', "", 'answered the handshake with "garbage"'),
        ('["sh", "-c", "read l; echo \'{\\"ok\\": true}\'; head -c 88 >/dev/null; printf 0123456789abcdefXYZ; sleep 30"]', "", "a frame of the wrong size"),
    ],
)
def test_bad_external_controllers(scenarios_dir, command, extra, needle):
    text = short("paper_sine.toml", 0.2, drop_controllers=True, extra=f'[[controllers]]\nname = "EXT"\ntype = "external"\ncommand = {command}\n{extra}\n')
    sc = ct.loads(text, base_dir=scenarios_dir)
    with pytest.raises(ct.ControllerError) as e:
        sc.run("EXT")
    assert needle in str(e.value), str(e.value)


def test_bad_vectors_for_the_model_and_the_plant(sc):
    m = sc.nominal
    with pytest.raises(ct.StateError, match="expected 2 numbers"):
        m.mass_matrix([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="must be finite"):
        m.gravity([np.nan, 0.0])
    with pytest.raises(ValueError, match="got a str"):
        m.gravity("q")
    p = sc.plant()
    with pytest.raises(ct.StateError):
        p.step([1.0])
    with pytest.raises(ct.StateError):
        p.step([np.inf, 0.0])
    with pytest.raises(ct.DivergedError):
        for _ in range(1000):
            p.step([1e12, -1e12])


def test_save_never_changes_a_file_of_yours(sc, tmp_path):
    r = sc.run("PD")
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    with pytest.raises(ct.Error, match="not written by cobot-track"):
        sc.save(mine, [r])
    with pytest.raises(ct.Error, match="not written by cobot-track"):
        sc.save(mine, [r], force=True)
    assert os.listdir(mine) == ["notes.txt"] and (mine / "notes.txt").read_text() == "keep me"
    with pytest.raises(ct.ConfigError, match="two results are named"):
        sc.save(tmp_path / "x", [r, r])
    with pytest.raises(ct.ConfigError, match="at least one"):
        sc.save(tmp_path / "y", [])
    assert sorted(os.listdir(tmp_path)) == ["mine"]
    with pytest.raises(TypeError):
        sc.save(tmp_path / "z", ["not a result"])


def test_results_of_another_scenario_are_neither_saved_nor_checked(sc, scenarios_dir, tmp_path):
    # A result made on the 6-DOF cobot, filed under the paper arm's name, resolved scenario
    # and inventory, would be a run folder that lies; a scenario of the same file but other
    # settings as well.
    cobot = ct.loads(short("cobot_sine.toml", 0.05), base_dir=scenarios_dir)
    other = ct.loads(short("paper_sine.toml", 0.3), base_dir=scenarios_dir)
    mine = sc.run("PD")
    for foreign in (cobot.run("PD"), other.run("PD")):
        with pytest.raises(ct.ConfigError, match="another scenario"):
            sc.save(tmp_path / "out", [mine, foreign])
        with pytest.raises(ct.ConfigError, match="another scenario"):
            sc.check([foreign], tmp_path)
    assert not (tmp_path / "out").exists()
    # The same scenario loaded again is the same scenario.
    again = ct.loads(short("paper_sine.toml", 0.2), base_dir=scenarios_dir)
    again.save(tmp_path / "out", [mine])
    # From Python, the hints name the Python arguments, not the command-line flags.
    with pytest.raises(ct.ConfigError, match=r"force=True") as e:
        sc.save(tmp_path / "out", [mine])
    assert "--force" not in str(e.value)
    with pytest.raises(ct.IoError) as e:
        sc.check([mine], tmp_path / "nowhere")
    assert "--update" not in str(e.value)


def test_a_controller_that_uses_its_running_scenario_is_told_so(sc):
    # run() holds the scenario: a controller that reads sc.nominal (or runs sc) inside it
    # gets one ControllerError that says what to do instead.
    for law in (lambda t, q, *a: sc.nominal.gravity(q), lambda t, q, *a: np.zeros(sc.n)):
        with pytest.raises(ct.ControllerError, match="before sc.run"):
            sc.run("mine", controller=law)
    m, n = sc.nominal, sc.n
    assert len(sc.run("mine", controller=lambda t, q, *a: m.gravity(q) + np.zeros(n))) > 0


def test_malformed_controller_objects_and_torques_are_named(sc):
    class ResetNotAMethod:
        reset = 5

        def torque(self, *a):
            return np.zeros(2)

    with pytest.raises(TypeError, match="reset is a int"):
        sc.run("mine", controller=ResetNotAMethod())

    class TorqueLookupRaises:
        @property
        def torque(self):
            raise KeyError("inside the property")

    # The property's own error, not "has no torque() method".
    with pytest.raises(KeyError, match="inside the property"):
        sc.run("mine", controller=TorqueLookupRaises())
    # Complex torques are refused, not cut to their real part.
    with pytest.raises(ct.ControllerError, match="complex"):
        sc.run("mine", controller=lambda *a: np.zeros(2, dtype=complex))
    p = sc.plant()
    with pytest.raises(ct.ConfigError, match="velocity_weight"):
        p.step_observed(np.zeros(2), float("nan"))
