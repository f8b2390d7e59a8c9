"""Extended state observer: discrete pole placement, disturbance estimation, Theorem 1."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.common.errors import ModelInputError
from fmus.controllers.eso import (
    EsoParams,
    ExtendedStateObserver,
    bandwidth_from_betas,
    eso_matrices,
)

B0 = 468.7


@pytest.mark.parametrize("wo", [50.0, 150.0, 300.0])
@pytest.mark.parametrize("dt", [1e-4, 1e-3, 5e-3, 2e-2])
def test_error_dynamics_have_a_triple_pole_at_exp_minus_wo_t(wo: float, dt: float) -> None:
    ad, _, gain = eso_matrices(wo, B0, dt)
    c = np.array([1.0, 0.0, 0.0])
    error_map = (np.eye(3) - np.outer(gain, c)) @ ad
    beta = math.exp(-wo * dt)
    # Characteristic polynomial (z - beta)^3; compare coefficients (a triple eigenvalue is
    # ill-conditioned, its coefficients are not).
    np.testing.assert_allclose(np.poly(error_map), np.poly([beta] * 3), rtol=0, atol=1e-12)


def test_paper_betas_give_the_paper_bandwidth() -> None:
    assert bandwidth_from_betas((450.0, 67500.0, 3375000.0)) == 150.0
    obs = ExtendedStateObserver(betas=(450.0, 67500.0, 3375000.0), b0=B0)
    assert obs.wo == 150.0
    assert EsoParams().wo == 150.0


def test_betas_not_of_bandwidth_form_are_rejected() -> None:
    with pytest.raises(ModelInputError, match="bandwidth form"):
        bandwidth_from_betas((450.0, 60000.0, 3375000.0))
    with pytest.raises(ModelInputError, match="contradicts"):
        EsoParams(wo=100.0, betas=(450.0, 67500.0, 3375000.0))


def test_giving_wo_replaces_betas_of_a_base_parameter_set() -> None:
    base = EsoParams(betas=(450.0, 67500.0, 3375000.0))
    assert ExtendedStateObserver(base, wo=80.0).wo == 80.0


def _observe(wo: float, f, t_end: float, dt: float = 1e-4) -> dict[str, np.ndarray]:
    """Open-loop double integrator x'' = f(t) + B0 u with a known, varying u.

    The plant runs RK4 at a tenth of the observer's step with u held over each sample
    interval; f is smooth, so the plant error is far below the observer's.
    """
    obs = ExtendedStateObserver(wo=wo, b0=B0)
    x = v = 0.0
    h = dt / 10
    n = int(round(t_end / dt))
    out = {k: np.empty(n) for k in ("t", "x", "v", "f", "z1", "z2", "z3")}
    u_prev = 0.0
    for k in range(n):
        t = k * dt
        z1, z2, z3 = obs.step(dt, x, u_prev)
        for key, val in (("t", t), ("x", x), ("v", v), ("f", f(t)), ("z1", z1), ("z2", z2),
                         ("z3", z3)):
            out[key][k] = val
        u = 0.01 * math.sin(7.0 * t)
        for i in range(10):
            tt = t + i * h
            k1x, k1v = v, f(tt) + B0 * u
            k2x, k2v = v + 0.5 * h * k1v, f(tt + 0.5 * h) + B0 * u
            k3x, k3v = v + 0.5 * h * k2v, f(tt + 0.5 * h) + B0 * u
            k4x, k4v = v + h * k3v, f(tt + h) + B0 * u
            x += h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
            v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        u_prev = u
    return out


def test_constant_disturbance_is_estimated_exactly() -> None:
    res = _observe(150.0, lambda t: -40.0, 0.5)
    late = res["t"] > 0.3
    # For a constant f the sampled model is exact, so the error decays to round-off.
    assert np.max(np.abs(res["z3"][late] + 40.0)) < 1e-8
    assert np.max(np.abs(res["z1"][late] - res["x"][late])) < 1e-12
    assert np.max(np.abs(res["z2"][late] - res["v"][late])) < 1e-9


def _slow_f(t: float) -> float:
    return 30.0 * math.sin(2.0 * t) - 10.0


def test_slowly_varying_disturbance_is_tracked() -> None:
    res = _observe(150.0, _slow_f, 3.0)
    late = res["t"] > 0.5
    # Lag of a triple pole at wo on a ramp: about 3 f'/wo = 3 * 60 / 150 = 1.2 at most.
    err = np.max(np.abs(res["z3"][late] - res["f"][late]))
    assert err < 1.25
    assert err > 0.5  # the bound above is tight, not vacuous


def test_estimation_error_falls_as_bandwidth_rises() -> None:
    # Theorem 1: |f - z3| <= c1 exp(-c2 wo t) + O(1/wo); the steady part must shrink.
    errors = []
    for wo in (50.0, 100.0, 150.0, 300.0):
        res = _observe(wo, _slow_f, 2.0)
        late = res["t"] > 1.0
        errors.append(np.max(np.abs(res["z3"][late] - res["f"][late])))
    assert all(a > b for a, b in zip(errors[:-1], errors[1:], strict=True)), errors
    # And as 1/wo: the steady lag is 3 max|f'| / wo = 180 / wo.
    np.testing.assert_allclose(errors, [180.0 / wo for wo in (50.0, 100.0, 150.0, 300.0)],
                               rtol=0.01)


def test_step_size_change_keeps_the_estimate() -> None:
    obs = ExtendedStateObserver(wo=150.0, b0=B0)
    f, t, x, v = -20.0, 0.0, 0.0, 0.0
    for dt in [1e-3] * 300 + [7e-3] * 50 + [1e-4] * 500:
        # Exact plant for constant f and u = 0.
        t += dt
        x, v = x + v * dt + 0.5 * f * dt * dt, v + f * dt
        obs.step(dt, x, 0.0)
    assert obs.z3 == pytest.approx(f, abs=1e-6)


def test_non_finite_inputs_raise() -> None:
    obs = ExtendedStateObserver()
    with pytest.raises(ModelInputError, match="y = inf"):
        obs.step(1e-3, math.inf, 0.0)
    with pytest.raises(ModelInputError, match="u = nan"):
        obs.step(1e-3, 0.0, math.nan)
    with pytest.raises(ModelInputError, match="dt"):
        obs.step(-1.0, 0.0, 0.0)
