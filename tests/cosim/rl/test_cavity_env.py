"""The DQN environment: gymnasium API, determinism, starts, reward, termination, actions."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from cosim.rl.cavity_env import (  # noqa: E402
    FF_LEVELS,
    LEVELS,
    CavityLengthEnv,
    step_reward,
)
from cosim.rl.episodes import Scenario  # noqa: E402
from fmus.cavity.model import CavityParams, steady_ventilation_for_length  # noqa: E402
from fmus.cavity.steady import steady_length_for_mass_flow  # noqa: E402
from fmus.controllers.ventilation import steady_ventilation_flow  # noqa: E402

POLICY = Path(__file__).parents[3] / "fmus/controllers/data/dqn_policy.npz"


@pytest.fixture(scope="module")
def env():
    return CavityLengthEnv(scenario="wide")


@pytest.fixture(scope="module")
def paper_env():
    return CavityLengthEnv(scenario="paper")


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
        warnings.simplefilter("ignore")  # the missing spec warns
        check_env(CavityLengthEnv(scenario="wide"), skip_render_check=True)
        check_env(CavityLengthEnv(features="state", level_mode="absolute"),
                  skip_render_check=True)


def test_deterministic_under_a_seed(env):
    actions = [4, 5, 3, 4, 6, 4, 3, 4]
    first = _rollout(env, 7, actions)
    _rollout(env, 8, actions)
    again = _rollout(env, 7, actions)
    assert len(first) == len(again)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)
    other = _rollout(env, 8, actions)
    assert not np.array_equal(first[0], other[0])


def test_paper_start_is_steady_at_the_reference(paper_env):
    obs, info = paper_env.reset(seed=0, options={"speed": 70.0, "depth": 10.0,
                                                 "depth_rate": 0.0})
    assert info["length"] == pytest.approx(1.8, abs=0.01)
    assert obs[2] == pytest.approx(0.0, abs=0.03)
    np.testing.assert_allclose(obs[:2], [(10.0 - 12.5) / 12.5, 0.0], atol=1e-6)
    np.testing.assert_array_equal(obs[3:], 0.0)  # no previous decision: rates 0
    assert info["mass_flow"] == pytest.approx(
        steady_ventilation_for_length(1.8, 10.0, 70.0, paper_env.cavity_params))
    assert not info["scenario"].disturbed


def test_natural_and_drawn_starts(env):
    prm = env.cavity_params
    _, info = env.reset(options={"scenario": Scenario(speed=70.0, depth=5.0,
                                                      start="natural")})
    assert info["mass_flow"] == 0.0
    assert info["length"] == pytest.approx(steady_length_for_mass_flow(0.0, 5.0, 70.0, prm),
                                           abs=0.01)
    _, info = env.reset(options={"scenario": Scenario(speed=70.0, depth=5.0, start="length",
                                                      start_length=2.3)})
    assert info["length"] == pytest.approx(2.3, abs=0.02)
    # deep and slow the natural cavity is shorter than the body: the start is 1.0 m instead
    _, info = env.reset(options={"scenario": Scenario(speed=55.0, depth=15.0,
                                                      start="natural")})
    assert info["length"] == pytest.approx(1.0, abs=0.02)


def test_wide_scenarios_cover_starts_envelope_and_disturbances(env):
    scenarios = [env.reset(seed=s)[1]["scenario"] for s in range(300)]
    speeds = np.array([s.speed for s in scenarios])
    depths = np.array([s.depth for s in scenarios])
    assert 55 <= speeds.min() < 57 and 83 < speeds.max() <= 85
    assert 0 <= depths.min() < 1 and 19 < depths.max() <= 20
    starts = {k: sum(s.start == k for s in scenarios) for k in ("natural", "reference",
                                                                  "length")}
    assert all(n > 50 for n in starts.values()), starts
    sines = [s for s in scenarios if s.speed_omega > 0]
    steps = [s for s in scenarios if math.isfinite(s.step_time)]
    assert 100 < len(sines) < 200 and 40 < len(steps) < 110
    # wider than Eq. 59 (5 m/s, 20 kPa, 3 rad/s)
    assert max(s.speed_amplitude for s in sines) > 7.0
    assert max(s.pressure_amplitude for s in sines) > 25e3
    assert min(s.speed_omega for s in sines) < 1.5 and max(s.speed_omega for s in sines) > 5.5


def test_disturbances_reach_the_cavity_and_the_observation(env):
    s = Scenario(speed=70.0, depth=5.0, start="reference", speed_amplitude=5.0,
                 speed_omega=3.0, pressure_amplitude=20e3, pressure_omega=3.0)
    env.reset(options={"scenario": s})
    for _ in range(10):
        *_, info = env.step(4)
    t = info["time"]
    assert t == pytest.approx(0.5)
    assert info["speed"] == pytest.approx(70.0 + 5.0 * math.sin(1.5))
    assert info["sensed_depth"] == pytest.approx(5.0 + 20e3 * math.sin(1.5) / 9810.0,
                                                 rel=1e-3)
    assert env.model.ambient_pressure == pytest.approx(
        101000.0 + 9810.0 * 5.0 + 20e3 * math.sin(3.0 * (t - 0.0025)), rel=1e-3)


def test_feedforward_actions_scale_the_steady_flow(env):
    _, info = env.reset(options={"scenario": Scenario(speed=70.0, depth=10.0)})
    ff = steady_ventilation_flow(10.0, 70.0, 1.8)
    for action, factor in enumerate(FF_LEVELS):
        assert env.flow_of(action) == pytest.approx(factor * ff)
    *_, info = env.step(6)
    assert info["mass_flow"] == pytest.approx(2.0 * ff, rel=1e-3)


def test_observation_is_the_policy_s(env):
    """The env's observation is what DqnPolicy.normalise computes from the raw inputs."""
    from fmus.controllers.dqn_policy import DqnPolicy

    policy = DqnPolicy(layers=(), obs_offset=env.obs_offset, obs_scale=env.obs_scale,
                       levels=env.levels, decision_interval=0.05, length_ref=1.8,
                       features="state_rates", level_mode="feedforward")
    obs, info = env.reset(seed=3)
    previous = None
    for action in (4, 6, 3):
        raw = (info["sensed_depth"], info["speed"], info["length"])
        expected = policy.normalise(*raw, previous, 0.05)
        np.testing.assert_allclose(obs, expected.astype(np.float32), rtol=1e-6, atol=1e-6)
        previous = raw
        obs, *_, info = env.step(action)


def test_reward_formula_and_bounds():
    assert step_reward(1.8, 1.8, 0.05) == pytest.approx(1.0)
    assert step_reward(1.98, 1.8, 0.05) == pytest.approx(0.0)
    assert step_reward(1.62, 1.8, 0.05) == pytest.approx(0.0)
    assert step_reward(2.16, 1.8, 0.05) == pytest.approx(-1.0)
    assert 100 * step_reward(1.8, 1.8, 0.05) == pytest.approx(100.0)  # the episode maximum


def test_reward_is_the_formula_of_the_new_length(paper_env):
    paper_env.reset(seed=0, options={"speed": 70.0, "depth": 5.0, "depth_rate": 0.0})
    _, reward, terminated, truncated, info = paper_env.step(4)
    assert reward == pytest.approx(20 * (1 - 10 * abs(info["length"] - 1.8) / 1.8) * 0.05)
    assert reward <= 1.0 and not terminated and not truncated


def test_too_long_cavity_terminates(paper_env):
    # 8 times the steady flow blows the cavity past 1.2 L_ref within a few decisions
    paper_env.reset(seed=0, options={"speed": 70.0, "depth": 2.0, "depth_rate": 0.0})
    steps, terminated = 0, False
    while not terminated and steps < 40:
        _, reward, terminated, truncated, info = paper_env.step(8)
        steps += 1
    assert terminated and not truncated and steps < 20
    assert info["length"] > 1.2 * 1.8 and reward < -1.0


def test_too_short_cavity_terminates(paper_env):
    paper_env.reset(seed=0, options={"speed": 70.0, "depth": 10.0, "depth_rate": 0.0})
    for _ in range(100):
        _, _, terminated, truncated, info = paper_env.step(0)
        if terminated:
            break
    assert terminated and info["length"] < 0.8 * 1.8


def test_a_start_outside_the_band_is_not_ended_for_it(env):
    env.reset(options={"scenario": Scenario(speed=70.0, depth=5.0, start="natural")})
    flags = [env.step(4)[2] for _ in range(10)]  # the steady flow grows it only slowly
    assert not any(flags)


def test_time_limit_truncates():
    short = CavityLengthEnv(episode_time=0.2, scenario="paper")
    short.reset(seed=0, options={"speed": 70.0, "depth": 10.0, "depth_rate": 0.0})
    flags = [short.step(4)[2:4] for _ in range(4)]
    assert flags == [(False, False)] * 3 + [(False, True)]


def test_depth_is_clipped(paper_env):
    paper_env.reset(seed=0, options={"speed": 80.0, "depth": 0.5, "depth_rate": -2.0})
    for _ in range(10):
        *_, info = paper_env.step(4)
    assert info["depth"] == 0.0
    paper_env.reset(seed=0, options={"speed": 80.0, "depth": 24.5, "depth_rate": 2.0})
    for _ in range(10):
        *_, info = paper_env.step(4)
    assert info["depth"] == 25.0


def test_absolute_levels_bracket_the_steady_flow_over_the_envelope():
    params = CavityParams()
    need = [steady_ventilation_for_length(1.8, d, v, params)
            for d in np.linspace(0, 25, 11) for v in np.linspace(55, 85, 7)]
    assert LEVELS[0] <= min(need) and max(need) <= LEVELS[-1]
    ratios = LEVELS[2:] / LEVELS[1:-1]
    np.testing.assert_allclose(ratios, ratios[0])  # log-spaced above 0
    env = CavityLengthEnv(level_mode="absolute", features="state", scenario="paper")
    assert env.action_space.n == 6 and env.observation_space.shape == (3,)


def test_bad_config_is_refused():
    with pytest.raises(ValueError, match="integer"):
        CavityLengthEnv(decision_interval=0.05, cavity_dt=3e-4)
    with pytest.raises(ValueError, match="scenario"):
        CavityLengthEnv(scenario="calm")
    with pytest.raises(ValueError, match="not in"):
        CavityLengthEnv().step(9)


def test_shipped_policy_holds_a_dive_and_grows_a_natural_cavity():
    from fmus.controllers.dqn_policy import DqnPolicy

    policy = DqnPolicy.load(POLICY)
    assert policy.features == "state_rates" and policy.level_mode == "feedforward"
    env = CavityLengthEnv(decision_interval=policy.decision_interval, scenario="wide")
    for scenario in (Scenario(speed=70.0, depth=8.0, depth_rate=1.0),
                     Scenario(speed=70.0, depth=5.0, start="natural")):
        obs, _ = env.reset(options={"scenario": scenario})
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(
                int(np.argmax(policy.q_values(obs))))
            total += reward
            done = terminated or truncated
        assert truncated and abs(info["length"] - 1.8) < 0.1 * 1.8
        if scenario.start == "reference":
            assert total > 85.0


def test_eq59_runs_a_controller_and_a_function():
    from cosim.rl.eq59 import run_eq59

    res = run_eq59(lambda dt, depth, speed, length, ref: 3e-3, duration=0.5, cavity_dt=5e-4,
                   transient=0.2)
    assert res["time"].shape == res["length"].shape == (500,)
    assert res["speed"][0] == 70.0 and res["pressure"][0] == 120000.0
    assert res["depth"].max() == pytest.approx((140000 - 101000) / 9810, abs=0.05)
    window = res["time"] >= 0.2
    assert res["max_deviation"] == pytest.approx(np.abs(res["length"][window] - 1.8).max())
