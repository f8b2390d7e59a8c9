"""Tracking differentiator (paper Eq. 29): exact discretisation, no overshoot, derivative."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm, expm_cond

from fmus.common.errors import ModelInputError
from fmus.controllers.tracking_differentiator import TrackingDifferentiator, td_matrices


@pytest.mark.parametrize("a, dt", [(10.0, 1e-4), (10.0, 1e-2), (1.15, 0.05), (50.0, 0.3)])
def test_matrices_are_the_zoh_of_the_continuous_system(a: float, dt: float) -> None:
    acont = np.array([[0.0, 1.0], [-a * a, -2.0 * a]])
    bcont = np.array([0.0, a * a])
    # Van Loan: expm of the augmented matrix gives Ad and the ZOH input matrix together.
    aug = np.zeros((3, 3))
    aug[:2, :2], aug[:2, 2] = acont, bcont
    ead = expm(aug * dt)
    ad, bd = td_matrices(a, dt)
    # How close expm can be: scipy's scaling and squaring is built for a backward error of
    # at most u (unit roundoff), so its forward error is at most cond * u * ||E|| (cond:
    # expm_cond, the relative condition number in the Frobenius norm; E = expm(aug dt)),
    # plus a few u * ||E|| of rounding in the Pade solve and the squarings; the closed form
    # adds a few u * ||E|| of its own (a handful of operations on terms no larger than
    # ||E||). Normwise, so it applies to every entry, also the tiny ones (a = 50, dt = 0.3:
    # cond = 5.3e3, entries down to 1e-7). The factor 16 covers the constants: the measured
    # worst over a in [0.1, 200], dt in [1e-5, 2] is 4.5 (scipy 1.17) and 5.0 (scipy 1.18).
    unit_roundoff = np.finfo(float).eps / 2
    atol = 16 * unit_roundoff * (1.0 + expm_cond(aug * dt)) * np.linalg.norm(ead)
    np.testing.assert_allclose(ad, ead[:2, :2], rtol=0, atol=atol)
    np.testing.assert_allclose(bd, ead[:2, 2], rtol=0, atol=atol)


@pytest.mark.parametrize("dt", [1e-4, 1e-2, 0.5, 5.0])
def test_step_response_is_exact_and_overshoot_free_at_any_step(dt: float) -> None:
    a, r = 10.0, 2.0
    td = TrackingDifferentiator(a=a)
    n = max(1, int(round(2.0 / dt)))
    v1 = np.array([td.step(dt, r)[0] for _ in range(n)])
    t = dt * np.arange(1, n + 1)
    exact = r * (1.0 - (1.0 + a * t) * np.exp(-a * t))
    np.testing.assert_allclose(v1, exact, rtol=0, atol=1e-12)
    assert v1.max() <= r
    assert np.all(np.diff(v1) >= 0.0)


def test_v2_is_the_derivative_of_v1_for_a_sine() -> None:
    a, w, dt = 10.0, 1.0, 1e-3
    td = TrackingDifferentiator(a=a)
    out = np.array([td.step(dt, math.sin(w * k * dt)) for k in range(1, 8001)])
    v1, v2 = out[:, 0], out[:, 1]
    # Central difference of v1 against v2 after the start transient.
    dv1 = (v1[2:] - v1[:-2]) / (2 * dt)
    assert np.max(np.abs(dv1[3000:] - v2[1:-1][3000:])) < 1e-5
    # Steady gain of a^2/(s+a)^2 at w: 1/(1 + (w/a)^2); v2 amplitude = w times that.
    assert np.max(np.abs(v2[4000:])) == pytest.approx(w / (1 + (w / a) ** 2), rel=1e-3)


def test_step_size_may_change_between_calls() -> None:
    # Two half steps equal one full step (semigroup property of the exact discretisation).
    one, two = TrackingDifferentiator(a=3.0), TrackingDifferentiator(a=3.0)
    one.step(0.2, 1.0)
    two.step(0.1, 1.0)
    two.step(0.1, 1.0)
    assert (one.v1, one.v2) == pytest.approx((two.v1, two.v2), rel=1e-13, abs=1e-15)


def test_reset_sets_the_state() -> None:
    td = TrackingDifferentiator(a=5.0)
    td.reset(3.0, -1.0)
    assert (td.v1, td.v2) == (3.0, -1.0)


@pytest.mark.parametrize("dt", [0.0, -1e-3, math.nan, math.inf])
def test_bad_step_raises(dt: float) -> None:
    with pytest.raises(ModelInputError, match="dt"):
        TrackingDifferentiator().step(dt, 1.0)


@pytest.mark.parametrize("a", [0.0, -1.0, math.nan])
def test_bad_fast_factor_raises(a: float) -> None:
    with pytest.raises(ModelInputError, match="fast factor"):
        TrackingDifferentiator(a=a)


def test_non_finite_command_raises() -> None:
    with pytest.raises(ModelInputError, match="r = nan"):
        TrackingDifferentiator().step(1e-3, math.nan)
