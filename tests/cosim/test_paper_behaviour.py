"""The coupled loop behaves as the paper describes (Sections 5.3 and 5.7), on the real FMUs.

These assert behaviour, not the paper's exact numbers: docs/results.md compares numbers.
"""

from __future__ import annotations

import numpy as np
import pytest

from cosim.master import simulate


@pytest.fixture(scope="module")
def uncontrolled(fmu_dir):
    return simulate("uncontrolled", fmu_dir=fmu_dir, progress=False)


def test_uncontrolled_run_diverges_as_in_the_paper(uncontrolled):
    """Fig. 11: sinking under gravity, a first stern contact with a positive normal planing
    force and a nose-down moment, the stern then slapping the other wall (negative force,
    nose-up moment) with growing force, and no recovery without control."""
    r = uncontrolled
    fy = r.values["vehicle.planing.force.y"]
    mz = r.values["vehicle.planing.moment.z"]
    depth = r.values["vehicle.depth"]
    theta = r.values["vehicle.attitude.theta"]
    wet = np.flatnonzero(np.abs(fy) > 1e-6)
    assert wet.size, "the stern never touched the cavity"
    first = wet[0]
    assert fy[first] > 0.0 and mz[first] < 0.0
    assert np.all(fy[:first] == 0.0) and np.all(theta[:first] == 0.0)  # ballistic phase
    nose_up = np.flatnonzero((fy < 0.0) & (mz > 0.0))
    assert nose_up.size and nose_up[0] > first
    assert abs(fy[nose_up]).max() > 10.0 * abs(fy[first])  # the planing force grows
    assert depth[-1] > depth[first] > 0.0  # it keeps sinking
    # it does not recover: the run ends where the planing law stops holding
    assert not r.ok
    assert "cavity" in r.message


@pytest.fixture(scope="module")
def main_job(fmu_dir):
    # at the 1 ms step (the controllers every step, the ventilation every 10th: within
    # millimetres of the 1e-4 s default, docs/master.md, tests/cosim/test_multirate.py),
    # a tenth of the default's macro steps
    return simulate("depth-dqn-adrc", fmu_dir=fmu_dir, progress=False, step=1e-3)


def test_main_job_holds_the_cavity_and_reaches_the_depth(main_job):
    """Section 5.7: DQN ventilation and ADRC pitch take the vehicle to 5 m while the cavity
    stays within +-10 % of 1.8 m."""
    r = main_job
    assert r.ok, r.status_line()
    t = r.time
    length = r.values["cavity.cavity.length"]
    after = t >= 1.0
    assert np.all(np.abs(length[after] - 1.8) <= 0.18)
    depth = r.values["vehicle.depth"]
    assert abs(depth[t >= 8.0] - 5.0).max() < 0.5
    assert np.abs(r.values["vehicle.attitude.theta"]).max() < 0.2
