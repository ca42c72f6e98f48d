"""The API: scenarios, runs bit for bit those of `cobot-track run`, the nominal model, your
controller in the loop, plants, run folders and golden checks, tuning problems."""
import csv
import io
import json
import os
import shutil
import subprocess

import numpy as np
import pytest

import cobot_track as ct
from conftest import REPO, binary, scenario_path, short


def csv_columns(text):
    rows = list(csv.reader(io.StringIO(text)))
    head, body = rows[0], rows[1:]
    return {h: np.array([float(r[i]) if r[i] != "" else np.nan for r in body]) for i, h in enumerate(head)}


def test_minimal_contract_on_the_paper_scenario():
    sc = ct.load(scenario_path("paper_sine.toml"))
    assert sc.controllers == ["PD", "PDR", "CT", "PDRF"]
    r = sc.run("PD")
    steps = sc.steps
    assert steps == 10000
    for a in (r.q, r.qd, r.q_ref, r.qd_ref, r.qdd_ref, r.tau, r.tau_cmd, r.e):
        assert a.shape == (steps, 2) and a.dtype == np.float64
    assert r.t.shape == (steps,) and r.t[1] == pytest.approx(0.001)
    assert np.array_equal(r.e, r.q - r.q_ref)
    assert r.V is None and sc.run("PDR").V.shape == (steps,)
    assert set(r.metrics) >= {"joints", "diverged", "steps"}
    assert r.metrics["joints"][0]["rmse_deg"] > 0.1
    m = sc.nominal
    q, qd = np.array([0.3, -0.5]), np.array([0.2, 0.1])
    H = m.mass_matrix(q)
    assert H.shape == (2, 2) and np.allclose(H, H.T) and np.all(np.linalg.eigvalsh(H) > 0)
    assert np.allclose(m.bias(q, qd), m.coriolis(q, qd) @ qd + m.gravity(q), rtol=1e-13, atol=1e-13)
    assert np.array_equal(m.damping, [0.2, 0.1])
    a = np.array([1.0, -2.0])
    assert np.allclose(m.model_torque(q, qd, qd, a), H @ a + m.bias(q, qd) + m.damping * qd, rtol=1e-12)
    r2 = sc.run(controller=lambda t, q, qd, q_ref, qd_ref, qdd_ref: -10.0 * (q - q_ref) - 5.0 * (qd - qd_ref))
    assert r2.name == "python"
    assert np.array_equal(r2.q, r.q) and np.array_equal(r2.tau, r.tau)


def test_runs_are_bit_for_bit_those_of_the_command_line(tmp_path):
    out = tmp_path / "run"
    subprocess.run([binary(), "run", scenario_path("cobot_sine.toml"), "--out", str(out)], check=True, capture_output=True)
    sc = ct.load(scenario_path("cobot_sine.toml"))
    metrics = json.loads((out / "metrics.json").read_text())
    for r in sc.run_all():
        cols = csv_columns((out / f"{r.name}.csv").read_text())
        assert np.array_equal(cols["t_s"], r.t)
        for j in range(sc.n):
            for sig, arr in [("q", r.q), ("qd", r.qd), ("q_ref", r.q_ref), ("qd_ref", r.qd_ref), ("tau", r.tau), ("tau_cmd", r.tau_cmd), ("e", r.e)]:
                unit = {"q": "rad", "q_ref": "rad", "e": "rad", "qd": "rad_per_s", "qd_ref": "rad_per_s"}.get(sig, "N_m")
                assert np.array_equal(cols[f"{sig}{j + 1}_{unit}"], arr[:, j]), (r.name, sig, j)
        assert r.to_csv() == (out / f"{r.name}.csv").read_text()
        assert json.dumps(r.metrics) == json.dumps(metrics["controllers"][r.name])


def assert_same_run(a, b):
    for x, y in [(a.q, b.q), (a.qd, b.qd), (a.tau, b.tau), (a.tau_cmd, b.tau_cmd)]:
        rel = np.max(np.abs(x - y) / np.maximum(np.abs(y), 1e-300))
        assert rel <= 1e-12, rel
        assert np.array_equal(x, y)  # bit-identical: the arithmetic allows it
    # Metrics identical in their printed digits.
    assert json.dumps(a.metrics["joints"]) == json.dumps(b.metrics["joints"])


@pytest.mark.parametrize("scenario,duration", [("paper_sine.toml", 4.0), ("cobot_sine.toml", 2.0)])
def test_python_laws_reproduce_the_builtin_controllers(scenario, duration, scenarios_dir):
    from laws import from_settings

    sc = ct.loads(short(scenario, duration), base_dir=scenarios_dir)
    for name in ["PD", "PDR", "CT"]:
        builtin = sc.run(name)
        mine = sc.run(f"{name}_py", controller=from_settings(sc, name))
        assert mine.name == f"{name}_py"
        assert_same_run(mine, builtin)


def test_the_external_examples_reproduce_the_builtin_pd(tmp_path, scenarios_dir, repo):
    exe = tmp_path / "pd_controller"
    subprocess.run(["cc", "-O2", "-ffp-contract=off", "-o", str(exe), os.path.join(repo, "examples", "external", "pd.c")], check=True)
    py = os.path.join(repo, "examples", "external", "pd.py")
    extra = f"""
[[controllers]]
name = "PD"
type = "pd"
kp = [10.0, 10.0]
kd = [5.0, 5.0]
[[controllers]]
name = "PD_C"
type = "external"
command = ["{exe}", "10,10", "5,5"]
[[controllers]]
name = "PD_PY"
type = "external"
command = ["python3", "{py}", "10,10", "5,5"]
"""
    sc = ct.loads(short("paper_sine.toml", 2.0, drop_controllers=True, extra=extra), base_dir=scenarios_dir)
    pd = sc.run("PD")
    for name in ["PD_C", "PD_PY"]:
        assert_same_run(sc.run(name), pd)


def test_a_controller_object_is_reset_before_each_run(scenarios_dir):
    sc = ct.loads(short("paper_sine.toml", 0.5), base_dir=scenarios_dir)

    class Counting:
        def __init__(self):
            self.resets, self.calls = 0, 0

        def reset(self):
            self.resets += 1
            self.calls = 0

        def torque(self, t, q, qd, q_ref, qd_ref, qdd_ref):
            self.calls += 1
            return np.zeros(2)

    c = Counting()
    sc.run("zero", controller=c)
    sc.run("zero", controller=c)
    assert c.resets == 2 and c.calls == sc.steps


def test_a_loop_of_your_own_on_the_plant_reproduces_the_run(scenarios_dir):
    sc = ct.loads(short("cobot_sine.toml", 0.5), base_dir=scenarios_dir)
    g = sc.controller_settings("PD")
    kp, kd = np.array(g["kp"]), np.array(g["kd"])
    run = sc.run("PD")
    m = sc.nominal
    plant = sc.plant()
    t, q, qd = plant.reset()
    qs, taus = [], []
    for _ in range(sc.steps):
        q_ref, qd_ref, _ = plant.reference(t)
        qs.append(plant.true_state()[0])
        tau = m.gravity(q) + (-kp * (q - q_ref) - kd * (qd - qd_ref))
        t, q, qd = plant.step(tau)
        taus.append(plant.applied)
    assert np.array_equal(np.array(qs), run.q)
    assert np.array_equal(np.array(taus), run.tau)


def test_plants_of_the_sweep_differ_and_repeat():
    sc = ct.load(scenario_path("paper_sweep.toml"))
    a, b, a2 = sc.plant(sample=0), sc.plant(sample=1), sc.plant(sample=0)
    tau = np.array([1.0, 0.5])
    for _ in range(200):
        sa, sb, sa2 = a.step(tau), b.step(tau), a2.step(tau)
    assert np.array_equal(sa[1], sa2[1]) and not np.array_equal(sa[1], sb[1])
    assert a.sample == 0 and sc.plant().sample is None


def test_a_python_run_saved_as_a_run_folder_is_checked_against_golden_files(tmp_path, scenarios_dir):
    from laws import from_settings

    sc = ct.loads(short("paper_sine.toml", 1.0), base_dir=scenarios_dir)
    mine = sc.run("PDR_py", controller=from_settings(sc, "PDR"))
    pd = sc.run("PD")
    out = sc.save(tmp_path / "res", [mine, pd])
    files = set(os.listdir(out))
    assert {"metrics.json", "PDR_py.csv", "PD.csv", "report.md", "report.html", "scenario.resolved.toml", "inventory.json"} <= files
    assert any(f.endswith(".png") or f.endswith(".svg") for f in os.listdir(os.path.join(out, "figures")))
    assert (tmp_path / "res" / "PDR_py.csv").read_text() == mine.to_csv()
    golden = tmp_path / "golden"
    golden.mkdir()
    doc = json.loads((tmp_path / "res" / "metrics.json").read_text())
    (golden / f"{sc.name}.json").write_text(json.dumps(doc))
    assert "0 outside tolerance" in sc.check([mine, pd], golden)
    doc["controllers"]["PDR_py"]["joints"][0]["rmse_deg"] *= 1.5
    (golden / f"{sc.name}.json").write_text(json.dumps(doc))
    with pytest.raises(ct.CheckFailed, match="rmse_deg"):
        sc.check([mine, pd], golden)


def test_the_tuning_problem_box_is_the_one_the_learning_uses(scenarios_dir):
    # arm7_learn.toml gives its box as [learning] min / max (not [learning.es]).
    p = ct.load(os.path.join(scenarios_dir, "arm7_learn.toml")).tuning_problem()
    assert p.lower.shape == p.upper.shape == p.x0.shape == (14,)
    assert p.lower[0] == 5.13648 and p.upper[-1] == 1.296
    assert np.all(p.lower < p.x0) and np.all(p.x0 < p.upper)


def test_the_tuning_problem_is_the_learning_cost(scenarios_dir):
    sc = ct.loads(short("paper_learn.toml", 2.0), base_dir=scenarios_dir)
    p = sc.tuning_problem()
    assert p.names == ["kp1", "kd1", "kp2", "kd2"]
    assert p.x0.shape == p.lower.shape == p.upper.shape == (4,)
    assert np.all(p.lower <= p.x0) and np.all(p.x0 <= p.upper)
    c0 = p.cost(p.x0)
    assert np.isfinite(c0) and c0 > 0 and p.episodes == 1
    assert p.cost(p.x0) == c0 and p.episodes == 2
    assert p.cost(p.x0 * 2.0) != c0
    with pytest.raises(ValueError):
        p.cost([1.0, 2.0])
    with pytest.raises(ValueError):
        p.cost(-p.x0)
    with pytest.raises(ct.ConfigError, match="no \\[learning\\]"):
        ct.loads(short("paper_sine.toml", 1.0), base_dir=scenarios_dir).tuning_problem()


def test_the_builtin_tuner_tunes_a_python_controllers_parameters(scenarios_dir):
    sc = ct.loads(short("paper_sine.toml", 1.0), base_dir=scenarios_dir)

    def make(x):
        kp, kd = x
        return lambda t, q, qd, q_ref, qd_ref, qdd_ref: -kp * (q - q_ref) - kd * (qd - qd_ref)

    es = {"scheme": "spsa", "parametrization": "log", "cost_signal": "log", "spsa": {"a": 0.5, "c": 0.1}}
    res = sc.tune(make, [2.0, 1.0], [0.5, 0.2], [200.0, 50.0], iterations=30, es=es, names=["kp", "kd"])
    costs = [h["cost"] for h in res["history"]]
    assert len(costs) == 30 and all(np.isfinite(costs))
    assert np.mean(costs[-5:]) < 0.95 * costs[0] and min(costs) < costs[0]
    assert res["best_cost"] == min(costs) and res["names"] == ["kp", "kd"]
    again = sc.tune(make, [2.0, 1.0], [0.5, 0.2], [200.0, 50.0], iterations=30, es=es)
    assert [h["cost"] for h in again["history"]] == costs
    with pytest.raises(ct.ConfigError, match="same, non-zero length"):
        sc.tune(make, [1.0], [0.5, 0.2], [2.0, 3.0])
    with pytest.raises(ct.ConfigError, match="tune\\(es=...\\)"):
        sc.tune(make, [2.0, 1.0], [0.5, 0.2], [200.0, 50.0], es={"scheme": "nope"})


def test_every_scheme_tunes_a_python_controllers_parameters(scenarios_dir):
    # The same tuners as learn's: es (sinusoidal dither), spsa, cmaes and bo over the
    # parameters of a Python controller; cmaes and bo search the log box.
    sc = ct.loads(short("paper_sine.toml", 1.0), base_dir=scenarios_dir)

    def make(x):
        kp, kd = x
        return lambda t, q, qd, q_ref, qd_ref, qdd_ref: -kp * (q - q_ref) - kd * (qd - qd_ref)

    box = ([2.0, 1.0], [0.5, 0.2], [200.0, 50.0])
    dither = {"amplitudes": [0.1, 0.1], "frequencies": [1.1, 1.7], "adaptation_gain": [0.05, 0.05],
              "parametrization": "log"}
    for scheme, kw in [("es", {"es": dither}), ("spsa", {}), ("cmaes", {}), ("bo", {"settings": {"initial": 4}})]:
        res = sc.tune(make, *box, iterations=12, scheme=scheme, **kw)
        costs = [h["cost"] for h in res["history"]]
        assert len(costs) == 12 and all(np.isfinite(costs)), scheme
        assert res["best_cost"] == min(costs), scheme
        if scheme in ("cmaes", "bo"):
            assert min(costs) < 0.8 * costs[0], (scheme, costs)
            xs = np.array([h["x"] for h in res["history"]])
            assert np.all(xs >= box[1]) and np.all(xs <= box[2]), scheme
            again = sc.tune(make, *box, iterations=12, scheme=scheme, **kw)
            assert [h["cost"] for h in again["history"]] == costs, scheme
    for bad, msg in [
        (dict(scheme="nope"), "unknown scheme"),
        (dict(scheme="bo", es={"scheme": "spsa"}), "give settings="),
        (dict(scheme="spsa", settings={"initial": 3}), "use es="),
        (dict(scheme="es", es={"scheme": "spsa"}), "contradicts"),
        (dict(scheme="bo", settings={"initial": 100}), "larger than the budget"),
        (dict(scheme="cmaes", settings={"sigma0": -1.0}), "sigma0"),
        (dict(scheme="bo", settings={"bogus": 1}), "unknown field"),
    ]:
        with pytest.raises(ct.ConfigError, match=msg):
            sc.tune(make, *box, iterations=12, **bad)
    nan = float("nan")
    for x0, lo, hi, msg in [
        ([2.0, 1.0], [0.5, 0.2], [nan, 50.0], "finite lower < upper"),
        ([2.0, 1.0], [300.0, 0.2], [200.0, 50.0], "finite lower < upper"),
        ([500.0, 1.0], [0.5, 0.2], [200.0, 50.0], "outside"),
        ([nan, 1.0], [0.5, 0.2], [200.0, 50.0], "outside"),
    ]:
        for scheme in ("spsa", "cmaes", "bo"):
            with pytest.raises(ct.ConfigError, match=msg):
                sc.tune(make, x0, lo, hi, iterations=12, scheme=scheme)
    for n in (0, -3, 10**7):
        with pytest.raises(ct.ConfigError, match=r"give 1 to 1000000 iterations"):
            sc.tune(make, *box, iterations=n)
    with pytest.raises(ct.ConfigError, match="give a dict"):
        sc.tune(make, *box, iterations=12, scheme="bo", settings=[1, 2])
    with pytest.raises(ct.ConfigError, match="lower bound must be finite and > 0"):
        sc.tune(make, [2.0, 1.0], [-0.5, 0.2], [200.0, 50.0], iterations=12, scheme="cmaes")


EXTERNAL_PD = """import json, struct, sys
kp, kd = float(sys.argv[1]), float(sys.argv[2])
hello = json.loads(sys.stdin.buffer.readline()); n = hello["n"]
sys.stdout.buffer.write(b'{"ok": true}\\n'); sys.stdout.flush()
frame, answer = struct.Struct("<%dd" % (1 + 5 * n)), struct.Struct("<%dd" % n)
while (data := sys.stdin.buffer.read(frame.size)):
    x = frame.unpack(data); q, qd, q_ref, qd_ref = (x[1 + k*n:1 + (k+1)*n] for k in range(4))
    sys.stdout.buffer.write(answer.pack(*[-kp*(q[i]-q_ref[i]) - kd*(qd[i]-qd_ref[i]) for i in range(n)]))
    sys.stdout.buffer.flush()
"""


def test_an_external_controllers_parameters_are_tuned(tmp_path, scenarios_dir):
    # factory(x) returns a command: each episode runs that program as an external
    # lock-step controller, here a PD taking its gains on the command line. Its costs
    # are those of the same PD written in Python.
    import sys

    prog = tmp_path / "pd.py"
    prog.write_text(EXTERNAL_PD)
    sc = ct.loads(short("paper_sine.toml", 0.3, window=0.1), base_dir=scenarios_dir)
    box = ([20.0, 5.0], [1.0, 0.5], [400.0, 100.0])
    ext = sc.tune(lambda x: [sys.executable, str(prog), repr(float(x[0])), repr(float(x[1]))], *box,
                  iterations=8, scheme="cmaes")

    def py_pd(x):
        kp, kd = float(x[0]), float(x[1])
        return lambda t, q, qd, q_ref, qd_ref, qdd_ref: -kp * (q - q_ref) - kd * (qd - qd_ref)

    ref = sc.tune(py_pd, *box, iterations=8, scheme="cmaes")
    assert [h["cost"] for h in ext["history"]] == pytest.approx([h["cost"] for h in ref["history"]], rel=1e-12)
    with pytest.raises(ct.ConfigError, match="not a command"):
        sc.tune(lambda x: [sys.executable, 3], *box, iterations=2)


def test_an_external_twin_reproduces_pd_with_gravity_and_pdr(tmp_path, repo, scenarios_dir):
    import sys

    twin = os.path.join(repo, "examples", "external", "twin.py")
    base = tmp_path / "base.toml"
    base.write_text(short("cobot_sine.toml", 1.0).replace('"../models/', f'"{repo}/models/'))
    extra = "".join(
        f'[[controllers]]\nname = "{k}_EXT"\ntype = "external"\ncommand = ["{sys.executable}", "{twin}", "{base}", "{k}"]\n'
        for k in ["PD", "PDR"]
    )
    sc = ct.loads(base.read_text() + extra, base_dir=tmp_path)
    for k in ["PD", "PDR"]:
        assert_same_run(sc.run(f"{k}_EXT"), sc.run(k))


def test_a_relative_program_path_with_a_relative_scenario_folder(tmp_path, scenarios_dir, repo, monkeypatch):
    # The scenario's folder given relative to the current one (as users do), the program
    # relative to the scenario's folder, with spaces: the program is found once, not under
    # the folder twice.
    ctl = tmp_path / "my ctrl" / "pd ctl.py"
    ctl.parent.mkdir()
    shutil.copy(os.path.join(repo, "examples", "external", "pd.py"), ctl)
    ctl.chmod(0o755)
    monkeypatch.chdir(repo)
    rel = os.path.relpath(ctl, scenarios_dir)
    extra = f"""
[[controllers]]
name = "PD"
type = "pd"
kp = [10.0, 10.0]
kd = [5.0, 5.0]
[[controllers]]
name = "PD_PY"
type = "external"
command = ["{rel}", "10,10", "5,5"]
"""
    base = os.path.relpath(scenarios_dir, repo)
    sc = ct.loads(short("paper_sine.toml", 0.3, drop_controllers=True, extra=extra), base_dir=base)
    assert_same_run(sc.run("PD_PY"), sc.run("PD"))
