"""Ventilation controllers on a first-order cavity-length surrogate."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from fmus.common.errors import ModelInputError
from fmus.controllers.ventilation import (
    ConstantVentilation,
    PiVentilation,
    steady_ventilation_flow,
)

TAU = 0.5
"""Cavity-length time constant of the surrogate, s (docs/physics.md §4: ~1.5 s to settle)."""
L_NATURAL = 1.0
GAIN = 64.0
"""m per kg/s: 1.8 m at 12.5 g/s, as at 5 m depth and 70 m/s."""


def cavity(ctrl, dt: float, t_end: float, length_ref: Callable[[float], float],
           length0: float = L_NATURAL) -> dict[str, np.ndarray]:
    """tau L' = L_natural + GAIN mdot - L, mdot held over each step (exact update)."""
    n = int(round(t_end / dt))
    decay = math.exp(-dt / TAU)
    length = length0
    out = {k: np.empty(n) for k in ("t", "length", "ref", "flow")}
    for k in range(n):
        t = k * dt
        ref = length_ref(t)
        flow = ctrl.step(dt, depth=5.0, speed=70.0, cavity_length=length,
                         cavity_length_ref=ref)
        out["t"][k], out["length"][k], out["ref"][k], out["flow"][k] = t, length, ref, flow
        target = L_NATURAL + GAIN * flow
        length = target + (length - target) * decay
    return out


def _settle_time(res: dict[str, np.ndarray], t0: float, target: float, tol: float) -> float:
    after = res["t"] >= t0
    outside = np.nonzero(np.abs(res["length"][after] - target) > tol)[0]
    return float(res["t"][after][outside[-1]] - t0) if outside.size else 0.0


@pytest.mark.parametrize("dt", [1e-3, 1e-2, 5e-2])
def test_pi_drives_the_cavity_to_the_reference(dt: float) -> None:
    res = cavity(PiVentilation(), dt, 6.0, lambda t: 1.8)
    # Measured: within 1 cm after 1.0-1.08 s, overshoot 7-9 mm.
    assert _settle_time(res, 0.0, 1.8, 0.01) < 1.2
    assert res["length"].max() < 1.81
    assert abs(res["length"][-1] - 1.8) < 1e-5
    assert res["flow"][-1] == pytest.approx((1.8 - L_NATURAL) / GAIN, rel=1e-3)


def test_flow_never_negative_and_no_windup_at_zero() -> None:
    # A reference below the natural cavity: the flow must sit at 0, not go negative, and
    # must not gather a negative integral that delays the later rise.
    ref = lambda t: 0.8 if t < 5.0 else 1.8  # noqa: E731
    good = cavity(PiVentilation(), 1e-3, 9.0, ref)
    bad = cavity(PiVentilation(anti_windup="none"), 1e-3, 9.0, ref)
    assert np.all(good["flow"] >= 0.0) and np.all(bad["flow"] >= 0.0)
    assert np.all(good["flow"][(good["t"] > 0.0) & (good["t"] < 5.0)] == 0.0)
    # Measured: 1.08 s to within 1 cm after the step, as from rest; 2.83 s for 'none'.
    assert _settle_time(good, 5.0, 1.8, 0.01) < 1.2
    assert _settle_time(bad, 5.0, 1.8, 0.01) > 2.5


def test_no_windup_at_max_flow() -> None:
    # max_flow = 10 g/s holds at most 1.64 m: a 2 m reference saturates it for 5 s.
    ref = lambda t: 2.0 if t < 5.0 else 1.3  # noqa: E731
    good = cavity(PiVentilation(max_flow=0.01), 1e-3, 10.0, ref)
    bad = cavity(PiVentilation(max_flow=0.01, anti_windup="none"), 1e-3, 10.0, ref)
    assert np.all(good["flow"] <= 0.01)
    assert np.mean(good["flow"][(good["t"] > 1.0) & (good["t"] < 5.0)] == 0.01) == 1.0
    t_good = _settle_time(good, 5.0, 1.3, 0.01)
    t_bad = _settle_time(bad, 5.0, 1.3, 0.01)
    # Measured: 1.93 s; without anti-windup not within 1 cm by the end of the run (5 s).
    assert t_good < 2.1
    assert t_bad > 4.5


def test_error_sign() -> None:
    short = PiVentilation(kp=0.02, ki=0.0).step(0.01, depth=5.0, speed=70.0, cavity_length=1.5,
                                                cavity_length_ref=1.8)
    assert short == pytest.approx(0.02 * 0.3, rel=1e-12)
    long_ = PiVentilation().step(0.01, depth=5.0, speed=70.0, cavity_length=2.5,
                                 cavity_length_ref=1.8)
    assert long_ == 0.0


@pytest.mark.parametrize("depth, expected", [(0.0, 0.49e-3), (5.0, 12.5e-3), (10.0, 40.6e-3),
                                             (20.0, 145.2e-3)])
def test_steady_flow_matches_the_documented_values(depth: float, expected: float) -> None:
    # docs/physics.md §12, check 7: about 0.4-0.5, 12, 41 and 145 g/s at 70 m/s for 1.8 m.
    assert steady_ventilation_flow(depth, 70.0, 1.8) == pytest.approx(expected, rel=0.01)
    # The pi Rn^2 leakage area gives about 24x less.
    ratio = steady_ventilation_flow(depth, 70.0, 1.8) / steady_ventilation_flow(
        depth, 70.0, 1.8, area="cavitator")
    assert ratio == pytest.approx(24.1, rel=0.02)


def test_steady_flow_is_zero_when_the_natural_cavity_suffices() -> None:
    # At 0 m and 70 m/s the natural cavity is ~1.57 m; 1.2 m needs no gas.
    assert steady_ventilation_flow(0.0, 70.0, 1.2) == 0.0


def test_feedforward_takes_the_schedule() -> None:
    ctrl = PiVentilation(feedforward=True)
    flow = ctrl.step(0.01, depth=10.0, speed=70.0, cavity_length=1.8, cavity_length_ref=1.8)
    assert flow == steady_ventilation_flow(10.0, 70.0, 1.8)
    assert ctrl.feedforward == flow and ctrl.integral == 0.0
    with pytest.raises(ModelInputError, match="speed"):
        ctrl.step(0.01, depth=10.0, speed=0.0, cavity_length=1.8, cavity_length_ref=1.8)


def test_constant_ventilation() -> None:
    ctrl = ConstantVentilation(mass_flow=0.004)
    assert ctrl.step(0.01, depth=5.0, speed=70.0, cavity_length=1.0,
                     cavity_length_ref=1.8) == 0.004
    with pytest.raises(ModelInputError, match="cavity_length = nan"):
        ctrl.step(0.01, depth=5.0, speed=70.0, cavity_length=math.nan, cavity_length_ref=1.8)
    with pytest.raises(ModelInputError, match="mass_flow"):
        ConstantVentilation(mass_flow=-1.0)


@pytest.mark.parametrize("name", ["depth", "speed", "cavity_length", "cavity_length_ref"])
def test_non_finite_input_names_the_variable(name: str) -> None:
    inputs = {"depth": 5.0, "speed": 70.0, "cavity_length": 1.8, "cavity_length_ref": 1.8,
              name: math.inf}
    with pytest.raises(ModelInputError, match=f"{name} = inf"):
        PiVentilation().step(0.01, **inputs)


def test_negative_cavity_length_is_rejected() -> None:
    with pytest.raises(ModelInputError, match="cavity_length = -0.1"):
        PiVentilation().step(0.01, depth=5.0, speed=70.0, cavity_length=-0.1,
                             cavity_length_ref=1.8)


def test_pi_output_before_the_first_step_is_the_initial_flow():
    pi = PiVentilation(flow_initial=0.012)
    assert pi.mass_flow == 0.012
    assert pi.signals()["mass_flow"] == 0.012
