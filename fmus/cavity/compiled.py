"""The cavity's compiled kernels (fmus/cavity/csrc/*.c, see fmus/common/native.py).

`library(kernels)` gives the loaded library, or None for the numpy code:
kernels "auto" takes the library when it can be had (SUPERCAV_KERNELS decides first),
"numpy" never does, "compiled" raises when it cannot. The numpy code of model.py and
stations.py is the reference; tests/fmus/cavity/test_compiled.py holds the two equal bit
for bit.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

from ..common import native

NAME = "cavity"
SOURCE_DIR = Path(__file__).resolve().parent / "csrc"
KERNEL_CHOICES = ("auto", "numpy", "compiled")


def library(kernels: str = "auto") -> ctypes.CDLL | None:
    if kernels not in KERNEL_CHOICES:
        raise ValueError(f"kernels = {kernels!r} (expected one of {', '.join(KERNEL_CHOICES)})")
    if kernels == "numpy":
        return None
    lib = native.load(NAME, SOURCE_DIR)
    if lib is None and kernels == "compiled":
        raise native.KernelUnavailable(
            f"the cavity's compiled kernels are unavailable: {native.reason(NAME)}")
    return lib


def pointer(array) -> int:
    """Address of a C-contiguous numpy array's data (the arrays passed are preallocated
    and never reallocated, so the address is taken once)."""
    if not array.flags.c_contiguous:
        raise ValueError("kernel arrays must be C-contiguous")
    return array.ctypes.data
