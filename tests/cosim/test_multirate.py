"""The multi-rate default against every component at every 1e-4 s macro step.

depth-dqn-adrc's default (docs/master.md, Multi-rate): the Cavity and the Vehicle exchange
every 1e-4 s, the depth and pitch loops and the propulsion sample every 1 ms (step
multiple 10), the ventilation every 10 ms (100). Over the first second (the dive starts
and the stern first touches the cavity wall at 0.18 s) it stays within the bounds below of
the same system with every step multiple 1. The bounds are about twice the differences
measured over that second (2.3 mm, 0.19 mrad, 0.31 mm, 0.10 N s; docs/master.md has the
10 s figures) and, but for the depth, below those of the 1 ms step (4.7 mm, 2.0 mrad,
1.3 mm, 1.4 N s), so a loop sampled slower than documented fails them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.master import simulate
from cosim.system import load_system

STOP = 1.0
BOUNDS = {"vehicle.depth": 4e-3, "vehicle.attitude.theta": 5e-4,
          "cavity.cavity.length": 1e-3}
"""max |multi-rate - every step| over the run: m, rad, m"""
IMPULSE_BOUND = 0.5
"""N s: max difference of the planing impulse, the integral of |planing force| dt"""
PLANING = ("vehicle.planing.force.y", "vehicle.planing.force.z")


def _planing_impulse(result) -> np.ndarray:
    force = np.hypot(*(result[name] for name in PLANING))
    return np.concatenate([[0.0], np.cumsum(0.5 * (force[1:] + force[:-1])
                                            * np.diff(result.time))])


@pytest.fixture(scope="module")
def runs(fmu_dir: Path):
    # every 1e-4 s sample recorded, so that the impulse integrates what the Vehicle applied
    default = load_system("depth-dqn-adrc", fmu_dir=fmu_dir, stop_time=STOP,
                          output_interval=1e-4)
    every = load_system("depth-dqn-adrc", fmu_dir=fmu_dir, stop_time=STOP,
                        output_interval=1e-4)
    for comp in every.components.values():
        comp.step_multiple = 1
    return default, simulate(default, progress=False), simulate(every, progress=False)


def test_the_default_samples_as_documented(runs) -> None:
    system, _, _ = runs
    assert system.step == 1e-4
    multiples = {name: comp.step_multiple for name, comp in system.components.items()}
    assert multiples == {"vehicle": 1, "cavity": 1, "depth": 10, "pitch": 10, "speed": 10,
                         "ventilation": 100}


def test_multi_rate_stays_close_to_every_component_at_every_step(runs) -> None:
    _, multi, every = runs
    assert multi.ok and every.ok, (multi.status_line(), every.status_line())
    assert np.array_equal(multi.time, every.time)
    for name, bound in BOUNDS.items():
        difference = np.abs(multi[name] - every[name]).max()
        assert difference <= bound, (name, difference)
    # not void: the two runs differ, the vehicle dived and planed
    assert np.abs(multi["vehicle.attitude.theta"] - every["vehicle.attitude.theta"]).max() > 0
    assert multi["vehicle.depth"][-1] > 0.5
    impulse, reference = _planing_impulse(multi), _planing_impulse(every)
    assert reference[-1] > 10.0
    assert np.abs(impulse - reference).max() <= IMPULSE_BOUND
