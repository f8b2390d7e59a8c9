"""The cavity's compiled kernels (fmus/cavity/csrc/*.c, see fmus/common/native.py).

The numpy code of model.py and stations.py is the reference; tests/fmus/cavity/
test_compiled*.py hold the two equal bit for bit.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

from ..common import native
from ..common.native import pointer

__all__ = ["NAME", "SOURCE_DIR", "library", "pointer"]

NAME = "cavity"
SOURCE_DIR = Path(__file__).resolve().parent / "csrc"


def library(kernels: str = "auto") -> ctypes.CDLL | None:
    """The loaded library, or None for the numpy code (native.library's choices)."""
    return native.library(NAME, SOURCE_DIR, kernels)
