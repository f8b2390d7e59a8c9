"""The compiled step (csrc/dynamics.c) against the numpy reference, to a stated tolerance.

Per step: the reference runs a cavity wall that swings across the tail (the afterbody
wets on and off, from one side and then the other, with sloping walls and moving
centre lines); at every step the compiled model is put in the reference's state and both
take one internal step with the same inputs; states, outputs and section immersions are
compared.

Why these tolerances. Both codes evaluate the same formulas in IEEE double precision;
they differ only in the order of the roundings (sums over up to 80 quadrature points, the
4 x 4 added-mass inverse by Gauss-Jordan in C and by LAPACK in numpy, products grouped
differently), each worth half an ulp, 1.1e-16 relative. The largest amplification is in
the planing force: per point the momentum rate is a sum of terms that cancel to about
1 % (a factor 100), summed over up to 80 points (a factor 80 in the worst case, ~9 for
random roundings), then solved with the mass matrix (condition number below 10): about
1e-16 * 100 * 80 * 10 ~ 1e-11 relative to the size of the loads at worst. Outputs are
therefore held to rtol 1e-10, with an absolute floor of 1e-10 times the scale of their
kind (the largest force among the loads for a force, ...), since a total can be the
near-cancelling sum of loads of 1e3 N. A wrong term in either code (a sign, a missing
gradient, the cone term) shows at 1e-6 or more. The state moves by dt f(y) in a step,
|dt f| <= 1e-2 |y| here, so a 1e-11 difference in f is below 1e-13 of y: the state is held
to rtol 1e-12 (plus 1e-12 times its kind's scale, for components near zero).
Measured on the machine these were written on: 3e-14 for the outputs and 2e-16 for the
state in those units, while a 1e-6 relative change of one term of the planing force in
either code fails the outputs' check.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.common import native
from fmus.common.errors import ModelInputError, ModelValidityError
from fmus.vehicle.model import KERNEL_NAME, KERNEL_SOURCES, OUTPUT_VECTOR, VehicleModel
from fmus.vehicle.params import VehicleInputs, VehicleParams

pytestmark = pytest.mark.skipif(
    native.library(KERNEL_NAME, KERNEL_SOURCES) is None,
    reason=f"compiled vehicle kernel unavailable: {native.reason(KERNEL_NAME)}")

OUTPUT_RTOL = 1e-10
STATE_RTOL = 1e-12

# the kind of each output of OUTPUT_VECTOR, for its absolute floor
_KIND = {"position": "length", "cavitator_position": "length", "depth": "length",
         "velocity_body": "speed", "velocity_launch": "speed", "cavitator_velocity": "speed",
         "depth_rate": "speed", "speed": "speed", "omega": "rate", "attitude": "angle",
         "alpha": "angle", "beta": "angle", "cavitator_force": "force",
         "planing_force": "force", "gravity_force": "force", "total_force": "force",
         "thrust": "force", "planing_moment": "moment", "total_moment": "moment"}
_KINDS = np.array([_KIND[key] for key, _ in OUTPUT_VECTOR])


def _pair(**params: object) -> tuple[VehicleModel, VehicleModel]:
    prm = VehicleParams(**params)
    ref, fast = VehicleModel(prm, kernels="numpy"), VehicleModel(prm, kernels="compiled")
    assert (ref.kernels, fast.kernels) == ("numpy", "compiled")
    return ref, fast


def _inputs(model: VehicleModel, t: float, touch: float = 0.008,
            delta_h: float = 0.0) -> VehicleInputs:
    """A cavity 6 mm wider than the body whose centre line swings across the tail: the
    aft sections are wetted part of the time, from one side and then the other."""
    s = model.station_s
    k = s.size
    aft = np.clip((s - s[0]) / (s[-1] - s[0]), 0.0, 1.0) ** 2
    swing = math.sin(40.0 * t)
    radius = model.body_radius + 0.006 + 0.001 * math.cos(25.0 * t) + 0.002 * (s - s[0])
    return VehicleInputs(
        delta_h, 0.3 * delta_h, 0.03, radius,
        np.full(k, -0.02 * math.sin(25.0 * t)),
        touch * swing * aft, 0.3 * touch * math.cos(40.0 * t) * aft,
        0.4 * math.cos(40.0 * t) * aft, -0.1 * swing * aft)


def _floor(values: np.ndarray) -> np.ndarray:
    """Per output, the scale of its kind: the largest magnitude among the outputs of that
    kind (at least 1 in SI units)."""
    out = np.empty(values.size)
    for kind in set(_KINDS):
        sel = _KINDS == kind
        out[sel] = max(float(np.abs(values[sel]).max()), 1.0)
    return out


def _compare(ref: VehicleModel, fast: VehicleModel, where: str) -> None:
    y_ref, y_fast = ref.get_state()["y"], fast.get_state()["y"]
    scale = np.repeat([max(np.abs(y_ref[a:b]).max(), 1.0)
                       for a, b in ((0, 3), (3, 6), (6, 10), (10, 13))], [3, 3, 4, 3])
    assert np.all(np.abs(y_fast - y_ref) <= STATE_RTOL * (np.abs(y_ref) + scale)), (
        f"state {where}: {y_ref.tolist()} vs {y_fast.tolist()}")
    o_ref, o_fast = np.array(ref.output_vector()), np.array(fast.output_vector())
    bad = np.abs(o_fast - o_ref) > OUTPUT_RTOL * (np.abs(o_ref) + _floor(o_ref))
    assert not bad.any(), (f"outputs {where}: "
                           + ", ".join(f"{OUTPUT_VECTOR[i]} {o_ref[i]!r} vs {o_fast[i]!r}"
                                       for i in np.flatnonzero(bad)))
    (h_ref, n_ref), (h_fast, n_fast) = ref.section_state(), fast.section_state()
    assert n_fast == n_ref, where
    np.testing.assert_allclose(h_fast, h_ref, rtol=1e-12, atol=1e-15, err_msg=where)


def _run(ref: VehicleModel, fast: VehicleModel, n: int, **kw: object) -> int:
    """n reference steps of dt; before each, the compiled model takes the reference's
    state, and after it both are compared. Returns the steps with a wetted station."""
    h = ref.params.dt
    ref.initialize(_inputs(ref, 0.0, **kw))
    fast.initialize(_inputs(fast, 0.0, **kw))
    wet = 0
    for i in range(n):
        t = 0.03 + 5 * i * h  # from a wetted phase; 5 steps of wall motion per step
        inputs = _inputs(ref, t, delta_h=0.02 * math.sin(7.0 * t), **kw)
        fast.set_state(ref.get_state())
        ref.advance(h, inputs)
        fast.advance(h, inputs)
        _compare(ref, fast, f"after step {i}")
        wet += ref.section_state()[1] > 0
    return wet


def test_default_law_step_by_step() -> None:
    ref, fast = _pair()
    assert _run(ref, fast, 120) > 30  # the planing really was in the loop


@pytest.mark.parametrize("params", [
    {"planing_integration": "sections"},
    {"planing_integration": "sections", "planing_frame": "station"},
    {"planing_frame": "station"},
    {"thrust_mode": "input"},
    {"body_profile_s": (0.0, 0.3, 1.0), "body_profile_r": (0.004, 0.012, 0.016)},
    {"planing_subsections": 3, "initial_omega": (0.3, -0.4, 0.8),
     "initial_velocity": (68.0, 1.0, -0.5)},
])
def test_options_step_by_step(params: dict) -> None:
    ref, fast = _pair(**params)
    assert _run(ref, fast, 40) > 10


def test_dry_flight_step_by_step() -> None:
    ref, fast = _pair()
    assert _run(ref, fast, 20, touch=0.0) == 0


def test_many_steps_stay_together() -> None:
    """Held apart for 0.05 s (500 steps, planing on and off), the two runs drift by
    the per-step differences accumulated: still far below anything physical."""
    ref, fast = _pair()
    for m in (ref, fast):
        m.initialize(_inputs(m, 0.0))
    for i in range(50):
        t = i * 1e-3
        for m in (ref, fast):
            m.advance(1e-3, _inputs(m, t, delta_h=0.02 * math.sin(7.0 * t)))
    y_ref, y_fast = ref.get_state()["y"], fast.get_state()["y"]
    assert np.abs(y_fast - y_ref).max() < 1e-9 * np.abs(y_ref).max()
    assert ref.time == fast.time


def test_outputs_after_set_state_and_evaluate() -> None:
    ref, fast = _pair()
    for m in (ref, fast):
        m.initialize(_inputs(m, 0.0))
        m.advance(1e-3, _inputs(m, 1e-3))
    fast.set_state(ref.get_state())
    _compare(ref, fast, "after set_state")
    for m in (ref, fast):
        m.evaluate(_inputs(m, 0.02))
    _compare(ref, fast, "after evaluate")


def test_the_logvinovich_law_runs_the_reference() -> None:
    params = VehicleParams(planing_law="logvinovich")
    assert VehicleModel(params).kernels == "numpy"
    assert "Paryshev's planing law" in native.reason(KERNEL_NAME)
    with pytest.raises(native.KernelUnavailable, match="Paryshev's planing law"):
        VehicleModel(params, kernels="compiled")


@pytest.mark.parametrize(("change", "error", "match"), [
    (lambda i: setattr(i, "sigma", -1.5), ModelInputError, "sigma"),
    (lambda i: i.station_radius.__setitem__(3, math.nan), ModelInputError, r"station_radius\[4\]"),
    (lambda i: setattr(i, "delta_h", "up"), ModelInputError, "not all numbers"),
    (lambda i: i.station_radius.__setitem__(19, 0.04), ModelValidityError, "body radius"),
])
def test_bad_inputs_are_named_alike_and_change_nothing(change, error, match) -> None:
    ref, fast = _pair()
    for m in (ref, fast):
        m.initialize(_inputs(m, 0.0))
        m.advance(1e-3, _inputs(m, 1e-3))
    before = ref.get_state()
    messages = []
    for m in (ref, fast):
        bad = _inputs(m, 2e-3)
        bad.station_offset_y[:] = 0.01  # the tail wetted
        change(bad)
        with pytest.raises(error, match=match) as err:
            m.advance(1e-3, bad)
        messages.append(str(err.value))
        after = m.get_state()
        assert all(np.array_equal(before[k], after[k]) for k in before)  # inputs too
    assert messages[0] == messages[1]
    _compare(ref, fast, "after the refused inputs")


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # the point
def test_blow_up_is_reported_alike() -> None:
    ref, fast = _pair()
    messages = []
    for model in (ref, fast):
        model.initialize(_inputs(model, 0.0))
        state = model.get_state()
        state["y"][3] = 1e300  # an absurd speed overflows within the step
        model.set_state(state)
        with pytest.raises(ModelValidityError) as err:
            model.advance(1e-3, _inputs(model, 0.0))
        messages.append(str(err.value))
    assert messages[0] == messages[1]
    assert "blew up at t = 0.0001 s" in messages[0]
    assert np.array_equal(ref.get_state()["y"], fast.get_state()["y"])
    assert ref.time == fast.time == 0.0
