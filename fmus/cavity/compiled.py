"""The cavity's compiled kernel (csrc/cavity.c, built and loaded by fmus/common/native.py).

One entry point, `cavity_step`, does a whole CavityModel call: the internal steps (slices,
gas balance, leakage) and the station geometry the vehicle reads. The numpy code of
model.py, slices.py, gas.py, leakage.py and stations.py is the reference;
tests/fmus/cavity/test_kernel.py holds the two together to a stated tolerance.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from enum import IntEnum, IntFlag
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..common import native

if TYPE_CHECKING:
    from .model import CavityModel

__all__ = ["NAME", "SOURCE_DIR", "Flags", "Kernel", "Status", "library"]

NAME = "cavity"
SOURCE_DIR = Path(__file__).resolve().parent / "csrc"


class Flags(IntFlag):
    """cavity_step's flags."""

    FROZEN = 1  # the steady pre-roll: p_c held, no gas exchange
    OUTPUTS = 2  # the scalar outputs and the station geometry after the steps
    GUARD_POSITION = 4  # an input position behind the flown one is replaced by it
    GEOMETRY_AT_INPUT = 8  # the geometry at the inputs' position (else the model's)
    HOLD_OUTPUTS_WHEN_COLLAPSED = 16  # keep the last outputs when the cavity collapses


class Status(IntEnum):
    """cavity_step's results."""

    DONE = 0
    BAD_INPUT = 1  # nothing changed: the Python checks name the fault
    OVERFLOW = 2  # more than max_slices slices
    BAD_VOLUME = 3
    BAD_PRESSURE = 4
    BAD_ORDER = 5  # slices out of launch-x order at the station lookup
    BAD_LAYOUT = 6  # store indices out of range: nothing changed


def library(kernels: str = "auto") -> ctypes.CDLL | None:
    """The loaded library, or None for the numpy code (native.library's choices)."""
    return native.library(NAME, SOURCE_DIR, kernels)


class _Call(ctypes.Structure):
    """csrc/cavity.c cavity_call, field for field."""

    _fields_ = [
        *((name, ctypes.c_void_p) for name in (
            "birth", "state", "work", "scalars", "inputs", "geometry", "outputs", "index",
            "stations", "inside")),
        *((name, ctypes.c_int64) for name in (
            "cap", "max_slices", "slice_every", "n_stations", "leak_area_is_cavity",
            "twin_vortex", "drift_normal")),
        *((name, ctypes.c_double) for name in (
            "dt", "rho", "gravity", "p_surface", "p_vapour", "gas_rt", "min_sigma_c",
            "cavitator_diameter", "cavitator_area", "closure_area", "cx0", "icsep_a",
            "leakage_gamma", "body_length")),
        ("position_replaced", ctypes.c_int64),
        ("bad_value", ctypes.c_double),
    ]


class Kernel:
    """cavity_step bound to one model's arrays: `run(n_steps, flags)` is one C call."""

    __slots__ = ("call", "run", "_keep", "_address", "_function")

    def __init__(self, lib: ctypes.CDLL, model: CavityModel) -> None:
        size = lib["cavity_call_size"]
        size.argtypes, size.restype = (), ctypes.c_int64
        if size() != ctypes.sizeof(_Call):
            raise RuntimeError("csrc/cavity.c and compiled.py disagree on cavity_call")
        # A function object of this model's own that keeps the GIL: the arrays it writes are
        # the model's, and releasing and taking back the GIL costs more than the call.
        self._function = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_int64,
                                           ctypes.c_int64)(("cavity_step", lib))
        prm, store = model.params, model.store
        arrays = dict(birth=store.birth, state=store.state, work=store.work,
                      scalars=model.scalars, inputs=model.packed_inputs,
                      geometry=model.geometry, outputs=model.outputs, index=model.index,
                      stations=prm.station_array, inside=model.inside)
        for array in arrays.values():
            if not array.flags.c_contiguous:
                raise ValueError("kernel arrays must be C-contiguous")
        self._keep = (lib, arrays)  # what the pointers point into stays alive
        self.call = _Call(
            **{name: array.ctypes.data for name, array in arrays.items()},
            cap=store.cap, max_slices=store.max_slices, slice_every=prm.slice_every,
            n_stations=prm.station_array.size,
            leak_area_is_cavity=int(prm.leakage_area == "cavity"),
            twin_vortex=int(prm.twin_vortex), drift_normal=int(prm.drift_force == "normal"),
            dt=prm.dt, rho=prm.rho, gravity=prm.gravity, p_surface=prm.p_surface,
            p_vapour=prm.p_vapour, gas_rt=prm.gas_rt, min_sigma_c=prm.min_sigma_c,
            cavitator_diameter=prm.cavitator_diameter, cavitator_area=prm.cavitator_area,
            closure_area=prm.closure_area, cx0=prm.cx0, icsep_a=prm.icsep_a,
            leakage_gamma=prm.leakage_gamma, body_length=prm.body_length)
        self._address = ctypes.addressof(self.call)
        function, address = self._function, self._address
        self.run: Callable[[int, int], int] = lambda n, flags: function(address, n, flags)

    def point_at(self, field: str, out: np.ndarray) -> None:
        """Write `field` ("geometry" or "outputs") into `out` (of the model's array's shape
        and type, C-contiguous) from now on."""
        self._keep[1][field] = out
        setattr(self.call, field, out.ctypes.data)
