"""The compiled kernels inside the FMUs: the run of the numpy code, to rounding.

The unit tests (tests/fmus/cavity/test_kernel.py, tests/fmus/vehicle/test_compiled.py)
compare the models step by step; this compares whole co-simulations through the built
FMUs, once with the kernels the FMUs bundle and once with SUPERCAV_KERNELS=numpy, which the
FMUs read when they are instantiated. The kernels agree with the numpy code to rounding in
each step, and these closed loops are stable over the runs below, so every recorded signal
agrees to RUN_RTOL of its own scale (its largest magnitude over the run)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.master import simulate
from cosim.slave import initialize, open_slave
from cosim.system import load_system
from fmus.cavity import compiled
from fmus.common import native

pytestmark = pytest.mark.skipif(compiled.library() is None,
                                reason=f"no compiled kernels: {native.reason('cavity')}")

RUN_RTOL = 1e-7
NUMPY_NOTICES = ("Cavity: running the numpy code", "Vehicle: integrating with the Python")


def _run(fmu_dir: Path, scenario: str, stop: float, step: float | None = None):
    system = load_system(scenario, fmu_dir=fmu_dir, stop_time=stop, step=step)
    result = simulate(system, progress=False)
    assert result.ok, result.status_line()
    return result


def _notices(fmu_dir: Path) -> list[str]:
    """What the physics FMUs log about their kernels when they are set up."""
    found = []
    for name in ("Cavity", "Vehicle"):
        slave = open_slave(fmu_dir / f"{name}.fmu")
        try:
            initialize(slave)
            found += [text for _, text in slave.messages if text.startswith(NUMPY_NOTICES)]
        finally:
            slave.free()
    return found


def test_the_fmus_say_when_they_run_the_numpy_code(
        fmu_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert _notices(fmu_dir) == []
    monkeypatch.setenv(native.MODE_ENV, "numpy")
    notices = _notices(fmu_dir)
    assert len(notices) == 2 and all("SUPERCAV_KERNELS=numpy" in n for n in notices)


# at 1e-3 s the physics FMUs sub-step each communication step (ten internal steps); at
# 1e-4 s, the scenarios' default, they take one
@pytest.mark.parametrize(("scenario", "stop", "step"), [
    ("depth-dqn-adrc", 0.4, 1e-3),
    ("depth-dqn-adrc", 0.05, 1e-4),
    ("pitch-adrc-sine", 0.3, 1e-3),
])
def test_fmu_runs_agree_with_and_without_the_kernels(
        fmu_dir: Path, monkeypatch: pytest.MonkeyPatch, scenario: str, stop: float,
        step: float | None) -> None:
    fast = _run(fmu_dir, scenario, stop, step)
    monkeypatch.setenv(native.MODE_ENV, "numpy")
    slow = _run(fmu_dir, scenario, stop, step)
    assert fast.names == slow.names
    for name in fast.names:
        a, b = np.asarray(slow[name], dtype=float), np.asarray(fast[name], dtype=float)
        scale = float(np.nanmax(np.abs(a), initial=0.0))
        np.testing.assert_allclose(b, a, rtol=RUN_RTOL, atol=RUN_RTOL * scale, equal_nan=True,
                                   err_msg=name)
