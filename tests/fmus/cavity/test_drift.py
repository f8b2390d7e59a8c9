"""Which cavitator force drives the axis drift (CavityParams.drift_force)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.cavity.model import CavityModel, CavityParams, drift_force
from fmus.common.errors import ModelInputError
from fmus.common.frames import rotation_body_to_launch

from .helpers import inputs
from .test_stations import P_INF, V, _profile


@pytest.mark.parametrize("velocity, attitude, force", [
    ((70.0, 0.0, 0.0), (0.0, 0.04, 0.0), (-2000.0, 27.0, 0.0)),
    ((70.0, 3.0, -2.0), (0.3, -0.1, 0.2), (-1900.0, 40.0, -15.0)),
    ((55.0, -4.0, 1.0), (-0.2, 0.05, -0.4), (-800.0, -10.0, 60.0)),
])
def test_drift_force_is_the_part_normal_to_the_velocity(velocity: tuple, attitude: tuple,
                                                        force: tuple) -> None:
    v = np.array(velocity)
    f = rotation_body_to_launch(*attitude) @ np.array(force)
    normal = f - (f @ v) / (v @ v) * v
    assert drift_force("normal", velocity, attitude, force) == pytest.approx(normal[1:],
                                                                             abs=1e-9)
    side = rotation_body_to_launch(*attitude) @ np.array([0.0, force[1], force[2]])
    assert drift_force("side", velocity, attitude, force) == pytest.approx(side[1:], abs=1e-9)
    # along the velocity there is nothing left
    along = tuple((v / np.linalg.norm(v) * 1000.0).tolist())
    level = (0.0, 0.0, 0.0)
    assert drift_force("normal", velocity, level, along) == pytest.approx([0.0, 0.0], abs=1e-9)


def _pitched(form: str, theta: float) -> np.ndarray:
    """Offsets of the steady cavity of a cavitator pitched by theta flying level, whose
    force is its drag alone (along the body axis), seen from level stations."""
    model = CavityModel(CavityParams(drift_force=form))
    inp = inputs(speed=V, ambient_pressure_override=P_INF, use_pressure_override=True,
                 cavitator_force=np.array([-2000.0, 0.0, 0.0]),
                 attitude=np.array([0.0, theta, 0.0]))
    model.initialize(inp)
    inp.attitude = np.zeros(3)
    return model.station_geometry(inp).offset_y


def test_the_lift_of_a_pitched_cavitator_lifts_the_axis() -> None:
    """A pitched disk's drag has a component across its path, the lift sin(theta) F_x:
    with the "normal" form it throws the cavity axis up (the disk is pushed down), the
    "side" form sees no side force and only the buoyancy drift."""
    theta = 0.04
    ages = np.array(CavityParams().station_s) / V
    lift = math.sin(theta) * -2000.0
    tau, _, hy, _ = _profile(lift, 0.0)
    normal = _pitched("normal", theta)
    np.testing.assert_allclose(normal, np.interp(ages, tau, hy), rtol=1e-2)
    tau, _, hy0, _ = _profile(0.0, 0.0)
    side = _pitched("side", theta)
    np.testing.assert_allclose(side, np.interp(ages, tau, hy0), rtol=1e-2)
    assert np.all(normal > side)


def test_unknown_form_is_refused() -> None:
    with pytest.raises(ModelInputError, match="drift_force"):
        CavityParams(drift_force="lift")
