"""The compiled station geometry (csrc/stations.c) against the numpy reference of
stations.station_geometry_into: equal bit for bit.

Every case calls both paths on the same store, parameters and pose and compares `out`
bit for bit (NaN where the other has NaN) and `inside` exactly. The outputs are filled
with different garbage beforehand, so that an entry one path leaves unwritten shows."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fmus.cavity import compiled
from fmus.cavity import store as st
from fmus.cavity.inputs import unpack_pose
from fmus.cavity.model import CavityInputs, CavityModel, CavityParams
from fmus.cavity.stations import (
    GEOMETRY_FIELDS,
    station_geometry,
    station_geometry_into,
)
from fmus.common import native
from fmus.common.errors import ModelValidityError

from ..bits import assert_bits_equal

LIB = compiled.library()

pytestmark = pytest.mark.skipif(
    LIB is None, reason=f"compiled cavity kernels unavailable: {native.reason(compiled.NAME)}")


def _assert_identical(ref: np.ndarray, fast: np.ndarray, where: str) -> None:
    assert_bits_equal(ref, fast, where)


def _compare(store: st.SliceStore, params: CavityParams, u: tuple[float, ...],
             x_closure: float, where: str = "") -> tuple[np.ndarray, np.ndarray]:
    """Both paths into fresh outputs and into the same reused pair; returns the numpy
    path's (out, inside)."""
    k = params.station_array.size
    ref = np.full((len(GEOMETRY_FIELDS), k), 7.0)
    fast = np.full((len(GEOMETRY_FIELDS), k), -3.0)
    inside_ref = station_geometry_into(store, params, u, x_closure, ref)
    inside_fast = station_geometry_into(store, params, u, x_closure, fast, lib=LIB)
    _assert_identical(ref, fast, where)
    assert inside_fast.dtype == np.bool_ and inside_fast.shape == (k,), where
    assert np.array_equal(inside_ref, inside_fast), where
    # the result is the caller's: a second call must not change it
    again = station_geometry_into(store, params, u, x_closure, fast, lib=LIB)
    assert again is not inside_fast and np.array_equal(again, inside_fast), where
    _assert_identical(ref, fast, where + " (second call)")
    return ref, inside_ref


# ------------------------------------------------------------------ model runs

def _inputs(t: float, speed: float = 70.0) -> CavityInputs:
    return CavityInputs(
        cavitator_position=np.array([speed * t, -5.0 - 0.4 * t, 0.002 * t]),
        cavitator_velocity=np.array([speed, -0.4, 0.002]),
        attitude=np.array([0.02 * math.sin(40 * t), 0.03 + 0.01 * t, -0.015]),
        cavitator_force=np.array([-1500.0, 60.0 * math.sin(25 * t), -30.0]),
        ventilation_mass_flow=0.03 + 0.04 * (t > 0.05))


def _station_sets(params: CavityParams) -> dict[str, CavityParams]:
    rng = np.random.default_rng(3)
    default = params.station_s
    return {
        "default": params,
        # beyond the closure (a 5 m cavity is not reached), and one at the cavitator
        "partly outside": dataclasses.replace(params, station_s=tuple(np.linspace(0.0, 5.0, 41))),
        "unsorted": dataclasses.replace(params, station_s=tuple(rng.permutation(default))),
        "unsorted, partly outside": dataclasses.replace(
            params, station_s=tuple(rng.permutation(np.linspace(0.0, 4.0, 17)))),
        "one station": dataclasses.replace(params, station_s=(0.55,)),
    }


ATTITUDES = {
    "level": (0.0, 0.0, 0.0),
    "small": (0.03, -0.02, 0.025),
    "pitched": (-0.1, 0.35, 0.2),
    "r00 < 0 (psi)": (0.2, 0.1, 2.0),
    "r00 < 0 (theta)": (0.1, 2.6, -0.3),
    "r00 < 0 (both)": (-0.4, -2.2, -2.9),
    "psi = pi/2": (0.0, 0.0, math.pi / 2),
}


@pytest.mark.parametrize("initial_state", ["steady", "empty"])
def test_model_run_with_attitude_and_side_force(initial_state: str) -> None:
    params = CavityParams(initial_state=initial_state)
    model = CavityModel(params, kernels="numpy")
    model.initialize(_inputs(0.0))
    sets = _station_sets(params)
    h, t, cases = 0.01, 0.0, 0
    for step in range(12):
        inp = _inputs(t)
        store = model._store
        for speed_name, velocity in (("held", inp.cavitator_velocity),
                                     ("other", np.array([55.0, 1.5, -0.8]))):
            for att_name, attitude in ATTITUDES.items():
                u = unpack_pose(model.cavitator_position, velocity, np.array(attitude))
                for set_name, prm in sets.items():
                    _compare(store, prm, u, model._sc["x_closure"],
                             f"at step {step} ({speed_name} velocity, {att_name}, {set_name}, "
                             f"{store.hi - store.lo} slices)")
                    cases += 1
        model.advance(h, inp)
        t += h
    assert cases > 0


def test_model_cases_cover_the_edges() -> None:
    """The runs above reach what they are meant to: stations in and out of the cavity,
    the window at both ends of the slices, r00 < 0."""
    params = CavityParams()
    model = CavityModel(params, kernels="numpy")
    inp = _inputs(0.0)
    model.initialize(inp)
    model.advance(0.05, inp)
    sets = _station_sets(params)
    u = unpack_pose(model.cavitator_position, inp.cavitator_velocity, np.zeros(3))
    _, inside = _compare(model._store, sets["partly outside"], u, model._sc["x_closure"])
    assert inside.any() and not inside.all()
    u = unpack_pose(model.cavitator_position, inp.cavitator_velocity,
                    np.array(ATTITUDES["r00 < 0 (psi)"]))
    out, inside = _compare(model._store, sets["partly outside"], u, model._sc["x_closure"])
    assert inside[0] and not inside[1:].any()  # ahead of the cavitator but for s = 0
    assert (out[:, 1:] == 0.0).all()


def test_growing_cavity_from_no_slices() -> None:
    """initial_state="empty": no slices, then one, then few (the two-slice window)."""
    params = CavityParams(initial_state="empty")
    model = CavityModel(params, kernels="numpy")
    inp = _inputs(0.0)
    model.initialize(inp)
    dt = params.dt
    seen = set()
    for _ in range(40):
        n = model._store.hi - model._store.lo
        seen.add(min(n, 3))
        for attitude in ATTITUDES.values():
            u = unpack_pose(model.cavitator_position, inp.cavitator_velocity,
                            np.array(attitude))
            for prm in _station_sets(params).values():
                out, inside = _compare(model._store, prm, u, model._sc["x_closure"],
                                       f"with {n} slices")
                if n < 2:
                    assert not inside.any() and (out == 0.0).all()
        model.advance(dt, inp)
    assert seen == {0, 1, 2, 3}


def test_station_geometry_returns_the_same_fields() -> None:
    model = CavityModel(CavityParams(), kernels="numpy")
    inp = _inputs(0.0)
    model.initialize(inp)
    model.advance(0.02, inp)
    u = unpack_pose(model.cavitator_position, inp.cavitator_velocity, np.array([0.1, 0.2, 0.3]))
    ref = station_geometry(model._store, model.params, u, model._sc["x_closure"])
    fast = station_geometry(model._store, model.params, u, model._sc["x_closure"], lib=LIB)
    for name in (*GEOMETRY_FIELDS, "inside"):
        a, b = getattr(ref, name), getattr(fast, name)
        assert a.dtype == b.dtype and np.array_equal(a, b), name
        if name != "inside":
            _assert_identical(a, b, name)


def test_compiled_model_station_geometry_into() -> None:
    """Through CavityModel.station_geometry_into, a compiled model against a numpy one."""
    params = CavityParams()
    ref, fast = CavityModel(params, kernels="numpy"), CavityModel(params, kernels="compiled")
    inp = _inputs(0.0)
    ref.initialize(inp)
    fast.initialize(inp)
    k = params.station_array.size
    a, b = np.empty((6, k)), np.empty((6, k))
    for step in range(5):
        ref.advance(0.01, _inputs(0.01 * step))
        fast.advance(0.01, _inputs(0.01 * step))
        for attitude in ATTITUDES.values():
            velocity = np.array([68.0, 0.5, -0.25])
            ia = ref.station_geometry_into(velocity, np.array(attitude), a)
            ib = fast.station_geometry_into(velocity, np.array(attitude), b)
            _assert_identical(a, b, f"step {step}, {attitude}")
            assert np.array_equal(ia, ib)


# ------------------------------------------------------------- synthetic stores

X_CAV = 10.0


def _store(x_oldest_first: np.ndarray, seed: int = 0) -> st.SliceStore:
    """A store holding these slices (launch x, oldest first), the rest random: areas of
    both signs (closing slices), drifts and their steps."""
    rng = np.random.default_rng(seed)
    n = len(x_oldest_first)
    store = st.SliceStore(max(n, 3))
    store.lo, store.n_open = store.cap - n, n
    live = slice(store.lo, store.cap)
    store.birth[:, live] = rng.normal(size=(st.N_BIRTH, n))
    store.birth[st.X, live] = np.asarray(x_oldest_first, dtype=float)[::-1]
    store.state[:, live] = rng.normal(scale=0.01, size=(st.N_STATE, n))
    store.state[st.S, live] = rng.uniform(-0.002, 0.02, n)
    return store


# Station offsets and slice positions on a grid of 1/8 m (exact in binary): with a level
# pose the stations' x equal slice x and chord midpoints exactly, duplicates included.
STATIONS = (0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 1.0, 1.25, 1.5, 1.625, 1.75, 2.0,
            2.25, 2.5, 3.0)
HELD = X_CAV - np.array([2.5, 2.25, 2.25, 2.25, 2.0, 1.75, 1.75, 1.5, 1.25, 1.25, 1.25,
                         1.0, 0.5, 0.5, 0.25, 0.0])


def _pose(phi: float = 0.0, theta: float = 0.0, psi: float = 0.0,
          vx: float = 70.0) -> tuple[float, ...]:
    return (X_CAV, -5.0, 0.25, vx, 0.5, -0.3, phi, theta, psi)


def _params(stations=STATIONS) -> CavityParams:
    return CavityParams(station_s=tuple(stations))


POSES = {"level": _pose(), "tilted": _pose(0.1, 0.05, -0.07), "r00 < 0": _pose(0.1, 0.2, 2.5)}
CLOSURES = {"behind all": -math.inf, "between": X_CAV - 1.3, "at a slice": X_CAV - 2.25,
            "ahead of all": X_CAV + 1.0, "nan": math.nan}


@pytest.mark.parametrize("pose", POSES.values(), ids=POSES.keys())
@pytest.mark.parametrize("stations", ["sorted", "reversed", "shuffled"])
def test_slices_born_at_one_point(pose: tuple[float, ...], stations: str) -> None:
    s = np.array(STATIONS)
    s = {"sorted": s, "reversed": s[::-1],
         "shuffled": np.random.default_rng(5).permutation(s)}[stations]
    params = _params(s)
    for seed in range(3):
        store = _store(HELD, seed)
        for name, x_closure in CLOSURES.items():
            _compare(store, params, pose, x_closure, f"seed {seed}, closure {name}")


@pytest.mark.parametrize("n", [0, 1, 2, 3, 4, 5, 6, 7, 9, 12, 40, 200])
def test_slice_counts_and_windows(n: int) -> None:
    """From no slices to more than the kernel keeps on its stack; stations spanning all
    of them, a few, or lying beyond either end."""
    rng = np.random.default_rng(n)
    x = np.sort(X_CAV - rng.uniform(0.0, 3.0, n))
    if n > 3:
        x[n // 2] = x[n // 2 - 1]  # one held position
    store = _store(x, n)
    station_sets = [STATIONS, (0.3,), (0.0, 3.5), tuple(np.linspace(0.0, 3.2, 300)),
                    (5.0, 6.0)]
    # the second pose turns the body around: every station but s = 0 ahead of the cavitator
    for stations in station_sets:
        for pose in (_pose(0.01, -0.02, 0.03), _pose(psi=math.pi)):
            for x_closure in (-math.inf, X_CAV - 1.0):
                _, inside = _compare(store, _params(stations), pose, x_closure,
                                     f"{n} slices, {len(stations)} stations, {pose}")
                if n < 2:
                    assert not inside.any()


# the numpy path warns of the NaN it makes, as it should
@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_non_finite_slice_values() -> None:
    """Infinite and NaN areas, drifts and positions: np.interp's NaN retries and its
    handling of NaN in the sample points."""
    params = _params()
    for seed in range(6):
        for rows in ((st.S,), (st.HY, st.D), (st.UYD, st.HZ, st.S)):
            for value in (math.inf, -math.inf, math.nan):
                store = _store(HELD, seed)
                rng = np.random.default_rng(seed)
                cols = store.lo + rng.choice(store.n_open, size=3, replace=False)
                for row in rows:
                    store.state[row, cols] = value
                store.birth[st.Y, cols[:1]] = -value
                for pose in POSES.values():
                    _compare(store, params, pose, X_CAV - 2.0, f"seed {seed}, {rows}, {value}")
    for col in (0, 1, 5, len(HELD) - 2, len(HELD) - 1):
        store = _store(HELD, col)
        store.birth[st.X, store.lo + col] = math.nan  # passes the order check, breaks order
        for pose in POSES.values():
            _compare(store, params, pose, X_CAV - 2.0, f"NaN x at column {col}")


# the numpy path warns of the NaN it makes, as it should
@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_non_finite_pose() -> None:
    """A NaN or infinite position or speed reaches the kernel (only angles are screened):
    NaN station x, np.interp's NaN rule."""
    store = _store(HELD, 1)
    for stations in (STATIONS, STATIONS[::-1], (0.5,)):
        params = _params(stations)
        for i, value in ((0, math.nan), (0, math.inf), (1, math.nan), (2, -math.inf),
                         (3, math.nan), (3, math.inf)):
            pose = list(_pose(0.1, 0.05, -0.07))
            pose[i] = value
            for x_closure in (-math.inf, X_CAV - 1.3):
                _compare(store, params, tuple(pose), x_closure, f"u[{i}] = {value}")


def test_calls_the_kernel_does_not_take_run_the_numpy_code() -> None:
    store = _store(HELD)
    params = _params()
    pose = _pose(0.1, 0.05, -0.07)
    k = len(STATIONS)
    # an out the kernel cannot write directly: transposed, strided, of another dtype
    for make in (lambda: np.empty((k, 6)).T, lambda: np.empty((6, 2 * k))[:, ::2],
                 lambda: np.empty((6, k), dtype=np.float32)):
        ref, fast = make(), make()
        station_geometry_into(store, params, pose, X_CAV - 1.3, ref)
        station_geometry_into(store, params, pose, X_CAV - 1.3, fast, lib=LIB)
        assert np.array_equal(ref, fast)
    # NaN angles give NaN; an infinite one is math.cos's error either way
    nan_pose = _pose(math.nan, 0.0, 0.0)
    _compare(store, params, nan_pose, X_CAV - 1.3)
    for lib in (None, LIB):
        with pytest.raises(ValueError, match="math domain error"):
            station_geometry_into(store, params, _pose(0.0, math.inf, 0.0), 0.0,
                                  np.empty((6, k)), lib=lib)


def test_unordered_slices_raise_on_both_paths() -> None:
    x = HELD.copy()
    x[4], x[9] = x[9], x[4]
    for lib in (None, LIB):
        store = _store(x)
        with pytest.raises(ModelValidityError, match="not ordered in launch x"):
            station_geometry_into(store, _params(), _pose(), 0.0, np.empty((6, len(STATIONS))),
                                  lib=lib)


def test_stores_and_outputs_alternate() -> None:
    """The kernel's per-store set-up follows the store, station set and output it is
    given, in any alternation."""
    stores = [_store(HELD, seed) for seed in range(3)]
    params = [_params(), _params(STATIONS[::-1]), _params((0.5, 1.5))]
    outs: dict[int, list[np.ndarray]] = {}
    for round_ in range(3):
        for i, store in enumerate(stores):
            for j, prm in enumerate(params):
                k = prm.station_array.size
                pair = outs.setdefault(k, [np.empty((6, k)), np.empty((6, k))])
                ref, fast = pair[(i + j + round_) % 2], pair[(i + j + round_ + 1) % 2]
                ia = station_geometry_into(store, prm, _pose(0.02 * i, 0.01 * j, 0.0),
                                           X_CAV - 2.0, ref)
                ib = station_geometry_into(store, prm, _pose(0.02 * i, 0.01 * j, 0.0),
                                           X_CAV - 2.0, fast, lib=LIB)
                _assert_identical(ref, fast, f"store {i}, stations {j}, round {round_}")
                assert np.array_equal(ia, ib)
