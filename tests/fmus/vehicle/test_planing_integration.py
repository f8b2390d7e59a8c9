"""The planing force integrated over the wetted length (planing_integration "exact"):
continuous in the immersion, independent of its resolution, equal to the closed form."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import quad

from fmus.common.errors import ModelInputError, ModelValidityError
from fmus.vehicle.model import VehicleModel
from fmus.vehicle.params import VehicleInputs, VehicleParams

from .test_planing import RHO, _inclined

ALPHA, V, EPS = 0.01, 70.0, 0.03
S_B = math.pi * 0.05**2


def _closed_form(s_w: float) -> tuple[float, float]:
    """Steady planing of the inclined body first touching at s_w: force and moment."""
    h_t = math.tan(ALPHA) * (0.8 - s_w)
    force = RHO * S_B * V**2 * math.sin(ALPHA) * math.cos(ALPHA) * (1 - (EPS / (EPS + h_t))**2)

    def per_length(s: float) -> float:
        return 2 * RHO * S_B * V**2 * math.sin(ALPHA)**2 * EPS**2 / (
            EPS + math.tan(ALPHA) * (s - s_w))**3

    # quad asked for far more than the rel 1e-9 the tests compare with (its default is 1.5e-8)
    return force, quad(lambda s: (0.5 - s) * per_length(s), s_w, 0.8, epsabs=0.0,
                       epsrel=1e-13)[0]


@pytest.mark.parametrize("s_w", [0.45, 0.7, 0.7749, 0.7751, 0.7874, 0.7876, 0.799])
def test_twenty_stations_give_the_closed_form(s_w: float) -> None:
    """On the 20 default stations (the straight cavity's offset is linear in s, so the
    interpolation is exact) the integral over the wetted length is the closed form wherever
    the wetted edge lies: inside a section, just ahead of or behind its station."""
    m, _ = _inclined("paryshev", 20, ALPHA, s_w)
    force, moment = _closed_form(s_w)
    assert m.planing_force[1] == pytest.approx(force, rel=1e-9)
    assert m.planing_moment[2] == pytest.approx(moment, rel=1e-9)
    assert m.wetted_length == pytest.approx(0.8 - s_w, rel=1e-9)


def _sweep(integration: str) -> tuple[np.ndarray, np.ndarray]:
    # the wetted edge moves aft across station 20 (s = 0.7875) in steps of 10 um
    s_w = np.linspace(0.7870, 0.7880, 101)
    forces = []
    for s in s_w:
        m, _ = _inclined("paryshev", 20, ALPHA, float(s))
        if integration != "exact":
            m = _with(m, integration)
        forces.append(m.planing_force[1])
    return s_w, np.array(forces)


def _with(m: VehicleModel, integration: str) -> VehicleModel:
    other = VehicleModel(replace(m.params, planing_integration=integration))
    other.initialize()
    other.set_state(m.get_state())
    other.evaluate(VehicleInputs(0.0, 0.0, 0.0, *m.get_state()["stations"]))
    return other


def test_force_is_continuous_as_a_section_starts_to_wet() -> None:
    """Exact: the force changes by the force per unit length at the edge times the step
    (about 256 N/m x 10 um). Sections: the whole section switches on when its centre wets."""
    s_w, exact = _sweep("exact")
    per_length_at_edge = 2 * RHO * S_B * V**2 * math.sin(ALPHA)**2 / EPS
    step = s_w[1] - s_w[0]
    assert np.max(np.abs(np.diff(exact))) < 1.01 * per_length_at_edge * step
    _, sections = _sweep("sections")
    jump = np.max(np.abs(np.diff(sections)))
    assert jump > 0.9 * per_length_at_edge * 0.025  # a whole 25 mm section at once


def _curved_case(**params: object) -> VehicleModel:
    """A tilted, curved, rippled cavity wetting 13 of the 20 sections, the body moving
    and turning."""
    p = VehicleParams(initial_velocity=(68.0, 1.5, -0.7), initial_omega=(0.7, -1.1, 2.3),
                      initial_attitude=(0.2, -0.1, 0.3), **params)
    m = VehicleModel(p)
    m.initialize()
    st = np.asarray(p.station_s)
    m.evaluate(VehicleInputs(
        0.03, -0.02, 0.04, m.body_radius + 0.02 + 0.004 * np.sin(9 * st), 0.3 * np.cos(5 * st),
        0.01 + 0.2 * (st - st[0])**2, -0.004 + 0.03 * (st - 0.3)**2, 0.5 * np.sin(st),
        -0.3 * np.cos(2 * st)))
    return m


def test_halving_the_resolution_changes_nothing_that_matters() -> None:
    fine = _curved_case(planing_subsections=8)
    assert 5 < fine.wetted_sections < 20
    for n in (4, 2, 1):
        coarse = _curved_case(planing_subsections=n)
        assert coarse.planing_force == pytest.approx(fine.planing_force, rel=1e-5)
        assert coarse.planing_moment == pytest.approx(fine.planing_moment, rel=1e-5)
        # the wetted edges are roots of parabolas through three samples of h: a few nm
        assert coarse.wetted_length == pytest.approx(fine.wetted_length, rel=1e-6)
    # the midpoint rule over whole sections is a different, coarser answer
    sections = _curved_case(planing_integration="sections")
    assert abs(sections.planing_force[1] / fine.planing_force[1] - 1) > 0.03


def test_a_wetted_point_outside_the_interpolated_cavity_is_refused() -> None:
    """The stations are inside the cavity, but the aft half of section 20, extrapolated
    from stations 18-20, has the cavity narrower than the body where the body is wetted."""
    p = VehicleParams(gravity=0.0)
    m = VehicleModel(p)
    m.initialize()
    k = p.n_stations
    z = np.zeros(k)
    radius = np.full(k, 0.07)
    radius[-3:] = (0.06, 0.055, 0.0502)
    offset = np.full(k, 0.001)
    offset[-3:] = (0.009, 0.0055, 0.0012)
    with pytest.raises(ModelValidityError, match=r"section 20 .*interpolated"):
        m.evaluate(VehicleInputs(0.0, 0.0, 0.0, radius, z, offset, z, z, z))
    # the sections law sees only the stations, all inside
    s = VehicleModel(replace(p, planing_integration="sections"))
    s.initialize(VehicleInputs(0.0, 0.0, 0.0, radius, z, offset, z, z, z))


@pytest.mark.parametrize("bad", [0, -1, 2.5, True])
def test_bad_subsections(bad: object) -> None:
    with pytest.raises(ModelInputError, match="planing_subsections"):
        VehicleParams(planing_subsections=bad)
    with pytest.raises(ModelInputError, match="planing_integration"):
        VehicleParams(planing_integration="simpson")


def _smooth_cavity(k: int, integration: str, lift: float) -> VehicleModel:
    """A cavity whose radius, offsets and rates are smooth functions of s (curvatures like
    the real cavity's and more), sampled at k stations; lift moves its centre up by `lift`
    (0: only the tail wetted, 8 mm; 0.01: the whole afterbody)."""
    from fmus.vehicle.body import section_centres

    p = VehicleParams(station_s=section_centres(k), initial_velocity=(68.0, 1.5, -0.7),
                      initial_omega=(0.7, -1.1, 2.3), initial_attitude=(0.2, -0.1, 0.3),
                      planing_integration=integration)
    m = VehicleModel(p)
    m.initialize()
    s = np.asarray(p.station_s)
    m.evaluate(VehicleInputs(
        0.03, -0.02, 0.04,
        0.062 + 0.02 * (s - 0.3) - 0.035 * (s - 0.3)**2 + 0.004 * np.sin(3 * s),
        0.3 * np.cos(5 * s), lift + 0.004 + 0.05 * (s - 0.3)**2 + 0.002 * np.sin(4 * s),
        -0.003 + 0.02 * (s - 0.3)**2, 0.5 * np.sin(s), -0.3 * np.cos(2 * s)))
    return m


@pytest.mark.parametrize("lift", [0.0, 0.01])
def test_twenty_stations_resolve_a_smooth_cavity(lift: float) -> None:
    """The interpolation between the 20 stations against the same cavity sampled at 1000:
    within 0.2 %, and converging (40 stations: within 0.03 %). The midpoint law on 20
    stations misses a tail wetted less than half a section and is 0.5 % off on the whole
    afterbody."""
    ref = _smooth_cavity(1000, "exact", lift)
    assert ref.wetted_length > 0.005
    errors = []
    for k in (20, 40):
        m = _smooth_cavity(k, "exact", lift)
        scale = np.abs(ref.planing_force).max()
        errors.append(np.abs(m.planing_force - ref.planing_force).max() / scale)
        assert np.abs(m.planing_moment - ref.planing_moment).max() < 2e-3 * np.abs(
            ref.planing_moment).max()
    assert errors[0] < 2e-3 and errors[1] < 0.5 * errors[0]
    sections = _smooth_cavity(20, "sections", lift)
    off = np.abs(sections.planing_force - ref.planing_force).max() / scale
    assert off > 2.0 * errors[0]
