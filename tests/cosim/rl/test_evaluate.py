"""The held-out evaluation: scenarios, feasibility, episode figures, the CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from cosim.rl.episodes import Scenario, feasibility
from cosim.rl.evaluate import held_out_scenarios, pi_rival, run_episode
from fmus.cavity.params import CavityParams
from fmus.controllers.ventilation import ConstantVentilation

PARAMS = CavityParams(dt=5e-4)


def test_held_out_set_is_seeded_and_differs_from_training():
    a, b = held_out_scenarios(5, seed=20000), held_out_scenarios(5, seed=20000)
    assert a == b
    assert held_out_scenarios(5, seed=1) != a  # training's first seed draws another set


def test_feasibility_tells_the_two_limits_apart():
    assert feasibility(Scenario(speed=70.0, depth=5.0), PARAMS, duration=5.0)["feasible"]
    deep_slow = feasibility(Scenario(speed=55.0, depth=18.0), PARAMS, duration=5.0)
    assert not deep_slow["feasible"] and "pulsation" in deep_slow["reason"]
    assert deep_slow["max_sigma_ratio"] > 2.645
    shallow_fast = feasibility(Scenario(speed=84.0, depth=0.5), PARAMS, duration=5.0)
    assert not shallow_fast["feasible"] and "too long" in shallow_fast["reason"]
    assert shallow_fast["max_natural_length"] > 1.8


def test_episode_figures():
    scenario = Scenario(speed=70.0, depth=5.0, start="reference")
    res = run_episode(pi_rival(), scenario, params=PARAMS, duration=1.5)
    assert res["time"].shape == (151,) and not res["ended_early"]
    window = res["time"] >= 1.0
    error = np.abs(res["length"][window] - 1.8)
    assert res["max_abs_error"] == pytest.approx(error.max())
    assert res["fraction_within"] == pytest.approx(np.mean(error <= 0.18))
    assert res["fraction_within"] == 1.0
    # the paper's reward over 30 decisions, each at most 1
    assert 25.0 < res["paper_reward"] <= 30.0
    # no air at 20 m: the cavity shrinks below the body, the episode ends early
    res = run_episode(ConstantVentilation(0.0), Scenario(speed=60.0, depth=20.0),
                      params=PARAMS, duration=3.0)
    assert res["ended_early"] and "shorter than the body" in res["end_reason"]
    assert res["fraction_within"] == 0.0


def test_cli_prints_the_table_and_json():
    cmd = [sys.executable, "-m", "cosim", "eval-ventilation", "--episodes", "2",
           "--duration", "1.2"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=True).stdout
    assert "| scenarios | controller |" in out and "PI + feed-forward" in out
    assert "seed 20000" in out
    out = subprocess.run([*cmd, "--json", "--seed", "5"], capture_output=True, text=True,
                         timeout=300, check=True).stdout
    report = json.loads(out)
    assert report["seed"] == 5 and len(report["rows"]) == 2
    assert set(report["summary"]["all"]) == {"DQN", "PI + feed-forward"}
    assert report["summary"]["all"]["DQN"]["episodes"] == 2
    bad = subprocess.run([sys.executable, "-m", "cosim", "eval-ventilation", "--policy",
                          "/nonexistent/p.npz", "--episodes", "1"], capture_output=True,
                         text=True, timeout=300)
    assert bad.returncode != 0 and "does not exist" in bad.stderr
