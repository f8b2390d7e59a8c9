"""DQN training smoke test: a tiny budget writes every output and a loadable policy."""

from __future__ import annotations

import csv

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("gymnasium")

from cosim.rl.train_dqn import linear_schedule, main  # noqa: E402
from fmus.controllers.dqn_policy import DqnPolicy  # noqa: E402

TINY = ["--episodes", "3", "--total-time", "0.3", "--test-episodes", "2",
        "--learning-starts", "4", "--batch-size", "8", "--no-progress", "--seed", "3"]


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_tiny_training_writes_everything(tmp_path, capsys):
    out = tmp_path / "run"
    export = tmp_path / "exported" / "dqn_policy.npz"
    assert main([*TINY, "--out", str(out), "--export", str(export)]) == 0
    printed = capsys.readouterr().out
    assert "test (2 greedy episodes): mean" in printed
    for name in ("training_curve.csv", "training_curve.png", "test_rewards.csv",
                 "test_rewards.png", "dqn_policy.npz"):
        assert (out / name).stat().st_size > 0, name
    assert not list(out.glob("*.tmp"))  # the atomic writes cleaned up
    curve = _rows(out / "training_curve.csv")
    assert [int(r["episode"]) for r in curve] == [1, 2, 3]
    assert {"episode", "reward", "length", "epsilon"} <= set(curve[0])
    assert all(float(r["reward"]) <= 0.3 / 5.0 * 100.0 + 1e-9 for r in curve)
    assert len(_rows(out / "test_rewards.csv")) == 2

    policy = DqnPolicy.load(export)
    assert policy.layers[0].shape == (256, 6) and policy.n_actions == 9
    assert policy.features == "state_rates" and policy.level_mode == "feedforward"
    assert policy.decision_interval == 0.05 and policy.length_ref == 1.8
    meta = policy.metadata
    assert meta["seed"] == 3 and meta["episodes"] == 3 and len(meta["train_rewards"]) == 3
    assert len(meta["test_rewards"]) == 2 and meta["train_wall_time_s"] > 0
    np.testing.assert_array_equal(DqnPolicy.load(out / "dqn_policy.npz").layers[2],
                                  policy.layers[2])


def test_same_seed_same_training(tmp_path):
    for name in ("a", "b"):
        main([*TINY, "--episodes", "2", "--test-episodes", "1", "--out", str(tmp_path / name)])
    rows_a = _rows(tmp_path / "a" / "training_curve.csv")
    rows_b = _rows(tmp_path / "b" / "training_curve.csv")
    assert rows_a == rows_b
    w_a = DqnPolicy.load(tmp_path / "a" / "dqn_policy.npz").layers
    w_b = DqnPolicy.load(tmp_path / "b" / "dqn_policy.npz").layers
    for x, y in zip(w_a, w_b, strict=True):
        np.testing.assert_array_equal(x, y)


def test_epsilon_schedule():
    assert linear_schedule(1.0, 0.05, 500, 0) == 1.0
    assert linear_schedule(1.0, 0.05, 500, 250) == pytest.approx(0.525)
    assert linear_schedule(1.0, 0.05, 500, 500) == pytest.approx(0.05)
    assert linear_schedule(1.0, 0.05, 500, 900) == 0.05
