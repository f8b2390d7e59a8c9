"""`supercav trim` and `supercav linearize` through the command line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np


def supercav(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "cosim", *args], capture_output=True,
                          text=True, timeout=300)


def test_trim_prints_a_table_and_json() -> None:
    table = supercav("trim", "--speed", "70", "--depth", "5", "--cavity-length", "1.8")
    assert table.returncode == 0, table.stderr
    assert "pitch theta = angle of attack" in table.stdout
    assert "thrust" in table.stdout
    data = json.loads(supercav("trim", "--json").stdout)
    assert data["speed_m_s"] == 70.0 and data["depth_m"] == 5.0
    assert abs(data["cavity_length_m"] - 1.8) < 1e-3
    assert max(abs(a) for a in data["residual_acceleration_m_s2"]) <= data["tolerance"]
    assert 0.02 < data["theta_rad"] < 0.08


def test_trim_says_when_there_is_none() -> None:
    run = supercav("trim", "--depth", "20", "--cavity-length", "0.7")
    assert run.returncode == 1
    assert "no steady level flight at 70 m/s, depth 20 m, cavity 0.7 m" in run.stderr
    assert "Traceback" not in run.stderr


def test_trim_refuses_an_unknown_parameter() -> None:
    run = supercav("trim", "--set", "vehicle.nope=1")
    assert run.returncode == 1 and "vehicle has no parameter 'nope'" in run.stderr


def test_linearize_writes_the_matrices(tmp_path: Path) -> None:
    out = tmp_path / "lin.npz"
    run = supercav("linearize", "--cavity", "frozen", "--out", str(out))
    assert run.returncode == 0, run.stderr
    assert "eigenvalue" in run.stdout and "wrote" in run.stdout
    with np.load(out) as data:
        assert data["A"].shape == (12, 12) and data["B"].shape == (12, 3)
        assert data["C"].shape == (12, 12) and data["D"].shape == (12, 3)
        assert list(data["inputs"]) == ["delta_h", "delta_v", "thrust"]
        assert str(data["cavity"]) == "frozen"
        np.testing.assert_allclose(np.sort_complex(data["eigenvalues"]),
                                   np.sort_complex(np.linalg.eigvals(data["A"])))


def test_trim_and_linearize_a_steady_turn() -> None:
    table = supercav("trim", "--lateral-acceleration", "9.81")
    assert table.returncode == 0, table.stderr
    assert "steady level turn" in table.stdout and "vertical rudder delta_v" in table.stdout
    data = json.loads(supercav("trim", "--turn-rate", "-0.1", "--json").stdout)
    assert data["turn_rate_rad_s"] == -0.1 and data["delta_v_rad"] < 0.0
    assert max(abs(a) for a in data["residual_acceleration_m_s2"]) <= data["tolerance"]
    lin = supercav("linearize", "--turn-rate", "0.14", "--cavity", "frozen")
    assert lin.returncode == 0, lin.stderr
    assert "linear model about the steady turn at 0.14 rad/s" in lin.stdout
    assert "eigenvalue" in lin.stdout
    both = supercav("trim", "--turn-rate", "0.1", "--lateral-acceleration", "5")
    assert both.returncode != 0 and "not allowed with" in both.stderr
