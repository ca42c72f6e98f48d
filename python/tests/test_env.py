"""The gymnasium environment: check_env, and seeded domain-randomised episodes."""
import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import cobot_track as ct  # noqa: E402
from conftest import scenario_path, short  # noqa: E402


def test_check_env_passes_on_the_cobot_and_a_swept_scenario():
    for name in ["cobot_sine.toml", "paper_sweep.toml"]:
        env = ct.TrackingEnv(scenario_path(name))
        check_env(env, skip_render_check=True)


def test_spaces_and_reward():
    env = ct.TrackingEnv(scenario_path("cobot_sine.toml"))
    n = 6
    assert env.observation_space.shape == (5 * n,)
    assert np.array_equal(env.action_space.high, [150, 150, 150, 28, 28, 28])
    obs, info = env.reset(seed=1)
    assert info["sample"] is None and not env.randomize
    obs2, reward, terminated, truncated, _ = env.step(np.zeros(n))
    e = obs2[4 * n:]
    assert reward == pytest.approx(-env.dt * np.sum(e * e), rel=1e-15)
    assert not terminated and not truncated


def episode(env, seed, steps=300):
    obs, info = env.reset(seed=seed)
    out = [obs]
    n = env.n
    for _ in range(steps):
        q, qd, q_ref, qd_ref = (obs[k * n:(k + 1) * n] for k in range(4))
        obs, r, term, trunc, _ = env.step(-10.0 * (q - q_ref) - 5.0 * (qd - qd_ref))
        out.append(obs)
    return info["sample"], np.array(out)


def test_a_seeded_domain_randomised_episode_reproduces_exactly():
    env = ct.TrackingEnv(scenario_path("paper_sweep.toml"))
    assert env.randomize
    s1, a = episode(env, seed=7)
    s2, b = episode(ct.TrackingEnv(scenario_path("paper_sweep.toml")), seed=7)
    s3, c = episode(env, seed=8)
    assert s1 == s2 and np.array_equal(a, b)
    assert s3 != s1 and not np.array_equal(a, c)


def test_an_episode_lasts_the_scenario(scenarios_dir):
    env = ct.TrackingEnv(ct.loads(short("paper_sine.toml", 0.05), base_dir=scenarios_dir))
    env.reset(seed=0)
    for k in range(50):
        _, _, term, trunc, _ = env.step(np.zeros(2))
        assert trunc == (k == 49) and not term


def test_bad_environments():
    with pytest.raises(ct.ConfigError, match="no \\[sweep\\]"):
        ct.TrackingEnv(scenario_path("cobot_sine.toml"), randomize=True)
    with pytest.raises(ct.ConfigError):
        ct.TrackingEnv(42)


def test_bad_settings_and_actions_give_one_clear_error():
    with pytest.raises(ct.ConfigError, match="divergence_penalty"):
        ct.TrackingEnv(scenario_path("paper_sine.toml"), divergence_penalty=float("nan"))
    env = ct.TrackingEnv(scenario_path("paper_sine.toml"))
    env.reset(seed=0)
    for bad in (np.zeros(1), np.zeros(3), []):
        with pytest.raises(ct.StateError, match="the arm has 2 joints"):
            env.step(bad)
    with pytest.raises(ct.StateError, match="finite"):
        env.step(np.array([np.nan, 0.0]))
    env.step(np.zeros((2, 1)))
