"""The cavity's compiled kernels (fmus/cavity/csrc/*.c, see fmus/common/native.py).

The numpy code of model.py and stations.py is the reference; tests/fmus/cavity/
test_compiled*.py hold the two equal bit for bit.
"""

from __future__ import annotations

import ctypes
import functools
import math
from pathlib import Path

import numpy as np

from ..common import native
from ..common.native import pointer

__all__ = ["NAME", "SOURCE_DIR", "library", "pointer"]

NAME = "cavity"
SOURCE_DIR = Path(__file__).resolve().parent / "csrc"


def library(kernels: str = "auto") -> ctypes.CDLL | None:
    """The loaded library, or None for the numpy code (native.library's choices). It is
    refused where numpy's maximum breaks ties otherwise than slices.c assumes."""
    lib = native.library(NAME, SOURCE_DIR, kernels)
    if lib is not None and not numpy_maximum_rule_holds():
        native.refuse(NAME, "np.maximum breaks ties or treats NaN otherwise than "
                      "csrc/slices.c assumes (np_maximum)", kernels)
        return None
    return lib


@functools.cache
def numpy_maximum_rule_holds() -> bool:
    """Whether np.maximum(a, b) is `a if (a > b or a != a) else b`, bit for bit (the sign
    of a zero on a tie, NaN from either side), on the lengths numpy's SIMD loops split
    differently and with a scalar second operand, as the slice loop calls it."""
    nan = math.nan
    pairs = ((0.0, -0.0), (-0.0, 0.0), (nan, 1.0), (1.0, nan), (2.0, 1.0), (1.0, 2.0),
             (-0.0, -0.0), (nan, nan))
    for n in (1, 2, 3, 4, 5, 7, 8, 9, 15, 16, 17, 31, 32, 33, 64, 65, 257):
        a = np.array([pairs[i % len(pairs)][0] for i in range(n)])
        b = np.array([pairs[i % len(pairs)][1] for i in range(n)])
        for other in (b, 0.0, -0.0):
            out = np.empty(n)
            np.maximum(a, other, out=out)
            want = np.where((a > other) | (a != a), a, other)
            if not _same_bits(out, want):
                return False
    return True


def _same_bits(out: np.ndarray, want: np.ndarray) -> bool:
    """Equal bits except that any NaN matches any NaN (numpy may pick either payload)."""
    nan = np.isnan(want)
    return bool(np.array_equal(np.isnan(out), nan)
                and np.array_equal(out[~nan].view(np.uint64), want[~nan].view(np.uint64)))
