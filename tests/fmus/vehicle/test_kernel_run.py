"""A closed-loop co-simulation through the built FMUs with the compiled kernels and with
SUPERCAV_KERNELS=numpy (which the FMUs read when instantiated): the same flight.

The per-step differences are rounding, bounded in tests/fmus/vehicle/test_kernel.py by
1e-12 of the state's scale per step. The depth and pitch loops are stable, so over the
run's n = 2e3 internal steps they add up to at most about n * 1e-12 = 2e-9 of that scale
(position: the 14 m travelled; quaternion: 1), before the controllers' damping: depth
within 1e-6 m and pitch within 1e-7 rad. The planing impulse integrates the contact
force, whose switching times move with the state; it is held to 1e-6 relative. A wrong
term in either code moves all three by orders of magnitude more. (Measured on the
machine these were written on: depth 7e-15 m, pitch 3e-15 rad, impulse 8e-14 relative
over 1 s of this run, 1e-13 relative impulse over 0.2 s.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.master import simulate
from cosim.system import load_system
from fmus.common import native
from fmus.vehicle.model import KERNEL_NAME, KERNEL_SOURCES

pytestmark = pytest.mark.skipif(
    native.library(KERNEL_NAME, KERNEL_SOURCES) is None,
    reason=f"compiled vehicle kernel unavailable: {native.reason(KERNEL_NAME)}")

STOP = 0.2  # s of the depth step with ventilation control (the tail planes throughout)


def _run(fmu_dir: Path) -> dict[str, np.ndarray]:
    system = load_system("depth-dqn-adrc", fmu_dir=fmu_dir, stop_time=STOP)
    result = simulate(system, progress=False)
    assert result.ok, result.status_line()
    return {name: np.asarray(result[name], dtype=float)
            for name in ("time", "vehicle.depth", "vehicle.attitude.theta",
                         "vehicle.planing.force.y", "vehicle.planing.force.z")}


def test_depth_step_runs_alike_compiled_and_numpy(fmu_dir: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    fast = _run(fmu_dir)
    monkeypatch.setenv(native.MODE_ENV, "numpy")
    slow = _run(fmu_dir)
    assert np.array_equal(fast["time"], slow["time"])
    t = fast["time"]
    for name, tolerance in (("vehicle.depth", 1e-6), ("vehicle.attitude.theta", 1e-7)):
        assert np.abs(fast[name] - slow[name]).max() <= tolerance, name

    def impulse(run: dict[str, np.ndarray]) -> float:
        magnitude = np.hypot(run["vehicle.planing.force.y"], run["vehicle.planing.force.z"])
        return float(np.sum(0.5 * (magnitude[1:] + magnitude[:-1]) * np.diff(t)))

    reference = impulse(slow)
    assert reference > 1.0  # N s: the tail planed in this run (about 2.6)
    assert abs(impulse(fast) - reference) <= 1e-6 * reference
