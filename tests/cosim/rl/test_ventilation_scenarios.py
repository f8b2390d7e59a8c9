"""The shipped DQN in the FMU scenarios of the ventilation loop alone (docs/dqn.md)."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.master import simulate


@pytest.fixture(scope="module")
def hold(fmu_dir):
    # at the 1 ms step: the ventilation still decides every 10 ms (docs/master.md)
    return simulate("cavity-hold-dqn", fmu_dir=fmu_dir, progress=False, stop_time=4.0,
                    step=1e-3)


def test_cavity_hold_grows_the_natural_cavity_and_holds_it(hold):
    r = hold
    assert r.ok, r.status_line()
    length = r.values["cavity.cavity.length"]
    flow = r.values["cavity.ventilation.mass_flow"]
    assert length[0] < 1.2  # the natural cavity at 5 m, 70 m/s (1.08 m)
    assert flow[0] == 0.0 and r.values["ventilation.dqn.action"][0] == -1
    m = r.metrics()
    assert m["cavity_settling_time_s"] is not None and m["cavity_settling_time_s"] <= 2.0
    assert m["cavity_length_max_dev_m"] <= 0.18


def test_eq59_with_the_fmus_stays_within_0_1_m(fmu_dir):
    r = simulate("dqn-eq59", fmu_dir=fmu_dir, progress=False, step=1e-3)
    assert r.ok, r.status_line()
    t, length = r.time, r.values["cavity.cavity.length"]
    # decided in initialisation mode: a non-zero first flow, the cavity built on it inside
    # the +-10 % band (1.68 m: the policy chooses half the steady flow for the reference)
    assert r.values["cavity.ventilation.mass_flow"][0] > 0.0
    assert abs(length[0] - 1.8) < 0.18
    assert np.abs(length[t >= 1.0] - 1.8).max() < 0.1
