"""The steady turn through the FMUs: the Vehicle and the Cavity started in the turn's trim,
rudders, thrust and injection held at their trim values, keep turning at its rate."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.master import simulate
from fmus.vehicle.trim import TrimCondition, solve_trim

from .test_trim_flight import SYSTEM

PITCH_LINE = '''"initial_attitude.theta" = {theta}'''
TURN = SYSTEM.replace(PITCH_LINE, PITCH_LINE + '''
"initial_attitude.psi" = {yaw}
"initial_velocity.z" = {w}
"initial_omega.x" = {p}
"initial_omega.y" = {q}''').replace('''[connections]''', '''[signals.yaw_rudder]
kind = "constant"
value = {delta_v}
unit = "rad"
targets = "vehicle.delta_v"
[connections]''').replace('''"cavity.cavity.length"]''', '''"cavity.cavity.length",
             "vehicle.omega.y", "vehicle.beta", "vehicle.alpha", "vehicle.attitude.phi",
             "vehicle.planing.force.z"]''')


def test_fmus_started_in_the_turn_keep_turning(fmu_dir: Path, tmp_path: Path) -> None:
    trim = solve_trim(TrimCondition.for_lateral_acceleration(70.0, 5.0, 9.81,
                                                             cavity_length=1.8))
    u, v, w = (repr(float(c)) for c in trim.body_velocity)
    p, q, _ = (repr(float(c)) for c in trim.omega)
    path = tmp_path / "turn-hold.toml"
    path.write_text(TURN.format(step=1e-3, y=-5.0, u=u, v=v, w=w, p=p, q=q,
                                theta=repr(trim.theta), yaw=repr(trim.yaw),
                                mdot=repr(trim.mass_flow), delta_h=repr(trim.delta_h),
                                delta_v=repr(trim.delta_v), thrust=repr(trim.thrust)))
    result = simulate(path, fmu_dir=fmu_dir, progress=False)
    assert result.ok, result.status_line()
    # the Cavity starts straight and bends onto the circle within one renewal (26 ms); that
    # kick rings the lightly damped pitch-yaw mode (14 rad/s, docs/vehicle.md section 8)
    # by a few per cent of the rate, about the trim's rate
    t = result.time
    q_body = float(trim.omega[1])
    rate = result["vehicle.omega.y"]
    assert float(np.mean(rate[t > 0.5])) == pytest.approx(q_body, rel=0.01)
    np.testing.assert_allclose(rate[t > 0.05], q_body, rtol=0.08)
    assert np.max(np.abs(result["vehicle.depth"] - 5.0)) < 1e-2
    assert np.max(np.abs(result["vehicle.beta"] - trim.beta)) < 1.5e-3
    assert np.max(np.abs(result["vehicle.alpha"] - trim.alpha)) < 1.5e-3
    assert np.max(np.abs(result["vehicle.attitude.phi"])) < 1e-3  # rolling at r sin(theta)
    assert np.max(np.abs(result["vehicle.speed"] - 70.0)) < 1e-2
    # the tail planes on the wall toward the turn's centre, steadily
    side = result["vehicle.planing.force.z"]
    assert np.max(side) < 0.0
    assert float(np.mean(side)) == pytest.approx(trim.planing_force[2], rel=0.05)
