"""The DQN environment: gymnasium API, determinism, reward, termination, levels."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from cosim.rl.cavity_env import (  # noqa: E402
    LEVELS,
    CavityLengthEnv,
    step_reward,
)
from fmus.cavity.model import CavityParams, steady_ventilation_for_length  # noqa: E402


@pytest.fixture(scope="module")
def env():
    return CavityLengthEnv()


def _rollout(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        out.append(np.append(obs, reward))
        if terminated or truncated:
            break
    return out


def test_passes_the_gymnasium_checker():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the unbounded length and the missing spec warn
        check_env(CavityLengthEnv(), skip_render_check=True)


def test_deterministic_under_a_seed(env):
    actions = [3, 2, 3, 4, 1, 3, 3, 2]
    first = _rollout(env, 7, actions)
    _rollout(env, 8, actions)
    again = _rollout(env, 7, actions)
    assert len(first) == len(again)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)
    other = _rollout(env, 8, actions)
    assert not np.array_equal(first[0], other[0])


def test_initial_state_is_steady_at_the_reference(env):
    obs, info = env.reset(seed=0, options={"speed": 70.0, "depth": 10.0, "depth_rate": 0.0})
    assert info["length"] == pytest.approx(1.8, abs=0.01)
    assert obs[2] == pytest.approx(0.0, abs=0.03)
    np.testing.assert_allclose(obs[:2], [(10.0 - 12.5) / 12.5, 0.0], atol=1e-6)
    assert info["mass_flow"] == pytest.approx(
        steady_ventilation_for_length(1.8, 10.0, 70.0, env.cavity_params))


def test_scenarios_cover_the_envelope(env):
    starts = [env.reset(seed=s)[1] for s in range(200)]
    speeds = np.array([s["speed"] for s in starts])
    depths = np.array([s["depth"] for s in starts])
    rates = np.array([s["depth_rate"] for s in starts])
    assert 55 <= speeds.min() < 57 and 83 < speeds.max() <= 85
    assert 0 <= depths.min() < 1 and 19 < depths.max() <= 20
    assert -2 <= rates.min() < -1.8 and 1.8 < rates.max() <= 2


def test_reward_formula_and_bounds():
    assert step_reward(1.8, 1.8, 0.05) == pytest.approx(1.0)
    assert step_reward(1.98, 1.8, 0.05) == pytest.approx(0.0)
    assert step_reward(1.62, 1.8, 0.05) == pytest.approx(0.0)
    assert step_reward(2.16, 1.8, 0.05) == pytest.approx(-1.0)
    assert 100 * step_reward(1.8, 1.8, 0.05) == pytest.approx(100.0)  # the episode maximum


def test_reward_is_the_formula_of_the_new_length(env):
    env.reset(seed=0, options={"speed": 70.0, "depth": 5.0, "depth_rate": 0.0})
    _, reward, terminated, truncated, info = env.step(2)
    assert reward == pytest.approx(20 * (1 - 10 * abs(info["length"] - 1.8) / 1.8) * 0.05)
    assert reward <= 1.0 and not terminated and not truncated


def test_too_long_cavity_terminates(env):
    # 400 g/s at 2 m blows the cavity far past 1.2 L_ref within a few decisions
    env.reset(seed=0, options={"speed": 70.0, "depth": 2.0, "depth_rate": 0.0})
    steps = 0
    terminated = False
    while not terminated and steps < 40:
        _, reward, terminated, truncated, info = env.step(5)
        steps += 1
    assert terminated and not truncated and steps < 20
    assert info["length"] > 1.2 * 1.8 and reward < -1.0


def test_too_short_cavity_terminates(env):
    env.reset(seed=0, options={"speed": 70.0, "depth": 10.0, "depth_rate": 0.0})
    for _ in range(100):
        _, _, terminated, truncated, info = env.step(0)
        if terminated:
            break
    assert terminated and info["length"] < 0.8 * 1.8


def test_time_limit_truncates():
    short = CavityLengthEnv(episode_time=0.2)
    short.reset(seed=0, options={"speed": 70.0, "depth": 10.0, "depth_rate": 0.0})
    flags = [short.step(3)[2:4] for _ in range(4)]
    assert flags == [(False, False)] * 3 + [(False, True)]


def test_depth_is_clipped(env):
    env.reset(seed=0, options={"speed": 80.0, "depth": 0.5, "depth_rate": -2.0})
    for _ in range(10):
        *_, info = env.step(1)
    assert info["depth"] == 0.0
    env.reset(seed=0, options={"speed": 80.0, "depth": 24.5, "depth_rate": 2.0})
    for _ in range(10):
        *_, info = env.step(4)
    assert info["depth"] == 25.0


def test_levels_bracket_the_steady_flow_over_the_envelope():
    params = CavityParams()
    need = [steady_ventilation_for_length(1.8, d, v, params)
            for d in np.linspace(0, 25, 11) for v in np.linspace(55, 85, 7)]
    assert LEVELS[0] <= min(need) and max(need) <= LEVELS[-1]
    ratios = LEVELS[2:] / LEVELS[1:-1]
    np.testing.assert_allclose(ratios, ratios[0])  # log-spaced above 0


def test_bad_config_is_refused():
    with pytest.raises(ValueError, match="integer multiple"):
        CavityLengthEnv(decision_interval=0.05, cavity_dt=3e-4)
    with pytest.raises(ValueError, match="not in"):
        CavityLengthEnv().step(6)


def test_shipped_policy_holds_a_dive():
    from fmus.controllers.dqn_policy import DqnPolicy

    policy = DqnPolicy.load(Path(__file__).parents[3] / "fmus/controllers/data/dqn_policy.npz")
    assert policy.metadata["episodes"] == 1000 and policy.layers[0].shape == (256, 3)
    env = CavityLengthEnv(decision_interval=policy.decision_interval)
    obs, _ = env.reset(seed=0, options={"speed": 70.0, "depth": 8.0, "depth_rate": 1.0})
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(
            int(np.argmax(policy.q_values(obs))))
        total += reward
        done = terminated or truncated
    assert truncated and total > 85.0


def test_eq59_runs_a_controller_and_a_function():
    from cosim.rl.eq59 import run_eq59

    res = run_eq59(lambda dt, depth, speed, length, ref: 3e-3, duration=0.5, cavity_dt=5e-4,
                   transient=0.2)
    assert res["time"].shape == res["length"].shape == (500,)
    assert res["speed"][0] == 70.0 and res["pressure"][0] == 120000.0
    assert res["depth"].max() == pytest.approx((140000 - 101000) / 9810, abs=0.05)
    window = res["time"] >= 0.2
    assert res["max_deviation"] == pytest.approx(np.abs(res["length"][window] - 1.8).max())
