"""Cavity geometry at the body's stations, for the vehicle's planing-force model.

A station k sits s_k aft of the cavitator on the body axis: launch position
cavitator_position + R_LB @ [-s_k, 0, 0]. It is located among the slices by its launch x
coordinate, which assumes the cavitator path is monotone in x (forward flight; the model
rejects vx <= 0) and that each slice's section is the plane x = const (small path angle).
Slice quantities are linearly interpolated in x between the two bracketing slices
(searchsorted plus linear weights); spatial slopes are chord slopes interpolated between
chord midpoints, which keeps them second-order accurate.
"""

from __future__ import annotations

import ctypes
import math
import struct
import weakref
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..common.errors import ModelValidityError
from . import compiled
from . import store as st
from .params import CavityParams


@dataclass
class StationGeometry:
    """Arrays of shape (K,), one entry per station (CavityParams.station_s).

    radius: cavity radius at the station, m (0 behind the closure).
    radius_rate: d(radius)/dt following the station as it moves with the cavitator
        velocity: dR/dt of the slices there + v_x dR/dx, m/s.
    offset_y, offset_z: cavity centre minus the body-axis point at the station, body-frame
        y/z components, m.
    axis_velocity_y, axis_velocity_z: velocity of the cavity-centre-line point at the
        station, the launch vector [v_x, dc_y/dt + v_x dc_y/dx, dc_z/dt + v_x dc_z/dx]
        rotated into the body frame, y/z components, m/s (dc/dt is the slices' drift rate).
        Subtract it from the station's own body-frame velocity to get the relative velocity.
    inside: the station lies within the cavity length (between closure and cavitator).
    """

    radius: np.ndarray
    radius_rate: np.ndarray
    offset_y: np.ndarray
    offset_z: np.ndarray
    axis_velocity_y: np.ndarray
    axis_velocity_z: np.ndarray
    inside: np.ndarray


GEOMETRY_FIELDS = ("radius", "radius_rate", "offset_y", "offset_z", "axis_velocity_y",
                   "axis_velocity_z")
"""StationGeometry's array fields but `inside`, in order: the rows of station_geometry_into."""


try:  # np.interp without its Python wrapper (it only picks this for real fp)
    from numpy._core.multiarray import interp as _interp
except ImportError:  # numpy < 2
    from numpy.core.multiarray import interp as _interp


def empty_geometry(k: int) -> StationGeometry:
    z = np.zeros(k)
    return StationGeometry(z, z.copy(), z.copy(), z.copy(), z.copy(), z.copy(),
                           np.zeros(k, dtype=bool))


def station_geometry(store: st.SliceStore, params: CavityParams, u: tuple[float, ...],
                     x_closure: float, lib: ctypes.CDLL | None = None) -> StationGeometry:
    """Geometry at the stations for the slices in `store` and the pose in `u` (the checked
    inputs from inputs.unpack); x_closure is the launch x of the closure point; lib: the
    cavity's compiled kernels (compiled.library()), None for the numpy code.

    Only the slices spanned by the stations enter, so the cost hardly grows with the
    cavity's slice count.
    """
    out = np.empty((len(GEOMETRY_FIELDS), params.station_array.size))
    inside = station_geometry_into(store, params, u, x_closure, out, lib)
    return StationGeometry(*out, inside=inside)


def station_geometry_into(store: st.SliceStore, params: CavityParams, u: tuple[float, ...],
                          x_closure: float, out: np.ndarray,
                          lib: ctypes.CDLL | None = None) -> np.ndarray:
    """station_geometry written into the rows of `out` (6, K), in the order of
    StationGeometry's fields (zero behind the closure); returns `inside`.

    The arithmetic is the reference one, element for element; the rows that share a
    formula go through numpy together, and np.interp's compiled core is called directly.
    With `lib`, csrc/stations.c does the same operations in one call (the same numbers,
    bit for bit); the calls it does not take (no slices to interpolate, an unusual `out`,
    angles math.cos rejects) run the numpy code.
    """
    if lib is not None:
        inside = _compiled_geometry_into(store, params, u, x_closure, out, lib)
        if inside is not None:
            return inside
    s_k = params.station_array
    n_k = s_k.size
    lo, hi = store.lo, store.hi
    n = hi - lo
    if n < 2:
        out[:] = 0.0
        return np.zeros(n_k, dtype=bool)
    # R_LB (fmus/common/frames.py rotation_body_to_launch), entry by entry on floats
    cf, sf = math.cos(u[6]), math.sin(u[6])
    ct, st_ = math.cos(u[7]), math.sin(u[7])
    cp, sp = math.cos(u[8]), math.sin(u[8])
    r00, r01, r02 = cp * ct, -cp * st_ * cf + sp * sf, cp * st_ * sf + sp * cf
    r10, r11, r12 = st_, ct * cf, -ct * sf
    r20, r21, r22 = -sp * ct, sp * st_ * cf + cp * sf, -sp * st_ * sf + cp * cf
    x_cav, vx = u[0], u[3]
    # every constant the rows need, as (k, 1) columns of one array
    c = np.array((x_cav, u[1], u[2], r00, r10, r20, r11, r12, r21, r22, r01 * vx, r02 * vx))
    # the stations' launch positions, x_cav - s_k R_LB[0, 0] and so on
    pos = c[0:3, None] - s_k * c[3:6, None]
    xk = pos[0]
    dt = params.dt
    _check_order(store, lo, hi)
    xs = store.birth[st.X, lo:hi][::-1].copy()  # oldest first: ascending x
    # Work on the slices around the stations only (plus two on each side for the slopes).
    if _ascending(s_k):  # xk is monotone in s: its extremes are its ends
        x_min, x_max = (xk.item(-1), xk.item(0)) if r00 >= 0.0 else (xk.item(0), xk.item(-1))
    else:
        x_min, x_max = np.minimum.reduce(xk), np.maximum.reduce(xk)
    j0 = max(int(xs.searchsorted(x_min)) - 2, 0)
    j1 = min(int(xs.searchsorted(x_max)) + 2, n)
    if j1 - j0 < 2:
        j0, j1 = (0, 2) if j0 == 0 else (j1 - 2, j1)
    xs = xs[j0:j1]
    m = j1 - j0
    sub = slice(hi - j1, hi - j0)  # the same slices in store order (youngest first)
    b = store.birth[:, sub][:, ::-1]
    z = store.state[:, sub][:, ::-1]
    # per slice: radius, centre y, z (the rows with a slope), radius rate, drift steps
    f = np.empty((6, m))
    rs = f[0]
    np.maximum(z[st.S], 0.0, out=rs)
    rs *= 1.0 / math.pi
    np.sqrt(rs, rs)
    np.add(b[st.Y:st.Z + 1], z[st.HY:st.HZ + 1], f[1:3])
    # dR/dt = dS/dt / (2 pi R), with R >= Rn so a closing slice's rate stays bounded.
    rdot = f[3]
    np.maximum(rs, params.cavitator_radius, out=rdot)
    rdot *= 2.0 * math.pi * dt
    np.divide(z[st.D], rdot, rdot)
    f[4:6] = z[st.UYD:st.UZD + 1]
    dx = xs[1:] - xs[:-1]
    xm = xs[1:] + xs[:-1]
    xm *= 0.5
    dx[dx == 0.0] = np.inf  # slices born at one point (a held position): no slope there
    # Chord slopes are second-order accurate at the chord midpoints; interpolating those
    # keeps the spatial derivative second order at the station.
    chords = f[0:3, 1:] - f[0:3, :-1]
    chords /= dx
    at = [_interp(xk, xs, row) for row in f]  # rs, cy, cz, rdot, uyd, uzd at the stations
    vs = np.array([_interp(xk, xm, row) for row in chords])  # d/dx of rs, cy, cz
    vs *= vx
    out[0] = at[0]
    np.add(at[3], vs[0], out[1])
    offset = np.array(at[1:3])
    offset -= pos[1:3]
    w = np.array(at[4:6])
    w *= 2.0 / dt
    w += vs[1:3]
    # Launch to body is R_LB^T: body components are dot products with R_LB's columns; the
    # launch offset has no x part, the axis point's velocity has x part v_x.
    col1, col2 = c[6:8, None], c[8:10, None]
    body = out[2:4]
    np.multiply(col1, offset[0], body)
    body += col2 * offset[1]
    body = out[4:6]
    np.multiply(col1, w[0], body)
    np.add(c[10:12, None], body, body)
    body += col2 * w[1]
    inside = (xk >= x_closure) & (xk <= x_cav)
    if not inside.all():
        out[:, ~inside] = 0.0
    return inside


class _StationCall(ctypes.Structure):
    """csrc/stations.c station_call: the kernel's arguments, one struct so that a call costs
    one ctypes argument."""

    _fields_ = [
        ("birth", ctypes.c_void_p), ("state", ctypes.c_void_p), ("cap", ctypes.c_int64),
        ("stations", ctypes.c_void_p), ("n_stations", ctypes.c_int64),
        ("stations_ascending", ctypes.c_int64), ("inside", ctypes.c_void_p),
        ("out", ctypes.c_void_p),
        ("lo", ctypes.c_int64), ("hi", ctypes.c_int64),
        ("x_closure", ctypes.c_double), ("dt", ctypes.c_double),
        ("cavitator_radius", ctypes.c_double), ("x_cav", ctypes.c_double),
        ("y_cav", ctypes.c_double), ("z_cav", ctypes.c_double), ("vx", ctypes.c_double),
        ("phi", ctypes.c_double), ("theta", ctypes.c_double), ("psi", ctypes.c_double),
    ]


# The per-call fields, lo .. psi, written with one pack_into (a fifth of the cost of
# setting them one by one or of passing them as ctypes arguments).
_PER_CALL = struct.Struct("=2q10d")
_PER_CALL_OFFSET = _StationCall.lo.offset


class _StationKernel:
    """The kernel's struct for one store and station set, with the arrays its pointers
    point into (held here so that the addresses stay valid)."""

    __slots__ = ("function", "lib", "birth", "state", "stations", "inside", "out", "call")

    def __init__(self, function: Callable[[_StationCall], int], lib: ctypes.CDLL,
                 store: st.SliceStore, s_k: np.ndarray) -> None:
        self.function, self.lib = function, lib
        self.birth, self.state, self.stations = store.birth, store.state, s_k
        self.inside = np.zeros(s_k.size, dtype=bool)
        self.out: np.ndarray | None = None
        ptr = compiled.pointer
        self.call = _StationCall(
            birth=ptr(store.birth), state=ptr(store.state), cap=store.cap,
            stations=ptr(s_k), n_stations=s_k.size, stations_ascending=int(_ascending(s_k)),
            inside=ptr(self.inside), out=None)

    def adopt(self, out: np.ndarray) -> bool:
        """Point the kernel at `out`; False when it cannot write there directly (the
        numpy code then serves the call)."""
        if not (type(out) is np.ndarray and out.dtype == np.float64
                and out.shape == (len(GEOMETRY_FIELDS), self.stations.size)
                and out.flags.c_contiguous and out.flags.writeable):
            return False
        self.call.out = compiled.pointer(out)
        self.out = out
        return True


# Per store (by id, dropped when the store dies): the kernel struct, made once.
_KERNELS: dict[int, _StationKernel] = {}
# Per library (by id, with the library held): cavity_station_geometry, its types set once.
_FUNCTIONS: dict[int, tuple[ctypes.CDLL, Callable[[_StationCall], int]]] = {}


def _kernel_function(lib: ctypes.CDLL) -> Callable[[_StationCall], int]:
    hit = _FUNCTIONS.get(id(lib))
    if hit is None or hit[0] is not lib:
        # A function object of our own (its types concern no other caller) that keeps the
        # GIL: the struct it reads is the store's, and another thread must not rewrite it
        # mid-call (it is also cheaper than releasing and taking the GIL back).
        prototype = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.POINTER(_StationCall))
        function = prototype(("cavity_station_geometry", lib))
        size = lib["cavity_station_call_size"]
        size.argtypes, size.restype = (), ctypes.c_int64
        if (size() != ctypes.sizeof(_StationCall)
                or _StationCall.psi.offset + 8 - _PER_CALL_OFFSET != _PER_CALL.size):
            raise RuntimeError("csrc/stations.c and stations.py disagree on station_call's "
                               "layout")
        hit = _FUNCTIONS[id(lib)] = (lib, function)
    return hit[1]


def _station_kernel(store: st.SliceStore, s_k: np.ndarray,
                    lib: ctypes.CDLL) -> _StationKernel | None:
    if s_k.dtype != np.float64 or not s_k.flags.c_contiguous:
        return None
    kernel = _StationKernel(_kernel_function(lib), lib, store, s_k)
    key = id(store)
    if key not in _KERNELS:
        weakref.finalize(store, _KERNELS.pop, key, None)
    _KERNELS[key] = kernel
    return kernel


def _compiled_geometry_into(store: st.SliceStore, params: CavityParams,
                            u: tuple[float, ...], x_closure: float, out: np.ndarray,
                            lib: ctypes.CDLL) -> np.ndarray | None:
    """station_geometry_into through csrc/stations.c; None leaves the call to the numpy
    code (which then does what it always does, its errors included)."""
    s_k = params.station_array
    lo, hi = store.lo, store.hi
    phi, theta, psi = u[6], u[7], u[8]
    # Fewer than two slices: nothing to interpolate. An infinite angle: math.cos raises.
    if hi - lo < 2 or not math.isfinite(phi + theta + psi):
        return None
    kernel = _KERNELS.get(id(store))
    if (kernel is None or kernel.birth is not store.birth or kernel.state is not store.state
            or kernel.stations is not s_k or kernel.lib is not lib):
        kernel = _station_kernel(store, s_k, lib)
        if kernel is None:
            return None
    if out is not kernel.out and not kernel.adopt(out):
        return None
    _check_order(store, lo, hi)
    _PER_CALL.pack_into(kernel.call, _PER_CALL_OFFSET, lo, hi, x_closure, params.dt,
                        params.cavitator_radius, u[0], u[1], u[2], u[3], phi, theta, psi)
    if kernel.function(kernel.call):
        return None  # a call the kernel refused (a bad index, no memory): nothing written
    return kernel.inside.copy()


def _check_order(store: st.SliceStore, lo: int, hi: int) -> None:
    """Raise unless the live slices' launch x never increases from the youngest (store
    order): what the station lookup needs. A birth never changes the older slices, so only
    those born since the last call are compared (store.ordered: the columns known to be in
    order, forgotten when the store is reset, compacted or restored)."""
    a, b = store.ordered
    x = store.birth[st.X]
    if a <= lo and hi <= b:
        return
    if lo < a < hi <= b:
        if a - lo <= 8:
            bad = any(x.item(j) < x.item(j + 1) for j in range(lo, a))
        else:
            new = x[lo:a + 1]
            bad = bool((new[:-1] < new[1:]).any())
        top = b
    else:
        live = x[lo:hi]
        bad = bool((live[:-1] < live[1:]).any())
        top = hi
    if bad:
        raise ModelValidityError(
            "slice positions are not ordered in launch x (the station lookup needs a "
            "cavitator path monotone in x: forward flight and cavitator positions that follow "
            "the velocity)"
        )
    store.ordered = (lo, top)


_ASCENDING: dict[int, tuple[np.ndarray, bool]] = {}


def _ascending(s_k: np.ndarray) -> bool:
    """Whether the station positions never decrease (kept per array object, which the
    cache holds, so that its id cannot be reused)."""
    hit = _ASCENDING.get(id(s_k))
    if hit is None or hit[0] is not s_k:
        if len(_ASCENDING) > 64:
            _ASCENDING.clear()
        hit = _ASCENDING[id(s_k)] = (s_k, bool(np.all(s_k[1:] >= s_k[:-1])))
    return hit[1]
