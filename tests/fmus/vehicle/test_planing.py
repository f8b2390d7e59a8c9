"""Planing force: Paryshev's section formulas, their signs and frames, and the steady limit."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import quad

from fmus.vehicle import planing as pl
from fmus.vehicle.attitude import quat_from_euler, quat_to_rotation
from fmus.vehicle.body import section_centres
from fmus.vehicle.model import VehicleModel
from fmus.vehicle.params import VehicleInputs, VehicleParams
from fmus.vehicle.synthetic import straight_cavity_inputs

RHO = 1000.0


def test_added_masses_at_reference_angles() -> None:
    k_y, k_z, k_r = pl.added_mass_coefficients(np.array([0.0, math.pi / 2, math.pi]))
    assert k_y == pytest.approx([0.0, 0.75, 1.0], abs=1e-15)
    assert k_z == pytest.approx([0.0, 0.25, 1.0], abs=1e-15)
    assert k_r == pytest.approx([0.0, 1.0, 2.0], abs=1e-15)


def test_immersion_angle_of_geometry() -> None:
    eps = np.array([0.03, 0.03, 0.03])
    h = np.array([0.0, 0.03, 1e15])  # pi - B ~ 2 sqrt(eps/h)
    b = np.arccos(pl.cos_immersion_angle(eps, h))
    assert b == pytest.approx([0.0, math.pi / 2, math.pi], abs=1e-6)


@pytest.mark.parametrize("eps, h, v_n, v_r", [
    (0.03, 0.004, 0.7, 0.0),
    (0.03, 0.004, -0.4, 0.9),
    (0.01, 0.05, 1.3, -0.2),
    (0.02, 0.02, 0.0, 0.5),
])
def test_immersion_angle_rate_matches_finite_difference(eps: float, h: float, v_n: float,
                                                         v_r: float) -> None:
    # d eps/dt = -V_R, dh/dt = V_R + V_n
    def angle(t: float) -> float:
        e, hh = eps - v_r * t, h + (v_r + v_n) * t
        return math.acos((e - hh) / (e + hh))

    dt = 1e-7
    fd = (angle(dt) - angle(-dt)) / (2 * dt)
    got = float(pl.immersion_angle_rate(np.array(eps), np.array(h), np.array(v_n),
                                        np.array(v_r)))
    assert got == pytest.approx(fd, rel=1e-6, abs=1e-9)
    # the form the force uses: d sin^2(B/2)/dt = sin(B) dB/dt / 2 = (eps V_n + V_R l)/l^2
    l_bc = eps + h
    b = math.acos((eps - h) / l_bc)
    assert math.sin(b) * got / 2 == pytest.approx((eps * v_n + v_r * l_bc) / l_bc**2,
                                                   rel=1e-12)


def _section(yhat_angle: float, v_y: float, v_z: float, v_r: float = 0.0, dv_r: float = 0.0,
             acc: tuple[float, float] = (0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """One section, eps = 0.03, h = 0.01, immersed along yhat; velocities in the immersion
    frame, acceleration in body y-z."""
    c, s = math.cos(yhat_angle), math.sin(yhat_angle)
    yhat = np.array([[c], [s]])
    zhat = np.array([[-s], [c]])
    w = yhat * v_y + zhat * v_z
    return pl.paryshev_section_forces(np.array([0.196]), np.array([0.03]), np.array([0.01]),
                                      yhat, w, np.array(acc).reshape(2, 1), np.array([v_r]),
                                      np.array([dv_r]))


def test_immersing_section_is_pushed_back() -> None:
    # moving deeper into the wall (V_y > 0 along y_m): the force points back to the axis
    _, fm = _section(0.0, v_y=1.0, v_z=0.0)
    assert fm[0, 0] < 0.0 and fm[1, 0] == 0.0
    # emerging: the added mass shrinks and the force reverses (Paryshev's unsteady law)
    _, fm = _section(0.0, v_y=-1.0, v_z=0.0)
    assert fm[0, 0] < 0.0  # -dm/dt V_y with dm/dt < 0, V_y < 0: still toward the axis
    # a contracting cavity (V_R > 0) squeezes the body toward the axis
    _, fm = _section(0.0, v_y=0.0, v_z=0.0, v_r=1.0)
    assert fm[0, 0] < 0.0


def test_added_mass_reaction_opposes_acceleration() -> None:
    f0, _ = _section(0.3, 0.0, 0.0)
    f1, _ = _section(0.3, 0.0, 0.0, acc=(2.0, -1.0))
    df = (f1 - f0)[:, 0]
    assert float(df @ np.array([2.0, -1.0])) < 0.0
    t = pl.added_mass_tensor(np.array([0.196]), np.array([0.03]), np.array([0.01]),
                             np.array([[math.cos(0.3)], [math.sin(0.3)]]))[:, :, 0]
    assert df == pytest.approx(-t @ np.array([2.0, -1.0]), rel=1e-12)


def test_section_force_turns_with_the_immersion_direction() -> None:
    f_a, fm_a = _section(0.0, 0.8, 0.3, v_r=0.2, dv_r=5.0, acc=(1.0, 0.5))
    g = 1.1
    c, s = math.cos(g), math.sin(g)
    rot = np.array([[c, -s], [s, c]])
    f_b, fm_b = _section(g, 0.8, 0.3, v_r=0.2, dv_r=5.0, acc=tuple(rot @ np.array([1.0, 0.5])))
    assert fm_b[:, 0] == pytest.approx(fm_a[:, 0], rel=1e-12)
    assert f_b[:, 0] == pytest.approx(rot @ f_a[:, 0], rel=1e-12)


def _inclined(law: str, k: int, alpha: float = 0.01, s_w: float = 0.5,
              frame: str = "water_plane") -> tuple[VehicleModel, float]:
    """A body pitched by alpha flying along launch x inside a fixed horizontal cylindrical
    cavity (radius 0.08 m) whose wall it first touches at s_w. Huge mass and inertia keep
    the accelerations, hence the added-mass reaction, negligible: the steady state."""
    v = 70.0
    p = VehicleParams(station_s=section_centres(k), mass=1e12, inertia=(1e12,) * 3,
                      gravity=0.0, cx0=0.0, planing_law=law, planing_frame=frame,
                      initial_attitude=(0.0, alpha, 0.0),
                      initial_velocity=(v * math.cos(alpha), -v * math.sin(alpha), 0.0))
    m = VehicleModel(p)
    m.initialize()
    eps = 0.08 - 0.05
    yc = math.cos(alpha) * (eps + (p.cg_s - s_w) * math.tan(alpha))
    r = quat_to_rotation(quat_from_euler(0.0, alpha, 0.0))
    m.evaluate(straight_cavity_inputs(p, np.zeros(3), r, m.velocity_body, m.omega, 0.08,
                                      np.array([0.0, yc, 0.0]), np.array([1.0, 0.0, 0.0])))
    return m, eps


def test_steady_planing_integrates_to_the_closed_form() -> None:
    """Integrated over the wetted length, Paryshev's unsteady section force of a body at a
    steady incidence alpha is rho S_b V^2 sin(a) cos(a) [1 - (eps/(eps + h_t))^2]: the
    Logvinovich law without its (1 + h')/(1 + 2h') factor. Checks the signs, the water-plane
    rates and the frames end to end."""
    alpha, s_w, v = 0.01, 0.5, 70.0
    m, eps = _inclined("paryshev", 500, alpha, s_w)
    s_b = math.pi * 0.05**2
    h_t = math.tan(alpha) * (0.8 - s_w)
    force = RHO * s_b * v**2 * math.sin(alpha) * math.cos(alpha) * (1 - (eps / (eps + h_t))**2)

    def per_length(s: float) -> float:
        return 2 * RHO * s_b * v**2 * math.sin(alpha)**2 * eps**2 / (
            eps + math.tan(alpha) * (s - s_w))**3

    moment = quad(lambda s: (0.5 - s) * per_length(s), s_w, 0.8)[0]
    # quad asked for 1e-12 relative: its default (epsrel 1.5e-8) would not back a 1e-10
    # check, whatever it happens to reach in one scipy release. 1e-10 then stands well
    # above both errors: quad's 1e-12 and the closed form's few ulp (its cancellation
    # 1 - (eps/(eps + h_t))^2 = 0.17 costs under one digit)
    assert quad(per_length, s_w, 0.8, epsabs=0.0, epsrel=1e-12)[0] == pytest.approx(
        force, rel=1e-10)
    # midpoint rule over 500 sections: error ~ (ds h'/eps)^2 / 24 ~ 1e-8
    assert m.planing_force[1] == pytest.approx(force, rel=1e-6)
    assert m.planing_force[[0, 2]] == pytest.approx([0.0, 0.0], abs=1e-9)
    assert m.planing_moment[2] == pytest.approx(moment, rel=1e-6)
    assert m.planing_moment[2] < 0.0  # an upward push on the stern is nose down


def test_logvinovich_option_is_the_steady_law_at_the_aft_station() -> None:
    alpha = 0.01
    m, eps = _inclined("logvinovich", 20, alpha)
    h = float(m.section_immersion[-1])
    hp = h / 0.05
    want = RHO * math.pi * 0.05**2 * 70.0**2 * math.sin(alpha) * math.cos(alpha) * (
        1 - (eps / (eps + h))**2) * (1 + hp) / (1 + 2 * hp)
    assert m.planing_force[1] == pytest.approx(want, rel=1e-9)
    assert m.section_force_y[:-1] == pytest.approx(np.zeros(19), abs=0.0)
    x_aft = 0.5 - m.params.station_s[-1]
    assert m.planing_moment[2] == pytest.approx(x_aft * want, rel=1e-9)


def test_station_reading_loses_the_steady_force() -> None:
    # following the station, a steady inclined body neither immerses nor feels a force:
    # why the water-plane reading is the default
    m, _ = _inclined("paryshev", 20, frame="station")
    assert m.wetted_sections > 0
    assert m.planing_force == pytest.approx(np.zeros(3), abs=1e-6)


def _rolled_case(phi: float) -> VehicleModel:
    # no gravity: the weight would not roll with the rest
    p = VehicleParams(initial_velocity=(70.0, -1.0, 0.4), initial_omega=(0.2, 0.8, -1.5),
                      gravity=0.0)
    m = VehicleModel(p)
    m.initialize()
    c, s = math.cos(phi), math.sin(phi)
    rot = np.array([[c, -s], [s, c]])
    st = np.asarray(p.station_s)
    off = rot @ np.vstack([0.035 + 0.04 * (st - 0.3), 0.01 * np.ones_like(st)])
    axv = rot @ np.vstack([0.3 * np.sin(st), -0.2 * np.ones_like(st)])
    v = m.velocity_body
    w = m.omega
    v_yz = rot @ v[1:]
    w_yz = rot @ w[1:]
    p2 = replace(p, initial_velocity=(v[0], *v_yz), initial_omega=(w[0], *w_yz))
    m2 = VehicleModel(p2)
    m2.initialize()
    m2.evaluate(VehicleInputs(0.0, 0.0, 0.0, 0.08 + 0.01 * st, -0.2 * st, off[0], off[1],
                              axv[0], axv[1]))
    return m2


def test_model_planing_is_isotropic_about_the_axis() -> None:
    """Rolling the whole configuration (geometry, velocities) about the body axis rolls the
    planing force and moment with it."""
    a = _rolled_case(0.0)
    g = 0.9
    b = _rolled_case(g)
    c, s = math.cos(g), math.sin(g)
    rot = np.array([[c, -s], [s, c]])
    assert a.wetted_sections == b.wetted_sections > 3
    assert b.planing_force[1:] == pytest.approx(rot @ a.planing_force[1:], rel=1e-10)
    assert b.planing_moment[1:] == pytest.approx(rot @ a.planing_moment[1:], rel=1e-10)


@pytest.mark.parametrize("integration", ["exact", "sections"])
@pytest.mark.parametrize("frame, stations", [
    ("water_plane", None), ("station", None),
    ("water_plane", section_centres(16, 0.2, 0.6)),  # 4 of them on the cone
])
def test_fast_form_equals_reference_sections(frame: str, stations: tuple | None,
                                             integration: str) -> None:
    """The quadratic form that drives the integration (planing totals = remainder of
    m (dv/dt + w x v)) and the readable per-section formulas (at the same accelerations,
    so including the added-mass reaction) give the same loads."""
    rng = np.random.default_rng(3)
    p = VehicleParams(planing_frame=frame, initial_velocity=(68.0, 1.5, -0.7),
                      initial_omega=(0.7, -1.1, 2.3), initial_attitude=(0.2, -0.1, 0.3),
                      planing_integration=integration)
    if stations is not None:
        p = replace(p, station_s=stations)
    m = VehicleModel(p)
    m.initialize()
    st = np.asarray(p.station_s)
    m.evaluate(VehicleInputs(
        0.03, -0.02, 0.04, m.body_radius + 0.025 + 0.01 * np.sin(4 * st), 0.3 * np.cos(5 * st),
        0.03 + 0.05 * (st - st[0]) + 0.002 * rng.normal(size=st.size),
        -0.01 + 0.03 * (st - 0.3)**2, 0.5 * np.sin(st), -0.3 * np.cos(2 * st)))
    assert m.wetted_sections >= 5
    x = 0.5 - np.asarray(p.station_s)
    fy, fz = m.section_force_y, m.section_force_z
    my, mz = m.section_moment_y, m.section_moment_z
    assert m.planing_force == pytest.approx([0.0, fy.sum(), fz.sum()], rel=1e-11, abs=1e-9)
    assert m.planing_moment == pytest.approx([0.0, my.sum(), mz.sum()], rel=1e-11, abs=1e-9)
    if integration == "sections":  # each section's force acts at its station
        assert my == pytest.approx(-x * fz, rel=1e-12, abs=1e-12)
        assert mz == pytest.approx(x * fy, rel=1e-12, abs=1e-12)
    assert abs(m.planing_moment[2]) > 1.0 and abs(m.planing_force[2]) > 1.0


def test_added_mass_enters_the_dynamics() -> None:
    """With planing, the vehicle reacts more slowly to the same rudder moment."""
    p = VehicleParams(gravity=0.0)
    st = np.asarray(p.station_s)
    dry = VehicleModel(p)
    dry.initialize(VehicleInputs.no_contact(p, delta_h=0.01))
    wet = VehicleModel(p)
    wet.initialize()
    k = st.size
    z = np.zeros(k)
    wet.evaluate(VehicleInputs(0.01, 0.0, 0.0, np.full(k, 0.08), z, np.full(k, 0.04), z, z, z))
    assert wet.wetted_sections == k
    assert 0.0 < wet.angular_acceleration[2] < dry.angular_acceleration[2]


def _rodrigues(w: np.ndarray, t: float) -> np.ndarray:
    th = float(np.linalg.norm(w)) * t
    k = w / np.linalg.norm(w)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * kx + (1 - math.cos(th)) * kx @ kx


@pytest.mark.parametrize("frame", ["station", "water_plane"])
def test_normal_velocity_is_the_rate_of_l_bc(frame: str) -> None:
    """V_n from the inputs equals dl_bc/dt following the station ("station"), or that rate
    plus vx dl_bc/ds, the rate in the water plane ("water_plane"). The body pitches, yaws
    and rolls inside a tilted cavity that drifts sideways."""
    p = VehicleParams(planing_frame=frame, gravity=0.0, initial_attitude=(0.1, 0.02, -0.01),
                      initial_velocity=(70.0, -0.6, 0.3), initial_omega=(0.5, 0.4, -0.9))
    m = VehicleModel(p)
    m.initialize()
    r0 = quat_to_rotation(m.quaternion)
    v, w = m.velocity_body, m.omega
    p0, d, u_c = np.array([0.2, 0.03, -0.01]), np.array([1.0, 0.01, 0.015]), np.array(
        [0.0, 0.4, -0.3])

    def geometry(t: float) -> VehicleInputs:
        r = r0 @ _rodrigues(w, t)
        return straight_cavity_inputs(p, r0 @ v * t, r, v, w, 0.075, p0 + u_c * t, d, u_c)

    def l_bc(g: VehicleInputs) -> np.ndarray:
        return np.hypot(g.station_offset_y, g.station_offset_z)

    now = geometry(0.0)
    m.evaluate(now)
    wet = m.section_immersion > 0.0
    assert wet.sum() >= 3
    dt = 1e-6
    rate = (l_bc(geometry(dt)) - l_bc(geometry(-dt))) / (2 * dt)
    if frame == "water_plane":
        st = np.asarray(p.station_s)
        oy, oz = now.station_offset_y, now.station_offset_z
        # the offsets of a straight cavity are linear in s
        doy, doz = np.polyfit(st, oy, 1)[0], np.polyfit(st, oz, 1)[0]
        rate = rate + v[0] * (oy * doy + oz * doz) / l_bc(now)
    assert m.section_normal_velocity[wet] == pytest.approx(rate[wet], rel=1e-6, abs=1e-9)


def test_logvinovich_needs_a_wet_transom() -> None:
    p = VehicleParams(planing_law="logvinovich", gravity=0.0)
    m = VehicleModel(p)
    m.initialize()
    k = p.n_stations
    z = np.zeros(k)
    off = np.where(np.arange(k) < 5, 0.04, 0.0)  # only the five forward sections touch
    m.evaluate(VehicleInputs(0.0, 0.0, 0.0, np.full(k, 0.08), z, off, z, np.full(k, -0.5), z))
    assert m.wetted_sections == 5
    assert m.planing_force == pytest.approx(np.zeros(3), abs=0.0)
    paryshev = VehicleModel(replace(p, planing_law="paryshev"))
    paryshev.initialize()
    paryshev.evaluate(VehicleInputs(0.0, 0.0, 0.0, np.full(k, 0.08), z, off, z,
                                    np.full(k, -0.5), z))
    assert abs(paryshev.planing_force[1]) > 1.0  # the same sections do carry a force
