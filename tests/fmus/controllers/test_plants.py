"""Plant surrogates shared by the controller tests, and checks of the surrogates themselves.

The controller is sampled at communication points; the plant is integrated with RK4 at a
finer step between them, holding the command constant (a zero-order hold), as a
co-simulation master would.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

PLANT_STEP = 1e-4
"""Upper bound on the plant's RK4 step, s (the paper's integration step)."""

Disturbance = Callable[[float, float, float], float]


def _rk4_pitch(t: float, theta: float, omega: float, u: float, h: float, n: int, b: float,
               f: Disturbance) -> tuple[float, float]:
    """n RK4 steps of theta'' = b u + f(t, theta, omega) with u held."""
    for i in range(n):
        tt = t + i * h
        k1t, k1w = omega, b * u + f(tt, theta, omega)
        k2t, k2w = omega + 0.5 * h * k1w, b * u + f(tt + 0.5 * h, theta + 0.5 * h * k1t,
                                                    omega + 0.5 * h * k1w)
        k3t, k3w = omega + 0.5 * h * k2w, b * u + f(tt + 0.5 * h, theta + 0.5 * h * k2t,
                                                    omega + 0.5 * h * k2w)
        k4t, k4w = omega + h * k3w, b * u + f(tt + h, theta + h * k3t, omega + h * k3w)
        theta += h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t)
        omega += h / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w)
    return theta, omega


def simulate_pitch(controller, grid: np.ndarray, ref: Callable[[float], float], b: float,
                   f: Disturbance, jacobi: bool = False, theta0: float = 0.0,
                   omega0: float = 0.0) -> dict[str, np.ndarray]:
    """Close a pitch controller around theta'' = b delta + f on the communication grid.

    At each grid point t_k the controller gets theta(t_k) with dt = t_k - t_{k-1} (the
    first call gets the first interval). Sequential (default): its output drives the plant
    over [t_k, t_k+1]. jacobi=True: the plant applies the previous output instead, as in a
    Jacobi master where outputs reach the other FMUs one macro step later.
    """
    theta, omega = theta0, omega0
    applied = 0.0
    n_pts = len(grid) - 1
    out = {k: np.empty(n_pts) for k in ("t", "theta", "omega", "ref", "delta", "v1")}
    for k in range(n_pts):
        t, t_next = float(grid[k]), float(grid[k + 1])
        elapsed = (t_next - t) if k == 0 else t - float(grid[k - 1])
        r = ref(t)
        delta = controller.step(elapsed, theta_ref=r, theta=theta, omega_z=omega)
        for key, val in (("t", t), ("theta", theta), ("omega", omega), ("ref", r),
                         ("delta", delta), ("v1", getattr(controller, "v1", r))):
            out[key][k] = val
        u = applied if jacobi else delta
        h_total = t_next - t
        n = max(1, math.ceil(h_total / PLANT_STEP - 1e-9))
        theta, omega = _rk4_pitch(t, theta, omega, u, h_total / n, n, b, f)
        applied = delta
    return out


def uniform_grid(dt: float, t_end: float) -> np.ndarray:
    # t = k*dt, never accumulated (fmi-notes).
    return np.arange(int(round(t_end / dt)) + 1) * dt


def test_rk4_pitch_matches_closed_form() -> None:
    # theta'' = b u + c t: theta = b u t^2/2 + c t^3/6 from rest.
    b, u, cst, t_end = 3.0, 0.2, 5.0, 0.7
    theta, omega = _rk4_pitch(0.0, 0.0, 0.0, u, t_end / 70, 70, b, lambda t, th, w: cst * t)
    assert theta == pytest.approx(b * u * t_end**2 / 2 + cst * t_end**3 / 6, rel=1e-12)
    assert omega == pytest.approx(b * u * t_end + cst * t_end**2 / 2, rel=1e-12)


def test_simulate_pitch_holds_command_and_delays_under_jacobi() -> None:
    class Const:
        def __init__(self) -> None:
            self.calls: list[float] = []

        def step(self, dt: float, **_: float) -> float:
            self.calls.append(dt)
            return 1.0

    grid = uniform_grid(0.1, 0.3)
    seq = simulate_pitch(Const(), grid, lambda t: 0.0, 2.0, lambda t, th, w: 0.0)
    jac = simulate_pitch(Const(), grid, lambda t: 0.0, 2.0, lambda t, th, w: 0.0, jacobi=True)
    # Sequential: u = 1 from t = 0, theta(0.2) = 2 * 0.2^2 / 2; Jacobi: one interval late.
    assert seq["theta"][2] == pytest.approx(0.04, rel=1e-12)
    assert jac["theta"][2] == pytest.approx(0.01, rel=1e-12)
