"""Heading guidance and the heading loop's FMUs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import read_model_description

from cosim.catalog import CATALOG
from cosim.slave import initialize, open_slave
from fmus.common.errors import ModelInputError
from fmus.controllers.adrc import AdrcPitch
from fmus.controllers.heading_guidance import GuidanceParams, HeadingGuidanceLaw
from fmus.controllers.pid import PidPitch
from fmus.controllers.roles import role_interface

TURN = math.radians(20.0)


def fly_profile(guidance: HeadingGuidanceLaw, dt: float, t_end: float,
                command: float = TURN) -> tuple[np.ndarray, np.ndarray]:
    n = int(round(t_end / dt))
    psi = np.empty(n)
    for k in range(n):
        psi[k] = guidance.step(dt, heading_command=command, psi=0.0)
    return np.arange(1, n + 1) * dt, psi


@pytest.mark.parametrize("dt", [1e-3, 1e-2])
def test_profile_reaches_the_command_within_its_limits(dt: float) -> None:
    p = GuidanceParams()
    t, psi = fly_profile(HeadingGuidanceLaw(p), dt, 5.0)
    rate = np.diff(psi) / dt
    assert p.max_rate == pytest.approx(9.81 / 70.0)
    assert np.max(psi) <= TURN + 1e-12            # never past the command
    assert np.max(np.abs(rate)) <= p.max_rate * (1 + 1e-9)
    accel = np.abs(np.diff(rate)) / dt
    # within the acceleration limit but at the final stop on the command, where the rate
    # drops to zero from under two steps' worth once
    above = np.flatnonzero(accel > p.max_acceleration * (1 + 1e-6))
    assert above.size <= 1 and np.max(accel) <= 2.0 * p.max_acceleration
    assert above.size == 0 or psi[above[0] + 2] == pytest.approx(TURN, abs=1e-12)
    reached = t[np.argmax(psi >= TURN - 1e-9)]
    # the time-optimal profile: distance / rate limit + one build-up time
    expected = TURN / p.max_rate + p.turn_time
    assert reached == pytest.approx(expected, abs=0.05 + dt)


def test_profile_starts_where_the_vehicle_points_and_turns_both_ways() -> None:
    g = HeadingGuidanceLaw()
    first = g.step(1e-3, heading_command=-1.0, psi=0.3)
    assert first == pytest.approx(0.3, abs=1e-6)
    for _ in range(20000):
        g.step(1e-3, heading_command=-1.0, psi=0.3)
    assert g.psi_ref == pytest.approx(-1.0, abs=1e-9)


def test_profile_state_round_trip() -> None:
    a, b = HeadingGuidanceLaw(), HeadingGuidanceLaw()
    for _ in range(300):
        a.step(1e-3, heading_command=TURN, psi=0.0)
    b.set_state(a.get_state())
    assert [a.step(1e-3, heading_command=TURN, psi=0.0) for _ in range(5)] == \
        [b.step(1e-3, heading_command=TURN, psi=0.0) for _ in range(5)]


def test_profile_refuses_bad_parameters_and_inputs() -> None:
    with pytest.raises(ModelInputError, match="max_lateral_acceleration"):
        GuidanceParams(max_lateral_acceleration=0.0)
    with pytest.raises(ModelInputError, match="heading_command"):
        HeadingGuidanceLaw().step(1e-3, heading_command=math.nan, psi=0.0)


@pytest.mark.parametrize("item", [s for s in CATALOG if s.role in ("heading", "guidance")],
                         ids=lambda s: s.name)
def test_every_heading_fmu_has_its_role_interface(fmu_dir, item) -> None:
    md = read_model_description(str(fmu_dir / f"{item.name}.fmu"))
    names_in = {v.name for v in md.modelVariables if v.causality == "input"}
    names_out = {v.name for v in md.modelVariables if v.causality == "output"}
    inputs, outputs = role_interface(item.role)
    assert inputs <= names_in and outputs <= names_out


STEPS = [(1e-3, {"psi_ref": 0.2 * math.sin(0.1 * k), "psi": 0.01 * k ** 0.5,
                 "omega_y": 0.1 * math.cos(0.3 * k)}) for k in range(60)]


@pytest.mark.parametrize(("name", "cls"), [("HeadingADRC", AdrcPitch), ("HeadingPID", PidPitch)])
def test_heading_fmus_are_the_angle_laws_on_the_yaw_channel(fmu_dir, name, cls) -> None:
    plain = cls()
    slave = open_slave(fmu_dir / f"{name}.fmu")
    try:
        initialize(slave)
        t = 0.0
        for dt, inputs in STEPS:
            slave.set(inputs)
            slave.fmu.doStep(t, dt)
            t += dt
            plain.step(dt, theta_ref=inputs["psi_ref"], theta=inputs["psi"],
                       omega_z=inputs["omega_y"])
            assert slave.get("delta_v") == plain.signals()["delta_h"]
    finally:
        slave.free()


def test_guidance_fmu_is_the_profile(fmu_dir) -> None:
    plain = HeadingGuidanceLaw()
    slave = open_slave(fmu_dir / "HeadingGuidance.fmu")
    try:
        initialize(slave)
        t = 0.0
        for _ in range(200):
            slave.set({"heading_command": TURN, "psi": 0.0})
            slave.fmu.doStep(t, 1e-2)
            t += 1e-2
            plain.step(1e-2, heading_command=TURN, psi=0.0)
            assert slave.get("psi_ref") == plain.psi_ref
    finally:
        slave.free()
